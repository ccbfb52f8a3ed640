"""Progress of long work: a tqdm bar on a terminal, periodic one-line reports elsewhere.

Without a TTY (a pipe, a log file, a cluster job) a bar would print nothing or garbage, so
:class:`Progress` writes a line such as ``sweep: 8192/65536 points (12 %), 3.1e+03 points/s,
ETA 17 s`` at most every ``interval`` seconds, and one when the work is done.
"""

from __future__ import annotations

import sys
import time


class Progress:
    def __init__(
        self,
        total: int,
        label: str,
        unit: str = "points",
        enabled: bool = True,
        interval: float = 5.0,
        stream=None,
    ):
        self.total, self.label, self.unit = total, label, unit
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.interval = interval
        self.done = 0
        self.start = self.last = time.perf_counter()
        self.bar = None
        if enabled and getattr(self.stream, "isatty", lambda: False)():
            from tqdm.auto import tqdm

            self.bar = tqdm(
                total=total, unit="pt", desc=label, dynamic_ncols=True, file=self.stream
            )

    def update(self, count: int) -> None:
        self.done += count
        if self.bar is not None:
            self.bar.update(count)
            return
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
        print(
            f"{self.label}: {self.done}/{self.total} {self.unit} ({percent:.0f} %), "
            f"{rate:.3g} {self.unit}/s{eta}",
            file=self.stream,
            flush=True,
        )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
