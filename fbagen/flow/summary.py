"""``summary.json`` of ``fbagen build``: every figure, JSON-able, deterministic; the paper table."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from .. import __version__
from ..boards import Board, load_board
from ..config import Architecture, CoefficientMode, DesignConfig, ObserverMode
from ..design.summary import DesignSummary
from ..export.synth import Resources, capacity, overflows
from ..fixed.cost import XC7_LOGIC_SHARE, parallel_cost, serial_cost
from ..fixed.specsheet import SpecSheet
from ..fixed.comparison import CompareSummary
from ..fixed.summary import QuantizeSummary
from ..hdl.choose import resolve_architecture
from ..records import Document, Record, jsonable
from .options import BuildOptions
from .stages import (PAPER_CLAIMS, ArchitectureTable, CosimRun, CosimStage, FloatStage,
                     GenerateStage, PaperRun, PaperStats)

__all__ = ["PaperRow", "paper_table", "board_fit", "CoreTiming", "TimingSection",
           "timing_section", "bit_exact_basis", "Refusal", "Verdict", "BoardInfo",
           "BuildSettings", "GeneratedSummary", "BuildSummary", "summary_of", "to_json"]


def _agrees(ours: float | None, paper: float, tol: float) -> bool | None:
    if ours is None or not math.isfinite(ours):
        return None
    return abs(ours / paper - 1) <= tol


@dataclass(frozen=True)
class PaperRow(Record):
    """One of the paper's figures beside this design's, and whether they agree (``None``:
    not judged, as ``rule`` says)."""

    figure: str
    paper: str
    paper_value: float | None
    fbagen: str | None
    fbagen_value: float | None
    agrees: bool | None
    rule: str


def paper_table(cfg: DesignConfig, fs: FloatStage, runs: tuple[PaperRun, ...]
                ) -> tuple[PaperRow, ...]:
    """The paper's figures next to this design's (README "Paper against fbagen")."""
    s = fs.summary
    iu, du = cfg.plant.input_unit, cfg.plant.displacement_unit
    bw = s.bandwidth_hz.full_state
    step = s.step
    sine200 = next((r for r in runs if r.kind == "sine" and r.stats.frequency_hz == 200.0),
                   None)
    d200 = None if sine200 is None else sine200.stats.steady_state_displacement * 2.5
    sines = [r for r in runs if r.kind == "sine"]
    squares = [r for r in runs if r.kind == "square"]
    followed = all(r.stats.steady_state_error_db < -10 for r in sines) and \
        s.stable and step is not None and step.settling_time_s is not None
    max_d = None if step is None else step.max_displacement
    return (
        PaperRow(figure="Fig. 3: -10 dB bandwidth of |e/F|, e(k) = F(k) - U(k-l) (full state)",
                 paper="about 1000 Hz", paper_value=PAPER_CLAIMS["bandwidth_hz"],
                 fbagen=None if bw is None else f"{bw:.1f} Hz", fbagen_value=bw,
                 agrees=_agrees(bw, PAPER_CLAIMS["bandwidth_hz"], 0.1),
                 rule="within 10 %"),
        PaperRow(figure="Fig. 3: phase of e/F flat up to 383.1 Hz",
                 paper="383.1 Hz", paper_value=PAPER_CLAIMS["phase_flat_to_hz"],
                 fbagen=None if fs.phase_at_claim_deg is None
                 else f"{fs.phase_at_claim_deg:.0f} deg at 383.1 Hz (the phase drifts slowly)",
                 fbagen_value=fs.phase_at_claim_deg, agrees=None,
                 rule="not judged: the paper gives no phase value"),
        PaperRow(figure=f"Fig. 5: max displacement, {step.amplitude if step else 2.5:g} "
                           f"{iu} step",
                 paper="60 um", paper_value=PAPER_CLAIMS["step_max_displacement_um"],
                 fbagen=None if not step else f"{max_d:.2f} {du}",
                 fbagen_value=max_d,
                 agrees=_agrees(max_d, PAPER_CLAIMS["step_max_displacement_um"], 0.2),
                 rule="within 20 %"),
        PaperRow(figure=f"Fig. 6d / 11d: displacement at 200 Hz, 2.5 {iu}",
                 paper="~5 um (experiment)", paper_value=PAPER_CLAIMS["displacement_200hz_um"],
                 fbagen=None if d200 is None else f"{d200:.2f} {du} (2.5 x the 1 {iu} run)",
                 fbagen_value=d200,
                 agrees=_agrees(d200, PAPER_CLAIMS["displacement_200hz_um"], 0.3),
                 rule="within 30 %"),
        PaperRow(figure="Figs. 4, 6: squares 0.5 / 2.5 g and sines 25 / 200 / 500 Hz followed",
                 paper="yes", paper_value=None,
                 fbagen=("steady-state error " + ", ".join(
                     f"{r.stats.steady_state_error_db:.0f} dB ({r.stats.frequency_hz:g} Hz)"
                     for r in sines) + "; squares: " + ", ".join(
                     f"{r.stats.scenario} rms error {r.stats.rms_error:.3g} {iu}"
                     for r in squares)),
                 fbagen_value=None, agrees=bool(followed),
                 rule="every sine's steady-state error below -10 dB and the step settles"),
    )


def board_fit(cfg: DesignConfig, fixed, gen: GenerateStage | None,
              device: str) -> tuple[bool | None, str | None]:
    """``(fits, note)``: whether the design fits the board's ``device``, and how that is known.

    Synthesised (the board design's Yosys or nextpnr counts): ``note`` is ``None``.
    Not synthesised, on a 7-series board: the cost model's count of the configured core
    (:mod:`fbagen.fixed.cost`, the ``fbagen quantize`` table's), labelled in ``note`` as
    a model's. Runtime coefficients (the model prices constant ones), an unknown device,
    or no generated design: ``(None, None)``.
    """
    if gen is None:
        return None, None
    fit = gen.description.get("fit")
    if fit:
        return bool(fit["fits"]), None
    if fixed is None or capacity(device) is None or \
            cfg.hdl.coefficients is CoefficientMode.RUNTIME:
        return None, None
    dp = fixed.fd.datapath
    arch, lanes = resolve_architecture(cfg.hdl, dp)
    c = serial_cost(dp, lanes) if arch is Architecture.SERIAL else parallel_cost(dp)
    over = overflows(Resources(c.tiles, c.lut, c.ff, 0), device)
    note = (f"cost model: {c.tiles} DSP48E1, {c.lut} LUT, {c.ff} FF, core alone"
            + (f"; over: {'; '.join(over)}" if over else "") + "; not synthesised")
    return not over, note


@dataclass(frozen=True)
class CoreTiming(Record):
    """A core's xc7 logic-only timing estimate, against the period's logic share."""

    label: str
    configured: bool
    latency_cycles: int
    arrival_ns: float
    logic_levels: int | None
    start: str
    end: str
    tool: str
    within_budget: bool


@dataclass(frozen=True)
class TimingSection(Record):
    """``summary.json["timing"]``: the target, whether it is met and on what basis, the
    board's place and route (its description's ``timing``) and each core's xc7 estimate."""

    target_hz: float
    period_ns: float
    met: bool | None
    basis: str
    board: Document | None
    cores_xc7_estimate: tuple[CoreTiming, ...]
    note: str | None


def timing_section(cfg: DesignConfig, gen: GenerateStage | None,
                   archs: ArchitectureTable | None) -> TimingSection:
    """The board's place and route, and each core's xc7 estimate (:class:`TimingSection`).

    ``met`` is the verdict: nextpnr's post-route slack where fbagen ran the
    board's flow (ECP5), else the configured core's xc7 logic-only arrival
    against :data:`XC7_LOGIC_SHARE` of the period (an estimate, said so);
    ``None`` when neither was measured.
    """
    period_ns = 1e9 / cfg.hdl.clock_hz
    board = None if gen is None else gen.description.get("timing")
    rows = []
    for r in (() if archs is None else archs.rows):
        t = r.timing
        if t is not None:
            arrival = 1e9 / t.fmax_hz
            rows.append(CoreTiming(r.label, r.configured, r.latency_cycles, arrival,
                                   t.logic_levels, t.start, t.end, t.tool,
                                   arrival <= XC7_LOGIC_SHARE * period_ns))
    if board:
        met, basis = bool(board["met"]), "nextpnr-ecp5 post-route (board at its pins)"
    elif any(r.configured for r in rows):
        met = next(r.within_budget for r in rows if r.configured)
        basis = (f"xc7 estimate of the configured core: logic only, no routing, within "
                 f"{XC7_LOGIC_SHARE:.0%} of the {period_ns:g} ns period")
    else:
        met, basis = None, "not measured (no synthesis)"
    return TimingSection(cfg.hdl.clock_hz, period_ns, met, basis, board, tuple(rows),
                         None if archs is None else archs.timing_note)


def bit_exact_basis(cfg: DesignConfig, opts: BuildOptions,
                    runs: tuple[CosimRun, ...] | None) -> str | None:
    """What ``verdict["bit_exact"]`` rests on, one phrase per co-simulation run:
    ``"core 2000 samples, pins 20 samples = 0.2 ms"`` (a run on another backend than the
    build's names it: ``"pins in verilator 20000 samples = 200 ms"``); None without a run."""
    if not runs:
        return None
    parts = []
    for r in runs:
        where = "core" if r.level == "core" else "pins"
        if r.backend != opts.backend.value:
            where += f" in {r.backend}"
        n = r.samples
        span = "" if r.level == "core" else f" = {n / cfg.rate_hz * 1e3:.4g} ms"
        parts.append(f"{where} {n} samples{span}")
    return ", ".join(parts)


@dataclass(frozen=True)
class Refusal(Record):
    """A stage that refused the design, the later stages it skipped, and why."""

    stage: str
    skipped: tuple[str, ...]
    reason: str


@dataclass(frozen=True)
class Verdict(Record):
    """Whether the build is what it claims: stable, proved, bit-exact, fits, meets timing.

    ``None``: not known (the stage did not run). ``complete`` needs every stage done
    and the timing not failed; ``float_only`` is the paper's idealisation (every
    state measured), whose refused hardware stages are expected, not a failure.
    """

    float_stable: bool
    overflow_proved: bool | None
    bit_exact: bool | None
    bit_exact_basis: str | None
    fits_board: bool | None
    #: None: synthesised (or not known); else the cost model's estimate, said so.
    fits_board_note: str | None
    delay_budget_cycles_off: int | None
    timing_met: bool | None
    complete: bool
    float_only: bool

    @property
    def verified(self) -> bool:
        """False when a co-simulation run was not bit-exact, or the timing was not met."""
        return self.bit_exact is not False and self.timing_met is not False

    @property
    def refused(self) -> bool:
        """True when a stage the design asked for was refused (a float-only design, with a
        full-state observer, asks for no hardware stage)."""
        return not self.complete and not self.float_only

    @property
    def exit_code(self) -> int:
        """``fbagen build``'s exit code: 0 built and verified, 1 a co-simulation mismatch or
        the timing not met, 3 a stage the design asked for was refused (the directory is
        written either way)."""
        return 1 if not self.verified else 3 if self.refused else 0


@dataclass(frozen=True)
class BoardInfo(Record):
    """The board the build is for."""

    name: str
    part: str
    device: str


@dataclass(frozen=True)
class BuildSettings(Record):
    """The build's options that enter its figures."""

    backend: str
    core_samples: int
    top_samples: int
    verilator_pins: int
    synth: bool


@dataclass(frozen=True)
class GeneratedSummary(Record):
    """The generated files' names, and the top level's description (``fbagen_top.json``)."""

    files: tuple[str, ...]
    top: Document


@dataclass(frozen=True, eq=False)
class BuildSummary(Record):
    """``summary.json``: every figure of the build (:func:`summary_of`); no wall times or
    paths, so that two builds of one design are byte-identical."""

    fbagen: str
    config: str
    board: BoardInfo
    settings: BuildSettings
    verdict: Verdict
    refused: tuple[Refusal, ...]
    design: DesignSummary
    paper_scenarios: tuple[PaperStats, ...]
    paper_vs_fbagen: tuple[PaperRow, ...]
    quantize: QuantizeSummary | None
    compare: CompareSummary | None
    generate: GeneratedSummary | None
    architectures: ArchitectureTable | None
    timing: TimingSection
    cosim: CosimStage | None
    spec_sheet: SpecSheet | None


def summary_of(cfg: DesignConfig, opts: BuildOptions, fs: FloatStage, runs, fixed, compare,
               gen, archs, cosim, refused: tuple[Refusal, ...], spec=None,
               board: Board | None = None) -> BuildSummary:
    """Every figure of the build (:class:`BuildSummary`).

    ``verdict.complete`` needs every stage done and the timing not failed
    (:func:`timing_section`). ``board`` is ``opts.board``'s, loaded when not given.
    """
    board = load_board(opts.board) if board is None else board
    timing = timing_section(cfg, gen, archs)
    cos_runs = None if cosim is None else cosim.runs
    bit_exact = None if not cos_runs else all(r.passed for r in cos_runs)
    delay = None if gen is None else gen.description["delay"]
    fits, fit_note = board_fit(cfg, fixed, gen, board.part.device)
    verdict = Verdict(
        float_stable=bool(fs.summary.stable),
        overflow_proved=None if fixed is None else bool(fixed.fd.overflow_proved),
        bit_exact=bit_exact, bit_exact_basis=bit_exact_basis(cfg, opts, cos_runs),
        fits_board=fits, fits_board_note=fit_note,
        delay_budget_cycles_off=None if delay is None else delay["mismatch_cycles"],
        timing_met=timing.met, complete=not refused and timing.met is not False,
        float_only=cfg.observer.mode is ObserverMode.FULL_STATE)
    return BuildSummary(
        fbagen=__version__, config=cfg.name,
        board=BoardInfo(board.name, board.part.name, board.part.device),
        settings=BuildSettings(opts.backend.value, opts.samples, opts.top_samples,
                               opts.verilator_pins,
                               bool(gen.synth) if gen is not None else opts.synth),
        verdict=verdict, refused=tuple(refused), design=fs.summary,
        paper_scenarios=tuple(r.stats for r in runs),
        paper_vs_fbagen=paper_table(cfg, fs, runs),
        quantize=None if fixed is None else fixed.summary,
        compare=None if compare is None else compare.summary,
        generate=None if gen is None else GeneratedSummary(tuple(sorted(gen.files)),
                                                           gen.description),
        architectures=archs, timing=timing, cosim=cosim,
        spec_sheet=spec)


def to_json(obj) -> str:
    """The text of ``summary.json`` (sorted keys, two-space indent, trailing newline)."""
    return json.dumps(jsonable(obj), indent=2, sort_keys=True, allow_nan=False) + "\n"
