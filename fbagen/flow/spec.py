"""The build's spec-sheet stage: :mod:`fbagen.fixed.specsheet` plus a short overload table.

The recovery time after overload comes from a few rows of ``fbagen
overload``'s grid (:func:`build_cases`), judged by the one lock definition
(:func:`fbagen.cosim.overload.lock_recovery`); the whole grid is
``fbagen overload``'s.
"""

from __future__ import annotations

from dataclasses import replace

from ..config import DesignConfig
from ..fixed.overload import OverloadCase, default_grid, overload_table
from ..fixed.design import FixedDesign
from ..fixed.specsheet import SpecSheet, spec_sheet

__all__ = ["build_cases", "spec_stage"]

#: The rows of the grid the build runs: (group, name, background).
BUILD_ROWS = (("adc glitch", "ADC at +FS x2", "rest"),
              ("shock", "shock 25 g 1 ms", "rest"),
              ("shock", "shock 5 g 1 ms", "sine"))


def build_cases(cfg: DesignConfig) -> list[OverloadCase]:
    """A few rows of :func:`~fbagen.cosim.overload.default_grid` (the first of each name)."""
    grid = default_grid(cfg, phases=1)
    out = []
    for g, name, bg in BUILD_ROWS:
        c = next((c for c in grid if (c.group, c.name, c.background.value) == (g, name, bg)),
                 None)
        if c is not None:
            out.append(c)
    return out


def spec_stage(cfg: DesignConfig, fd: FixedDesign, f_hat_bandwidth_hz: float | None) -> SpecSheet:
    """The spec sheet with its short recovery table (a few seconds)."""
    sheet = spec_sheet(cfg, fd, bandwidth_f_hat_hz=f_hat_bandwidth_hz)
    table, _ = overload_table(cfg, fd, build_cases(cfg))
    rec = {"rows": [{"name": r.name, "background": r.background, "relocked": r.relocked,
                     "recovery_ms": r.recovery_ms, "flagged": r.flagged} for r in table.rows],
           "relocked": table.relocked, "cases": len(table.rows),
           "worst_recovery_ms": table.worst_recovery_ms,
           "definition": table.as_json()["criterion"]["definition"],
           "full_grid": "fbagen overload CONFIG"}
    return replace(sheet, recovery=rec)
