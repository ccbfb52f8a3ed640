"""SIGTERM and SIGINT during a command: raised as exceptions where Python next runs, so that
the command's ``finally`` releases its result directory (lock and listing) cleanly, and
reported with the shell's exit codes (130, 143)."""

from __future__ import annotations

import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager

#: exit codes of a command stopped by SIGINT and by SIGTERM (128 + the signal number)
INTERRUPTED, TERMINATED = 130, 143


class Terminated(BaseException):
    """SIGTERM, raised where Python next runs, so that the directory is released cleanly."""


def _raise_signal(signum, frame):
    import gc

    # An exception raised inside a gc callback or a __del__ (JAX runs one at every
    # collection) is printed and dropped: deliver the signal again a moment later instead.
    callbacks = {getattr(cb, "__code__", None) for cb in gc.callbacks}
    if frame is not None and (frame.f_code in callbacks or frame.f_code.co_name == "__del__"):
        import os
        import threading

        threading.Timer(0.05, os.kill, (os.getpid(), signum)).start()
        return
    raise KeyboardInterrupt() if signum == signal.SIGINT else Terminated()


@contextmanager
def signals_raised() -> Iterator[None]:
    """Inside the block, SIGTERM raises :class:`Terminated` and SIGINT KeyboardInterrupt.

    Only a signal whose handler is still Python's default is taken over (a host program's
    own handler is left alone), and only in the main thread; each is given back on exit.
    """
    previous = {}
    for signum, default in (
        (signal.SIGTERM, signal.SIG_DFL),
        (signal.SIGINT, signal.default_int_handler),
    ):
        if signal.getsignal(signum) is default:
            try:
                previous[signum] = signal.signal(signum, _raise_signal)
            except ValueError:  # not the main thread: leave signals alone
                pass
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def report_stop(exc: BaseException, resume_hint: str = "") -> int:
    """Say on stderr that the command was stopped, and that what it wrote is whole.

    **Arguments:**

    - `exc`: the KeyboardInterrupt or :class:`Terminated` that stopped it.
    - `resume_hint`: appended to the line (e.g. how to continue a sweep).

    **Returns:**

    The exit code: 130 for SIGINT, 143 for SIGTERM.
    """
    interrupted = isinstance(exc, KeyboardInterrupt)
    what = "interrupted" if interrupted else "terminated (SIGTERM)"
    print(
        f"fpijax: {what}; the files written are complete, none half-written" + resume_hint,
        file=sys.stderr,
    )
    return INTERRUPTED if interrupted else TERMINATED
