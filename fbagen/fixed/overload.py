"""The overload recovery table: does the bit-true loop re-lock after each overload, and how fast?

``fbagen overload CONFIG`` runs a grid of overload cases (:func:`default_grid`)
on the bit-true closed loop (:func:`fbagen.fixed.loops.run_loops`, the ZOH
truth plant, the ADC noise of the design file), each with the faults of
:mod:`fbagen.fixed.faults` (the same :class:`~fbagen.fixed.faults.Fault`
objects the co-simulation takes). :mod:`fbagen.cosim.overload` spot-checks a
few rows through a co-simulation backend (the hardware matches the model
word for word on the same run).

Locked
------
There is one definition of *locked*, :func:`~fbagen.fixed.lock.lock_recovery`
(:mod:`fbagen.fixed.lock`), used everywhere (table, tests, the build's spec sheet,
the sweep): every row is judged by it, with :func:`~fbagen.fixed.lock.default_criterion`
unless the table is given another criterion.

*Clipping flagged* is the fraction of the overload's samples in which the
status word counted a saturation event (``hits``: the events of the sample,
from the model's unsaturated count).

Engines
-------
Every case's loop runs through one call site, :func:`run_cases`, which
returns one :class:`~fbagen.fixed.loop.FixedRun` per case. Cases of similar
length run together as the rows of one :func:`~fbagen.fixed.loops.run_loops`
call (each padded to its group's longest and cut back: the loop is causal);
with :attr:`Engine.AUTO <fbagen.fixed.loops.Engine.AUTO>`, a group of fewer
than :data:`MIN_BATCH` cases goes through the interpreter case by case
(faster there), and a datapath the batch engine refuses through the
interpreter. The engines give the same runs word for word, so the same table.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field, replace
from typing import Any, Sequence

import numpy as np

from ..config import DesignConfig, Scenario
from ..config.schema import ScenarioKind
from ..errors import DesignError
from ..model.truth import LoopSetup, TruthPlant, truth_plant
from .design import FixedDesign
from .faults import Fault, FaultKind, adc_overrides, apply_shocks, check_faults
from .lock import LockCriterion, default_criterion, lock_recovery, tracking_error
from .loop import FixedRun
from .loops import BatchRun, Engine, LoopInputs, run_loops, scenario_inputs

__all__ = ["Background", "OverloadCase", "CaseInput", "OverloadRow", "OverloadTable",
           "default_grid", "case_input", "stacked_inputs", "length_groups", "run_cases",
           "row_of", "overload_table", "SINE_HZ", "SINE_G", "MIN_BATCH", "PAD_RATIO"]

#: The background sine of the grid: 1 g (input units) at 200 Hz.
SINE_HZ, SINE_G = 200.0, 1.0
PRE_S = 20e-3            # the loop runs this long before an overload (settled)
POST_S = 60e-3           # and this long after it ends


# ------------------------------------------------------------------ the cases

class Background(enum.Enum):
    """What the sensor measures around the overload."""

    REST = "rest"                #: no input (ADC noise only)
    SINE = "sine"                #: the 1 g, 200 Hz sine


@dataclass(frozen=True)
class OverloadCase:
    """One row of the table: a background, the faults, and the run's length."""

    group: str
    name: str
    background: Background
    faults: tuple
    samples: int
    phase_deg: float | None = None       # of the sine at the overload's start

    @property
    def k0(self) -> int:
        return min(f.k0 for f in self.faults)

    @property
    def end(self) -> int:
        return max(f.end for f in self.faults)

    def scenario(self, cfg: DesignConfig) -> Scenario:
        """The background as a scenario of the run's length (its ADC noise seed 0)."""
        d = self.samples * cfg.t0
        if self.background is Background.REST:
            return Scenario("rest", ScenarioKind.STEP, d, amplitude=0.0, start_s=0.0)
        return Scenario("sine_1g", ScenarioKind.SINE, d, amplitude=SINE_G, frequency_hz=SINE_HZ)


def _samples(s: float, cfg: DesignConfig) -> int:
    return max(1, round(s / cfg.t0))


def default_grid(cfg: DesignConfig, *, phases: int = 8) -> list[OverloadCase]:
    """The grid of issue 11 (at least).

    * ADC glitches of 1, 2, 5 and 50 samples at either rail, at rest and on the sine;
    * the ADC stuck at code 0 for 50 and 500 samples, at rest and on the sine;
    * shocks of 5, 25 and 100 g for 0.1, 1, 2 and 10 ms, at rest and at
      ``phases`` phases of the 1 g 200 Hz sine (``g`` is the input unit);
    * a sustained over-range: 5 g for 1 s (replacing the sine), then the sine again;
      and the same at 1.25 times the DAC's full scale (5 g is within the clip
      level of a design whose DAC holds more, as ``examples/hardware.toml``'s 32 g).

    Every overload starts 20 ms into the run (the loop settled on its
    background) and the run goes on 60 ms after it ends.
    """
    pre, post = _samples(PRE_S, cfg), _samples(POST_S, cfg)
    period = 1.0 / (SINE_HZ * cfg.t0)
    cases: list[OverloadCase] = []
    bgs = (Background.REST, Background.SINE)

    def add(group, name, bg, fault, phase=None):
        cases.append(OverloadCase(group, name, bg, (fault,), fault.end + post, phase))

    for bg in bgs:
        for high in (True, False):
            for n in (1, 2, 5, 50):
                add("adc glitch", f"ADC at {'+' if high else '-'}FS x{n}", bg,
                    Fault.rail(pre, n, high=high), 0.0 if bg is Background.SINE else None)
    for bg in bgs:
        for n in (50, 500):
            add("adc stuck", f"ADC stuck at 0 x{n}", bg, Fault.stuck(pre, n, 0),
                0.0 if bg is Background.SINE else None)
    for amp in (5.0, 25.0, 100.0):
        for ms in (0.1, 1.0, 2.0, 10.0):
            n = _samples(ms * 1e-3, cfg)
            add("shock", f"shock {amp:g} g {ms:g} ms", Background.REST,
                Fault.shock(pre, n, amp))
            for i in range(phases):
                k0 = pre + round(i * period / phases)
                ph = (k0 * SINE_HZ * cfg.t0 % 1.0) * 360.0
                add("shock", f"shock {amp:g} g {ms:g} ms", Background.SINE,
                    Fault.shock(k0, n, amp), ph)
    add("sustained", "5 g for 1 s, then the sine", Background.SINE,
        Fault.overrange(pre, _samples(1.0, cfg), 5.0), 0.0)
    past = 1.25 * cfg.dac.full_scale         # beyond what the coil can balance: really clipped
    add("sustained", f"{past:g} g for 1 s, then the sine", Background.SINE,
        Fault.overrange(pre, _samples(1.0, cfg), past), 0.0)
    return cases


@dataclass(frozen=True, eq=False)
class CaseInput:
    """What one case's closed-loop run is given: the acceleration, the ADC noise, the ADC
    rewrites, ``(samples, 1)`` each (the override ``(mask, code)`` per sample)."""

    f0: np.ndarray
    f1: np.ndarray
    noise: np.ndarray
    override: tuple[np.ndarray, np.ndarray]     # (mask, code) per sample


def case_input(cfg: DesignConfig, case: OverloadCase) -> CaseInput:
    """The inputs of ``case``'s run: as :func:`fbagen.cosim.front.cosimulate` builds them."""
    f0, f1, v = scenario_inputs(cfg, case.scenario(cfg), case.samples)
    faults = check_faults(case.faults, case.samples, cfg.adc.bits)
    f0, f1 = apply_shocks(faults, f0, f1)
    mask, code = adc_overrides(faults, case.samples, cfg.adc.bits)
    if any(f.kind in (FaultKind.RESET, FaultKind.DROP) for f in faults):
        raise DesignError("the overload table takes ADC and input faults, not a reset or a "
                          "dropped sample")
    return CaseInput(f0, f1, v, (mask, code))


#: A group's runs are padded to at most this factor of its shortest run.
PAD_RATIO = 1.25
#: A group of fewer runs goes through the interpreter (:attr:`Engine.AUTO`): a batch step
#: costs about as much as eight interpreter samples (numpy's per-call overhead), so a
#: small batch of long runs (the grid's two sustained cases) is faster one by one.
MIN_BATCH = 8


def length_groups(lengths: Sequence[int], ratio: float = PAD_RATIO) -> list[list[int]]:
    """Indices of ``lengths`` in groups whose longest is at most ``ratio`` times the shortest."""
    order = sorted(range(len(lengths)), key=lambda i: lengths[i])
    groups: list[list[int]] = []
    for i in order:
        if groups and lengths[i] <= ratio * lengths[groups[-1][0]]:
            groups[-1].append(i)
        else:
            groups.append([i])
    return groups


def _pad(a: np.ndarray, n: int) -> np.ndarray:
    return np.concatenate([a, np.zeros(n - len(a), dtype=a.dtype)]) if len(a) < n else a


def stacked_inputs(truth: TruthPlant | Sequence[TruthPlant], inputs: Sequence[CaseInput],
                   n: int | None = None) -> LoopInputs:
    """Cases' inputs as the rows of one :class:`~fbagen.fixed.loops.LoopInputs`, each padded
    with zeros (no input, no noise, no ADC rewrite) to ``n`` samples (default: the longest)."""
    n = max(len(li.f0) for li in inputs) if n is None else n
    truth = truth if isinstance(truth, TruthPlant) else tuple(truth)
    return LoopInputs(
        truth, np.stack([_pad(li.f0[:, 0], n) for li in inputs]),
        np.stack([_pad(li.f1[:, 0], n) for li in inputs]),
        np.stack([_pad(li.noise[:, 0], n) for li in inputs]),
        adc_override=(np.stack([_pad(np.asarray(li.override[0], dtype=bool), n)
                                for li in inputs]),
                      np.stack([_pad(np.asarray(li.override[1], dtype=np.int64), n)
                                for li in inputs])))


def _case_runs(br: BatchRun, lengths: Sequence[int]) -> list[FixedRun]:
    """Each row of ``br`` cut back to its case's own samples, as one run."""
    names = list(br.state_names)
    out = []
    for b, m in enumerate(lengths):
        per_node = br.node_hits[b, :m]            # the run's own samples, not the padding
        hits = per_node.sum(axis=1, dtype=np.int64)
        ev = {name: int(c) for name, c in zip(br.event_names, per_node.sum(axis=0))}
        out.append(FixedRun(br.adc[b, :m], br.dac[b, :m], br.accel[b, :m], br.flags[b, :m],
                            br.count[b, :m], br.x[b, :m], names, [], ev, hits))
    return out


def run_cases(cfg: DesignConfig, fd: FixedDesign, cases: Sequence[OverloadCase], *,
              engine: Engine = Engine.AUTO, progress=None,
              inputs: Sequence[CaseInput] | None = None) -> list[FixedRun]:
    """Every case's bit-true closed-loop run (the one call site of the engines; see the module).

    With :attr:`Engine.BATCH` or :attr:`Engine.INTERPRETER` every group runs on that
    engine (:attr:`Engine.BATCH` raises if it refuses the datapath). ``inputs`` are the
    cases' :func:`case_input` if already built; ``progress(i, n)`` is called after each
    group with the cases run so far.
    """
    return _run_cases(cfg, fd, cases, _setup(cfg, fd).truth, engine=engine, progress=progress,
                      inputs=inputs)[0]


def _setup(cfg: DesignConfig, fd: FixedDesign) -> LoopSetup:
    """The loop the cases run in: ``cfg``'s plant, not ``fd``'s own (a sweep judges the
    nominal design ``fd`` against each case's true plant, in ``cfg``), with ``fd``'s
    converters; made once a table."""
    return replace(fd.setup, truth=truth_plant(cfg.plant, cfg.delay_s, cfg.t0))


def _run_cases(cfg, fd, cases, truth: TruthPlant, *, engine, progress, inputs
               ) -> tuple[list[FixedRun], str]:
    """The runs, and the engine that ran the grid (``"batch"``, ``"interpreter"``)."""
    if not isinstance(engine, Engine):
        raise TypeError(f"engine must be an Engine, not {engine!r}")
    inputs = [case_input(cfg, c) for c in cases] if inputs is None else list(inputs)
    out: list[FixedRun | None] = [None] * len(inputs)
    used = Engine.INTERPRETER if engine is Engine.INTERPRETER else Engine.BATCH
    done = 0
    for group in length_groups([len(li.f0) for li in inputs]):
        if engine is Engine.AUTO and len(group) < MIN_BATCH:
            parts = [[i] for i in group]              # one by one, unpadded
            eng = Engine.INTERPRETER
        else:
            parts, eng = [group], engine
        for part in parts:
            br = run_loops(fd, stacked_inputs(truth, [inputs[i] for i in part]), eng,
                           record_hits=True)
            if len(part) >= MIN_BATCH and br.engine is Engine.INTERPRETER:
                used = Engine.INTERPRETER             # the batch engine refused the datapath
            for i, run in zip(part, _case_runs(br, [len(inputs[i].f0) for i in part])):
                out[i] = run
        done += len(group)
        if progress is not None:
            progress(done, len(inputs))
    return out, used.value


# ------------------------------------------------------------------ the table

@dataclass(frozen=True)
class OverloadRow:
    """One case's verdict."""

    group: str
    name: str
    background: str
    phase_deg: float | None
    k0: int
    end: int
    relocked: bool
    recovery_ms: float | None
    pre_rms: float
    peak_rms: float
    peak_x: float                #: max |X| from the overload's start (displacement units)
    flagged: float               #: fraction of the overload's samples with a saturation event
    events: int                  #: saturation events over the run

    def as_json(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class OverloadTable:
    """The rows, the criterion, and the run's cost."""

    rows: tuple
    criterion: LockCriterion
    samples: int
    wall_s: float
    spot_checks: tuple = field(default=())
    engine: str = "batch"        #: which engine ran the grid ("batch", "interpreter", ...)

    @property
    def samples_per_s(self) -> float:
        return self.samples / self.wall_s if self.wall_s > 0 else float("inf")

    @property
    def relocked(self) -> int:
        return sum(r.relocked for r in self.rows)

    @property
    def worst_recovery_ms(self) -> float | None:
        """The slowest recovery of the re-locked rows (None if none re-locked)."""
        t = [r.recovery_ms for r in self.rows if r.relocked]
        return max(t) if t else None

    def groups(self) -> list[dict]:
        """Rows merged by (group, name, background): re-locked count, worst recovery."""
        out: dict[tuple, dict] = {}
        for r in self.rows:
            g = out.setdefault((r.group, r.name, r.background),
                               {"group": r.group, "name": r.name, "background": r.background,
                                "cases": 0, "relocked": 0, "worst_recovery_ms": None,
                                "flagged_min": 1.0, "peak_x": 0.0})
            g["cases"] += 1
            g["relocked"] += r.relocked
            if r.relocked:
                g["worst_recovery_ms"] = max(g["worst_recovery_ms"] or 0.0, r.recovery_ms)
            g["flagged_min"] = min(g["flagged_min"], r.flagged)
            g["peak_x"] = max(g["peak_x"], r.peak_x)
        return list(out.values())

    def as_json(self) -> dict[str, Any]:
        """The JSON-able table (``fbagen overload --json``)."""
        c = self.criterion
        return {"criterion": {"definition": "e(k) = F(k) - U(k-l); locked from s* when every "
                              "window rms of e starting at or after s* is <= max(factor * "
                              "pre-fault rms, floor)", "window_samples": c.window,
                              "factor": c.factor, "hold_samples": c.hold, "floor": c.floor},
                "cases": len(self.rows), "relocked": self.relocked,
                "worst_recovery_ms": self.worst_recovery_ms,
                "samples": self.samples, "wall_s": self.wall_s, "engine": self.engine,
                "samples_per_s": self.samples_per_s,
                "groups": self.groups(), "rows": [r.as_json() for r in self.rows],
                "spot_checks": [s.as_json() for s in self.spot_checks]}


def row_of(setup: LoopSetup, case: OverloadCase, li: CaseInput, run: FixedRun,
           crit: LockCriterion) -> OverloadRow:
    """The verdict on one case's run in ``setup`` (the table's loop: its truth plant's delay,
    the design's DAC; :func:`~fbagen.fixed.lock.lock_recovery` on its tracking error)."""
    e = tracking_error(li.f0[:, 0], run.dac, setup.dac_lsb, setup.delay_samples)
    k0, end = case.k0, case.end
    rel = lock_recovery(e, k0, end, crit)
    hits = run.hits if run.hits is not None else np.zeros(len(run.dac))
    flagged = float(np.mean(np.asarray(hits[k0:end]) > 0))
    return OverloadRow(case.group, case.name, case.background.value, case.phase_deg, k0, end,
                       rel.relocked, None if rel.samples is None else rel.samples * setup.t0 * 1e3,
                       rel.pre_rms, rel.peak_rms, float(np.abs(run.x[k0:]).max()), flagged,
                       int(np.sum(hits)))


def overload_table(cfg: DesignConfig, fd: FixedDesign,
                   cases: Sequence[OverloadCase] | None = None, *,
                   criterion: LockCriterion | None = None, engine: Engine = Engine.AUTO,
                   progress=None) -> tuple[OverloadTable, list[FixedRun]]:
    """Run ``cases`` (default :func:`default_grid`) and judge each with
    :func:`~fbagen.fixed.lock.lock_recovery`.

    ``engine``: see :func:`run_cases`. Returns the table (without spot checks:
    :func:`fbagen.cosim.overload.overload_table` adds them) and the runs (in
    ``cases``' order).
    """
    cases = default_grid(cfg) if cases is None else list(cases)
    crit = default_criterion(cfg) if criterion is None else criterion
    setup = _setup(cfg, fd)
    t = time.perf_counter()
    inputs = [case_input(cfg, c) for c in cases]
    runs, used = _run_cases(cfg, fd, cases, setup.truth, engine=engine, progress=progress,
                            inputs=inputs)
    wall = time.perf_counter() - t
    rows = tuple(row_of(setup, c, li, r, crit) for c, li, r in zip(cases, inputs, runs))
    return OverloadTable(rows, crit, sum(c.samples for c in cases), wall, (), used), runs
