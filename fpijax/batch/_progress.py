"""Progress of long work: a tqdm bar on a terminal, periodic one-line reports elsewhere.

Without a TTY (a pipe, a log file, a cluster job) a bar would print nothing or garbage, so
:class:`Progress` writes a line such as ``sweep: 8192/65536 points (12 %), 3.1e+03 points/s,
ETA 17 s`` at most every ``interval`` seconds, and one when the work is done. The one
progress class of fpijax: sweeps count points, the analyses' optimisers count steps.
"""

from __future__ import annotations

import sys
import time


class Progress:
    """Progress over ``total`` units of work, on ``stream`` (default stderr).

    **Arguments:**

    - `total`: units of work in all.
    - `label`: what is progressing, first on each line (e.g. "sweep").
    - `unit`: the units' name in the lines (e.g. "points", "steps").
    - `enabled`: False prints nothing (the work is still counted).
    - `interval`: seconds between two lines without a terminal.
    - `stream`: where to write (a terminal gets a tqdm bar).
    - `bar_unit`: the units' short name on the bar (e.g. "pt", "step").

    Count with :meth:`update` (units just done) or :meth:`set` (units done so far, with a
    note such as the current loss); use it as a context manager, or :meth:`close` it.
    """

    def __init__(
        self,
        total: int,
        label: str,
        unit: str = "points",
        enabled: bool = True,
        interval: float = 5.0,
        stream=None,
        bar_unit: str = "pt",
    ):
        self.total, self.label, self.unit = total, label, unit
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.interval = interval
        self.done = 0
        self.note = ""
        self.start = self.last = time.perf_counter()
        self.bar = None
        if enabled and getattr(self.stream, "isatty", lambda: False)():
            from tqdm.auto import tqdm

            self.bar = tqdm(
                total=total, unit=bar_unit, desc=label, dynamic_ncols=True, file=self.stream
            )

    def update(self, count: int) -> None:
        """Count ``count`` more units done."""
        self.done += count
        if self.bar is not None:
            self.bar.update(count)
            return
        self._maybe_line()

    def set(self, done: int, note: str = "") -> None:
        """Set the units done so far to ``done``; ``note`` ends the line (or the bar)."""
        self.done, self.note = done, note
        if self.bar is not None:
            self.bar.n = done
            self.bar.set_postfix_str(note, refresh=True)
            return
        self._maybe_line()

    def _maybe_line(self) -> None:
        now = time.perf_counter()
        if self.enabled and (now - self.last >= self.interval or self.done >= self.total):
            self.last = now
            self._line(now)

    def _line(self, now: float) -> None:
        elapsed = max(now - self.start, 1e-9)
        rate = self.done / elapsed
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        percent = 100.0 * self.done / max(self.total, 1)
        eta = f", ETA {left:.0f} s" if self.done < self.total else f", {elapsed:.1f} s"
        note = f", {self.note}" if self.note else ""
        print(
            f"{self.label}: {self.done}/{self.total} {self.unit} ({percent:.0f} %), "
            f"{rate:.3g} {self.unit}/s{eta}{note}",
            file=self.stream,
            flush=True,
        )

    def close(self) -> None:
        """Close the bar, if there is one."""
        if self.bar is not None:
            self.bar.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
