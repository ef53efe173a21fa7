"""One sweep case: its design and fixed-point controller, then its figures at the true plant.

Two steps, so a design shared by many cases (a Monte Carlo study of plant
uncertainty varies no design key) is built once:

1. :func:`build_design`: the design file with the case's parameters, the float
   design and the proved fixed-point controller (:func:`~fbagen.fixed.pipeline.fixed_design`).
2. :func:`evaluate_case`: the true plant (delay, natural frequency, damping and
   gain off the design's), the analytic figures of the loop against it
   (:func:`~fbagen.design.noise.evaluate_point`, the noise sweep's), the delay
   margin, and a bit-true closed-loop step. :func:`evaluate_cases` runs the
   steps of all its cases (one design, many true plants and draws) in one
   call of the bit-true front (:func:`~fbagen.fixed.loops.run_loops`): the
   batch engine, or the interpreter when the batch engine refuses the
   datapath; both give the same words, so the same results.
   With ``recovery``, each case also runs :func:`recovery_cases`, a small
   subset of ``fbagen overload``'s grid, against its true plant in one more
   call, judged by the one definition of locked
   (:func:`~fbagen.fixed.lock.lock_recovery`).

A design the pipeline refuses, or a true plant that cannot exist, is a result
with its reason (:attr:`CaseStatus.REFUSED`), never an exception.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config import DesignConfig, Scenario, ScenarioKind, parse_config
from ..config.sweep import ParamOp, Uncertainty, override
from ..design.analysis import delay_robustness, spectral_radius
from ..design.controller import ControllerDesign
from ..design.noise import evaluate_point
from ..design.stimuli import adc_noise, stimulus
from ..design.synthesis import design_controller, make_loop
from ..errors import FbagenError
from ..fixed.design import FixedDesign
from ..fixed.faults import Fault
from ..fixed.lock import default_criterion, lock_recovery, tracking_error
from ..fixed.loop import FixedRun, run_fixed_loop
from ..fixed.loops import Engine, LoopInputs, run_loops
from ..fixed.overload import Background, OverloadCase, case_input, stacked_inputs
from ..fixed.pipeline import fixed_design
from ..model import Plant
from ..model.truth import TruthPlant, truth_plant
from .cases import Case

__all__ = ["CaseStatus", "BitTrueEngine", "DesignProduct", "CaseResult", "BitTrueFigures",
           "build_design", "evaluate_case", "evaluate_cases", "bit_true_run",
           "bit_true_figures", "true_plant", "delay_margin", "recovery_cases",
           "recovery_figures", "RecoveryFigures"]


class CaseStatus(str, enum.Enum):
    """Whether a case was evaluated."""

    OK = "ok"
    REFUSED = "refused"


class BitTrueEngine(str, enum.Enum):
    """Which engine runs the bit-true steps of a sweep's cases."""

    #: All cases of a call at once (:attr:`Engine.AUTO <fbagen.fixed.loops.Engine.AUTO>`:
    #: the batch engine, or the interpreter if it refuses the datapath).
    BATCH = "batch"
    #: Case by case through :func:`~fbagen.fixed.loop.run_fixed_loop`.
    INTERPRETER = "interpreter"


@dataclass(frozen=True, eq=False)
class DesignProduct:
    """A case's design, or why the pipeline refused it."""

    cfg: DesignConfig | None
    design: ControllerDesign | None
    fixed: FixedDesign | None
    refusal: str | None


def build_design(doc: dict, base_dir: str, name: str,
                 parameters: tuple[tuple[str, ParamOp, object], ...]) -> DesignProduct:
    """Design file + parameters -> float design -> proved fixed-point controller."""
    try:
        for key, op, value in parameters:
            doc = override(doc, key, op, value)
        cfg = parse_config(doc, Path(base_dir), name)
        design = design_controller(cfg)
        fd, _err = fixed_design(cfg, design)
    except FbagenError as exc:
        return DesignProduct(None, None, None, " ".join(str(exc).split()))
    return DesignProduct(cfg, design, fd, None)


@dataclass(frozen=True)
class CaseResult:
    """The figures of one case (``None`` where they do not apply).

    Analytic figures are of the linear loop against the case's true plant,
    with the design's converters; ``x_peak``, ``u_peak`` and
    ``saturation_events`` come from the bit-true closed-loop step.

    Attributes
    ----------
    case_id, draw : int
    parameters : dict
        ``{"scale:mpc.q_state": 0.1, ...}``.
    uncertainty : dict
        ``{"delay_samples": 1.0, "natural_frequency_pct": -3.2, ...}``.
    status : CaseStatus
    reason : str or None
        Why the case was refused.
    spectral_radius_nominal, spectral_radius : float
        At the design plant and at the true plant.
    stable : bool
        ``spectral_radius < 1``.
    bandwidth_u_hz, bandwidth_f_hat_hz : float
        Where ``|mu1/F|`` and ``|1 - F_hat/F|`` reach ``analysis.bandwidth_level_db``.
    noise_floor_u_ug, noise_floor_f_hat_ug : float
        In-band (``analysis.noise_band_hz``) RMS noise ASD, micro-g/sqrt(Hz).
    delay_margin_samples : float
        The largest ``d`` (half samples) for which every true delay within
        ``+-d`` of the design delay is stable at the case's plant; capped at
        ``evaluate.delay_margin_samples``.
    x_peak, u_peak : float
        Bit-true step: peak ``|X|`` (displacement unit) and ``|U|`` (input unit).
    saturation_events : int
        Saturations in the bit-true run (any node, the ADC and the DAC).
    relocked : bool
        Every overload of :func:`recovery_cases` re-locked (bit-true, at the true plant).
    recovery_ms : float
        The slowest of their recoveries after the overload's end (``None`` if one
        did not re-lock, or ``[evaluate] recovery = false``).
    overflow_proved : bool
        The fixed-point overflow proof holds (at the design plant).
    proof_margin : float
        The smallest capacity-over-bound ratio of the proof.
    passed : bool
        Evaluated, stable at the true plant and no saturation in the bit-true run.
    """

    case_id: int
    draw: int
    parameters: dict
    uncertainty: dict
    status: CaseStatus
    reason: str | None = None
    spectral_radius_nominal: float | None = None
    spectral_radius: float | None = None
    stable: bool | None = None
    bandwidth_u_hz: float | None = None
    bandwidth_f_hat_hz: float | None = None
    noise_floor_u_ug: float | None = None
    noise_floor_f_hat_ug: float | None = None
    delay_margin_samples: float | None = None
    x_peak: float | None = None
    u_peak: float | None = None
    saturation_events: int | None = None
    relocked: bool | None = None
    recovery_ms: float | None = None
    overflow_proved: bool | None = None
    proof_margin: float | None = None
    passed: bool = False

    def as_json(self) -> dict[str, Any]:
        """JSON-serialisable form (``status`` as its string)."""
        d = dataclasses.asdict(self)
        d["status"] = self.status.value
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "CaseResult":
        """The inverse of :meth:`as_json` (the cache)."""
        return cls(**{**d, "status": CaseStatus(d["status"])})


def true_plant(plant: Plant, natural_frequency_pct: float, damping_pct: float,
               gain_pct: float) -> Plant:
    """``plant`` with its natural frequency, damping ratio and gain ``1/M`` off by percent.

    ``M' = M/g``, ``C' = C w z/g``, ``K' = K w^2/g`` with ``w, z, g = 1 + pct/100``:
    ``sqrt(K'/M') = w sqrt(K/M)``, ``C'/(2 sqrt(K'M')) = z C/(2 sqrt(KM))``, ``1/M' = g/M``.
    """
    w, z, g = (1 + p / 100 for p in (natural_frequency_pct, damping_pct, gain_pct))
    return Plant(plant.mass / g, plant.damping * w * z / g, plant.stiffness * w * w / g,
                 plant.input_unit, plant.displacement_unit)


def delay_margin(cfg: DesignConfig, design: ControllerDesign, max_offset: int) -> float | None:
    """The largest ``d`` (half samples, up to ``max_offset``) stable for every delay
    error within ``+-d``, with the true plant ``cfg.plant``; ``None`` if even
    the design delay is unstable."""
    rows = delay_robustness(lambda tau: make_loop(cfg, design, quantized=False,
                                                  truth_delay_s=tau),
                            cfg.delay_s, cfg.t0, max_offset)
    margin = None
    for level in sorted({abs(r.offset_samples) for r in rows}):
        if not all(r.stable for r in rows if abs(r.offset_samples) <= level):
            break
        margin = level
    return margin


def bit_true_run(fd: FixedDesign, truth: TruthPlant, f0: np.ndarray, f1: np.ndarray,
                 noise: np.ndarray) -> FixedRun:
    """The bit-true controller ``fd`` (with its converters) in closed loop with ``truth``,
    through the interpreter."""
    return run_fixed_loop(fd.datapath, truth, fd.adc_lsb, fd.adc_bits, fd.dac_lsb, f0, f1,
                          noise, record_states=False)


@dataclass(frozen=True)
class BitTrueFigures:
    """What a sweep keeps of one bit-true run (see :class:`CaseResult`)."""

    x_peak: float
    u_peak: float
    saturation_events: int


def bit_true_figures(fd: FixedDesign, truths: list[TruthPlant], f0: np.ndarray,
                     f1: np.ndarray, noise: np.ndarray, *,
                     engine: BitTrueEngine = BitTrueEngine.BATCH
                     ) -> tuple[list[BitTrueFigures], BitTrueEngine]:
    """The bit-true runs of ``fd`` (with its converters) against each of ``truths``, and the
    engine that ran them.

    ``f0``, ``f1`` and ``noise`` are ``(runs, samples)``, row ``b`` for ``truths[b]``.
    All runs are the rows of one :func:`~fbagen.fixed.loops.run_loops` call: with
    :attr:`BitTrueEngine.BATCH` the batch engine, unless it refuses the datapath
    (then, as with :attr:`BitTrueEngine.INTERPRETER`, the interpreter). The
    figures are the same either way (the engines agree word for word).
    """
    if not isinstance(engine, BitTrueEngine):
        raise ValueError(f"engine must be a BitTrueEngine, not {engine!r}")
    br = run_loops(fd, LoopInputs(tuple(truths), f0, f1, noise),
                   Engine.AUTO if engine is BitTrueEngine.BATCH else Engine.INTERPRETER)
    return [BitTrueFigures(float(np.max(np.abs(br.x[b]))),
                           float(np.max(np.abs(br.dac[b]))) * fd.dac_lsb,
                           int(sum(br.events_of(b).values())))
            for b in range(br.batch)], BitTrueEngine(br.engine.value)


#: The overload subset of a sweep case: (name, background, sine phase in degrees).
RECOVERY_SUBSET = (("ADC at +FS x50", Background.REST, None),
                   ("shock 25 g 1 ms", Background.REST, None),
                   ("shock 25 g 1 ms", Background.SINE, 90.0))
RECOVERY_PRE_S, RECOVERY_POST_S = 8e-3, 35e-3    # the run around each overload


def recovery_cases(cfg: DesignConfig) -> list[OverloadCase]:
    """:data:`RECOVERY_SUBSET`: three rows of ``fbagen overload``'s grid, shorter runs.

    A 50-sample ADC rail (the gate), and 25 g (10 x 2.5 g) for 1 ms at rest and
    at 90 degrees of the 1 g 200 Hz sine (the DAC and ADC rail: the
    supervisor). Each overload starts 8 ms in (the pre-fault window: 3-8 ms),
    the run goes on 35 ms after it (the criterion's 5 ms window and 10 ms hold
    leave 20 ms to re-lock: issue 11's target).
    """
    pre, post = (max(1, round(s / cfg.t0)) for s in (RECOVERY_PRE_S, RECOVERY_POST_S))
    shock = max(1, round(1e-3 / cfg.t0))
    period = 1.0 / (200.0 * cfg.t0)
    k90 = pre + round(period / 4 - pre % period) % round(period)
    faults = (Fault.rail(pre, 50), Fault.shock(pre, shock, 25.0), Fault.shock(k90, shock, 25.0))
    return [OverloadCase("sweep", name, bg, (f,), f.end + post, ph)
            for (name, bg, ph), f in zip(RECOVERY_SUBSET, faults)]


@dataclass(frozen=True)
class RecoveryFigures:
    """What a sweep keeps of one true plant's overload runs (see :class:`CaseResult`)."""

    relocked: bool
    recovery_ms: float | None


def recovery_figures(fd: FixedDesign, truths: list[TruthPlant], cfg: DesignConfig
                     ) -> list[RecoveryFigures]:
    """:func:`recovery_cases` against each of ``truths``: one :func:`~fbagen.fixed.loops.run_loops`
    call for all of them (each case padded to the longest; the interpreter if the batch
    engine refuses the datapath: the same words, so the same figures).
    """
    cases = recovery_cases(cfg)
    inputs = [case_input(cfg, c) for c in cases]
    rows = [(t, li) for t in truths for li in inputs]
    br = run_loops(fd, stacked_inputs([t for t, _ in rows], [li for _, li in rows],
                                      max(c.samples for c in cases)))
    dacs = [br.dac[b] for b in range(len(rows))]
    crit = default_criterion(cfg)
    out = []
    for i, t in enumerate(truths):
        times = []
        for j, (c, li) in enumerate(zip(cases, inputs)):
            dac = dacs[i * len(cases) + j][:c.samples]
            e = tracking_error(li.f0[:, 0], dac, fd.dac_lsb, t.delay.samples)
            r = lock_recovery(e, c.k0, c.end, crit)
            times.append(r.samples * cfg.t0 * 1e3 if r.relocked else None)
        ok = all(v is not None for v in times)
        out.append(RecoveryFigures(ok, max(times) if ok else None))
    return out


def _f(v: float | None) -> float | None:
    return None if v is None else float(v)


def _refused(case: Case, columns: dict, reason: str) -> CaseResult:
    return CaseResult(case.case_id, case.draw, columns, _unc(case), CaseStatus.REFUSED, reason)


def _unc(case: Case) -> dict:
    return {u.value: v for u, v in case.uncertainty}


@dataclass(frozen=True, eq=False)
class _Pending:
    """A case's analytic result, waiting for its bit-true step's figures."""

    result: CaseResult
    truth: TruthPlant
    f0: np.ndarray
    f1: np.ndarray
    noise: np.ndarray


def _analytic(product: DesignProduct, case: Case, *, duration_s: float,
              step_amplitude: float | None, delay_margin_samples: int) -> CaseResult | _Pending:
    """A refused case's result, or the analytic figures and the bit-true step to run."""
    columns = {f"{op.value}:{k}": v for k, op, v in case.parameters}
    if product.refusal is not None:
        return _refused(case, columns, product.refusal)
    cfg, design, fd = product.cfg, product.design, product.fixed
    off = dict(case.uncertainty)
    for u in Uncertainty:
        if u.is_pct and not off[u] > -100:
            return _refused(case, columns, f"{u.value} = {off[u]:.6g} leaves no plant "
                                           "(it must be above -100)")
    tau = cfg.delay_s + off[Uncertainty.DELAY_SAMPLES] * cfg.t0
    if not tau > 0:
        return _refused(case, columns, f"delay_samples = {off[Uncertainty.DELAY_SAMPLES]:.6g} "
                                       f"makes the true delay {tau:.6g} s, not positive")
    plant = true_plant(cfg.plant, off[Uncertainty.NATURAL_FREQUENCY_PCT],
                       off[Uncertainty.DAMPING_PCT], off[Uncertainty.GAIN_PCT])
    true_cfg = dataclasses.replace(cfg, plant=plant)          # design delay: for the margin
    true_cfg_tau = dataclasses.replace(true_cfg, delay_s=tau)
    point = evaluate_point(true_cfg_tau, design)
    rho_nom = spectral_radius(make_loop(cfg, design, quantized=False))
    margin = delay_margin(true_cfg, design, delay_margin_samples) if delay_margin_samples \
        else None
    amp = cfg.analysis.step_amplitude if step_amplitude is None else step_amplitude
    sc = Scenario("sweep_step", ScenarioKind.STEP, duration_s, amplitude=amp,
                  seed=case.case_id)
    f0, f1 = stimulus(sc, cfg.t0, 1, cfg.base_dir)
    noise = adc_noise(sc, f0.shape[0], 1, cfg.adc.noise_rms_lsb * cfg.adc.lsb)
    stable = bool(point.stable)
    result = CaseResult(
        case.case_id, case.draw, columns, _unc(case), CaseStatus.OK, None,
        spectral_radius_nominal=float(rho_nom), spectral_radius=float(point.spectral_radius),
        stable=stable, bandwidth_u_hz=_f(point.bandwidth_hz),
        bandwidth_f_hat_hz=_f(point.bandwidth_f_hat_hz),
        noise_floor_u_ug=_f(point.noise_floor_u_ug),
        noise_floor_f_hat_ug=_f(point.noise_floor_f_hat_ug), delay_margin_samples=_f(margin),
        overflow_proved=all(r.proved for r in fd.proof),
        proof_margin=float(min(r.margin for r in fd.proof)))
    return _Pending(result, truth_plant(plant, tau, cfg.t0), f0[:, 0], f1[:, 0], noise[:, 0])


def evaluate_cases(product: DesignProduct, cases: list[Case], *, duration_s: float,
                   step_amplitude: float | None, delay_margin_samples: int,
                   engine: BitTrueEngine = BitTrueEngine.BATCH,
                   recovery: bool = False) -> list[CaseResult]:
    """The figures of each of ``cases``, all of ``product``'s design (see :class:`CaseResult`).

    The bit-true steps of the cases evaluated run together (:func:`bit_true_figures`);
    with ``recovery``, so do their overloads (:func:`recovery_figures`).
    """
    prepared = [_analytic(product, c, duration_s=duration_s, step_amplitude=step_amplitude,
                          delay_margin_samples=delay_margin_samples) for c in cases]
    pending = [p for p in prepared if isinstance(p, _Pending)]
    if not pending:
        return list(prepared)
    figures, _ = bit_true_figures(product.fixed, [p.truth for p in pending],
                                  np.stack([p.f0 for p in pending]),
                                  np.stack([p.f1 for p in pending]),
                                  np.stack([p.noise for p in pending]), engine=engine)
    rec = recovery_figures(product.fixed, [p.truth for p in pending], product.cfg) \
        if recovery else [None] * len(pending)
    by_id = {p.result.case_id: dataclasses.replace(
        p.result, x_peak=fig.x_peak, u_peak=fig.u_peak, saturation_events=fig.saturation_events,
        relocked=None if rf is None else rf.relocked,
        recovery_ms=None if rf is None else rf.recovery_ms,
        passed=p.result.stable and fig.saturation_events == 0)
        for p, fig, rf in zip(pending, figures, rec)}
    return [p if isinstance(p, CaseResult) else by_id[p.result.case_id] for p in prepared]


def evaluate_case(product: DesignProduct, case: Case, *, duration_s: float,
                  step_amplitude: float | None, delay_margin_samples: int,
                  recovery: bool = False) -> CaseResult:
    """The figures of one case (see :class:`CaseResult` and :func:`evaluate_cases`)."""
    return evaluate_cases(product, [case], duration_s=duration_s, step_amplitude=step_amplitude,
                          delay_margin_samples=delay_margin_samples, recovery=recovery)[0]
