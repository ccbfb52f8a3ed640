"""The ``fpijax`` command: parse, load the config, check the output directory, call the
library, write, report.

JAX is imported only inside the commands that compute, so ``fpijax --help`` answers at
once; ``fpijax check`` imports it for the plant doctor's one small compiled call. Every
refusal (a bad config, an output directory that holds something, is locked, is a file or
cannot be written) comes before computing, as one
``fpijax: error: ...`` line and exit 2; warnings are ``fpijax: warning: ...`` lines.

Default result directories: ``results/<name>/`` for ``sweep``, ``results/<name>-run/`` for
``run`` and ``results/<name>-<command>/`` for the analyses, so no two commands of one config
share one. See :mod:`fpijax.io._claim` for the lock, the listing of what fpijax wrote
(``fpijax-files.jsonl``) and what ``--force`` removes (only that).

One concept per module: ``_parser`` (the subcommands and their flags), ``_args`` (the
arguments they share and what they load), ``_guard`` (refusals before computing),
``_commands`` (run, check, keys) and ``_sweep``, ``_analysis`` (rank, sensitivity,
identify, gsa), ``_messages`` (error and warning lines), ``_signals`` (SIGTERM and SIGINT).
The cost model behind ``check`` and ``--max-hours`` is the library's
(:mod:`fpijax.config._cost`).
"""

from __future__ import annotations

import os
import sys
import warnings

from fpijax._errors import ConfigError
from fpijax._precision import without_note
from fpijax.cli._args import load_plugins
from fpijax.cli._commands import COMMANDS
from fpijax.cli._guard import check_arguments
from fpijax.cli._messages import error, os_error_text, show_warning
from fpijax.cli._parser import build_parser as build_parser
from fpijax.cli._signals import Terminated, report_stop, signals_raised


def main(argv: list[str] | None = None) -> int:
    """Run one ``fpijax`` command.

    **Arguments:**

    - `argv`: the command line without the program name (default: ``sys.argv[1:]``).

    **Returns:**

    The exit code: 0 done, 1 a Dask cluster that could not go on, 2 a refusal or a write error,
    130 interrupted (SIGINT), 143 terminated (SIGTERM). The result directory is released
    whatever happens, marked complete only on 0.
    """
    args = build_parser().parse_args(argv)
    without_note()  # the command owns this process: float64 without a note
    from fpijax._errors import ResultsError
    from fpijax.io._claim import release_all, set_default_command

    set_default_command(args.command)
    from fpijax.io._lock import allow_break_lock

    allow_break_lock(getattr(args, "break_lock", False))
    stdout = sys.stdout
    sys.stdout = _ReaderMayLeave.wrap(stdout)
    code = 1
    resume_hint = " (continue it with --resume)" if args.command == "sweep" else ""
    with signals_raised(), warnings.catch_warnings():
        warnings.showwarning = show_warning
        try:
            load_plugins(args)  # --plugin files declare what the config may name
            check_arguments(args)  # issue 19: before anything is read, locked or computed
            handler = getattr(args, "handler", None) or COMMANDS[args.command]
            code = handler(args)
        except (ConfigError, ResultsError) as exc:
            error(str(exc))
            code = 2
        except (KeyboardInterrupt, Terminated) as exc:
            code = report_stop(exc, resume_hint)
        except OSError as exc:  # a disk that fills up or goes away while writing
            error(os_error_text(exc))
            code = 2
        finally:
            release_all(complete=code == 0)
            sys.stdout = stdout
    return code


class _ReaderMayLeave:
    """stdout for a reader that may close it early (``fpijax sweep ... | head -n 1``): once
    it has gone, what is printed goes to /dev/null, and the command still finishes and
    writes its results (a BrokenPipeError would have stopped it before the write-out)."""

    def __init__(self, stream):
        self._stream = stream

    @classmethod
    def wrap(cls, stream):
        try:
            stream.fileno()
        except (AttributeError, OSError, ValueError):
            return stream  # not a file (a test's capture): nothing can break
        return cls(stream)

    def _gone(self) -> None:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, self._stream.fileno())
        os.close(devnull)

    def write(self, text):
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._gone()
            return len(text)

    def flush(self):
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._gone()

    def __getattr__(self, name):
        return getattr(self._stream, name)


if __name__ == "__main__":
    sys.exit(main())
