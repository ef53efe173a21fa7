"""A sweep's progress on a stream (stderr): its stages, and the cases as a bar with the failed
and refused ones so far (:mod:`fbagen.progress`)."""

from __future__ import annotations

from typing import TextIO

from ..progress import ProgressPrinter
from .evaluate import CaseResult

__all__ = ["ProgressBar", "CASES"]

#: The name of the cases' work on the printer (:func:`~fbagen.sweep.run.run_sweep`'s
#: ``stages`` starts it when the cluster gets them, the bar counts them).
CASES = "cases"


class ProgressBar:
    """``progress(done, total, result)`` for :func:`~fbagen.sweep.run.run_sweep`.

    Each case goes to :attr:`printer` (``fbagen sweep``'s, on ``stream``) as
    ``printer("cases", done, total, note)``, the note counting the failed and
    refused cases: a bar redrawn in place on a terminal, elsewhere a line every
    few seconds, and the done line at the end. Pass :attr:`printer` as
    ``run_sweep``'s ``stages`` too, so the work before the first case is told.
    """

    def __init__(self, stream: TextIO | None = None, *, width: int = 20):
        self.printer = ProgressPrinter("sweep", stream, width=width)
        self.refused = self.failed = 0

    def __call__(self, done: int, total: int, result: CaseResult) -> None:
        self.refused += result.reason is not None
        self.failed += result.reason is None and not result.passed
        self.printer(CASES, done, total, f"{self.failed} failed, {self.refused} refused")
