"""The overload table's hardware spot check: a few rows co-simulated, word for word.

The table itself (the grid, the one definition of *locked*, the bit-true
runs) is :mod:`fbagen.fixed.overload`'s. Here :func:`spot_check` runs a few of
its rows (:func:`spot_cases`) through a co-simulation backend and checks that
the core matches the bit-true model on every word, and that its DAC codes
equal the table's run; :func:`overload_table` is the analysis' table with
these checks added (``fbagen overload --cosim``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any, Sequence

import numpy as np

from ..config import DesignConfig
from ..fixed import overload as analysis
from ..fixed.design import FixedDesign
from ..fixed.loop import FixedRun
from ..fixed.lock import LockCriterion
from ..fixed.loops import Engine
from ..fixed.overload import OverloadCase, OverloadTable
from ..hdl.hardware import build_core
from ..progress import Progress, steps
from .front import Backend, cosimulate

__all__ = ["SpotCheck", "spot_cases", "spot_check", "overload_table"]


def overload_table(cfg: DesignConfig, fd: FixedDesign,
                   cases: Sequence[OverloadCase] | None = None, *,
                   criterion: LockCriterion | None = None, engine: Engine = Engine.AUTO,
                   progress=None, spot: Backend | None = None,
                   spot_progress: Progress | None = None) -> tuple[OverloadTable, list[FixedRun]]:
    """:func:`fbagen.fixed.overload.overload_table`, and with ``spot`` a backend, its
    :func:`spot_cases` co-simulated there (:func:`spot_check`; ``spot_progress``, of
    :mod:`fbagen.progress`, counts them) into :attr:`OverloadTable.spot_checks`."""
    cases = analysis.default_grid(cfg) if cases is None else list(cases)
    table, runs = analysis.overload_table(cfg, fd, cases, criterion=criterion, engine=engine,
                                          progress=progress)
    if spot is None:
        return table, runs
    chosen = spot_cases(cases)
    by_id = {id(c): r for c, r in zip(cases, runs)}
    checks = spot_check(cfg, fd, chosen, [by_id[id(c)] for c in chosen], backend=spot,
                        progress=spot_progress)
    return replace(table, spot_checks=tuple(checks)), runs


# ------------------------------------------------------------------ the hardware, spot-checked

@dataclass(frozen=True)
class SpotCheck:
    """One case's co-simulation over its first ``samples`` samples."""

    name: str
    background: str
    backend: str
    samples: int
    bit_exact: bool              #: the core's words equal the bit-true model's, every sample
    loop_equal: bool             #: its DAC codes equal the table's bit-true run's
    wall_s: float

    def as_json(self) -> dict[str, Any]:
        return dict(self.__dict__)


def spot_cases(cases: Sequence[OverloadCase]) -> list[OverloadCase]:
    """A few rows worth co-simulating: one glitch, one stuck ADC, one shock on the sine."""
    want = [("adc glitch", "rest"), ("adc stuck", "sine"), ("shock", "sine")]
    out = []
    for g, bg in want:
        c = next((c for c in cases if c.group == g and c.background.value == bg
                  and (g != "shock" or c.phase_deg and c.faults[0].n <= 100)), None)
        if c is not None:
            out.append(c)
    return out


def spot_check(cfg: DesignConfig, fd, cases: Sequence[OverloadCase], runs: Sequence[FixedRun], *,
               backend: Backend = Backend.AMARANTH, after: int = 300, core=None,
               progress: Progress | None = None) -> list[SpotCheck]:
    """Co-simulate each case to ``after`` samples past its overload's end.

    ``runs`` are the table's bit-true runs of ``cases``, compared on the DAC codes;
    ``progress`` (:mod:`fbagen.progress`) counts the cases done.
    """
    if core is None:
        core, _ = build_core(cfg, fd)
    out = []
    for case, run in steps(progress, f"co-simulation of {len(cases)} rows on {backend.value}",
                           list(zip(cases, runs))):
        n = min(case.samples, case.end + after)
        short = replace(case, samples=n)
        t = time.perf_counter()
        res = cosimulate(cfg, fd, short.scenario(cfg), samples=n, backend=backend, core=core,
                         faults=case.faults)
        wall = time.perf_counter() - t
        loop_equal = bool(np.array_equal(res.trace.vectors.dac, np.asarray(run.dac[:n])))
        out.append(SpotCheck(case.name, case.background.value, backend.value, n, res.bit_exact,
                             loop_equal, wall))
    return out
