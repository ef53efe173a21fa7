"""A text progress bar for a sweep, on a stream (stderr): one line, redrawn in place on a tty."""

from __future__ import annotations

import time
from typing import TextIO

from .evaluate import CaseResult

__all__ = ["ProgressBar"]


class ProgressBar:
    """``progress(done, total, result)`` for :func:`~fbagen.sweep.run.run_sweep`.

    On a terminal the bar is redrawn in place; elsewhere (a log, a pipe) it
    prints a line at every tenth of the sweep and at the end.
    """

    def __init__(self, stream: TextIO, *, width: int = 30):
        if not isinstance(width, int) or width < 1:
            raise ValueError(f"width must be a positive integer, not {width!r}")
        self.stream, self.width = stream, width
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.start = time.perf_counter()
        self.refused = self.failed = 0
        self._last_decile = -1

    def __call__(self, done: int, total: int, result: CaseResult) -> None:
        self.refused += result.reason is not None
        self.failed += result.reason is None and not result.passed
        decile = 10 * done // max(total, 1)
        if not self.tty and decile == self._last_decile and done < total:
            return
        self._last_decile = decile
        fill = self.width * done // max(total, 1)
        bar = "#" * fill + "." * (self.width - fill)
        line = (f"fbagen: sweep [{bar}] {done}/{total} cases, {self.failed} failed, "
                f"{self.refused} refused, {time.perf_counter() - self.start:.1f} s")
        end = "\r" if self.tty and done < total else "\n"
        print(line, file=self.stream, end=end, flush=True)
