"""The rows of the supervisor's and the coefficients' cost tables, and their resource columns
filled in from their synthesis jobs."""

from __future__ import annotations

import dataclasses
from concurrent.futures import Future
from dataclasses import dataclass
from typing import TypeVar

from ..records import Record

__all__ = ["SupervisorRow", "CoefficientModeRow", "filled_rows"]


@dataclass(frozen=True)
class SupervisorRow(Record):
    """The configured core with the lock supervisor on or off (:mod:`.supervisor_cost`)."""

    architecture: str
    lanes: int
    supervisor: bool
    latency_cycles: int
    interval_cycles: int
    DSP48E1: int | None = None
    LUT: int | None = None
    FF: int | None = None


@dataclass(frozen=True)
class CoefficientModeRow(Record):
    """The configured core with constant or runtime coefficients (:mod:`.coefficient_cost`)."""

    architecture: str
    lanes: int
    coefficients: str
    configured: bool
    latency_cycles: int
    interval_cycles: int
    multipliers: int
    DSP48E1: int | None = None
    LUT: int | None = None
    FF: int | None = None


Row = TypeVar("Row", SupervisorRow, CoefficientModeRow)


def filled_rows(rows: tuple[Row, ...], futures: tuple[Future | None, ...]) -> tuple[Row, ...]:
    """Wait for each row's synthesis (None: no synthesis) and fill in DSP48E1, LUT and FF."""
    out = []
    for row, fut in zip(rows, futures):
        if fut is not None:
            res = fut.result()
            row = dataclasses.replace(row, DSP48E1=res.dsp48e1, LUT=res.lut, FF=res.ff)
        out.append(row)
    return tuple(out)
