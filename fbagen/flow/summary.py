"""``summary.json`` of ``fbagen build``: every figure, JSON-able, deterministic; the paper table."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .. import __version__
from ..boards import Board, load_board
from ..config import Architecture, CoefficientMode, DesignConfig, ObserverMode
from ..export.synth import Resources, capacity, overflows
from ..fixed.cost import XC7_LOGIC_SHARE, parallel_cost, serial_cost
from ..hdl.choose import resolve_architecture
from .options import BuildOptions
from .stages import PAPER_CLAIMS, FloatStage, GenerateStage, PaperRun

__all__ = ["board_fit", "paper_table", "summary_of", "timing_section", "to_json"]


def _agrees(ours: float | None, paper: float, tol: float) -> bool | None:
    if ours is None or not math.isfinite(ours):
        return None
    return abs(ours / paper - 1) <= tol


def paper_table(cfg: DesignConfig, fs: FloatStage, runs: tuple[PaperRun, ...]) -> list[dict]:
    """The paper's figures next to this design's (README "Paper against fbagen")."""
    s = fs.summary
    iu, du = cfg.plant.input_unit, cfg.plant.displacement_unit
    bw = s["bandwidth_hz"]["full_state"]
    step = s["step"] or {}
    sine200 = next((r for r in runs if r.kind == "sine" and r.stats["frequency_hz"] == 200.0),
                   None)
    d200 = None if sine200 is None else sine200.stats["steady_state_displacement"] * 2.5
    sines = [r for r in runs if r.kind == "sine"]
    squares = [r for r in runs if r.kind == "square"]
    followed = all(r.stats["steady_state_error_db"] < -10 for r in sines) and \
        s["stable"] and step.get("settling_time_s") is not None
    return [
        {"figure": "Fig. 3: -10 dB bandwidth of |e/F|, e(k) = F(k) - U(k-l) (full state)",
         "paper": "about 1000 Hz", "paper_value": PAPER_CLAIMS["bandwidth_hz"],
         "fbagen": None if bw is None else f"{bw:.1f} Hz", "fbagen_value": bw,
         "agrees": _agrees(bw, PAPER_CLAIMS["bandwidth_hz"], 0.1),
         "rule": "within 10 %"},
        {"figure": "Fig. 3: phase of e/F flat up to 383.1 Hz",
         "paper": "383.1 Hz", "paper_value": PAPER_CLAIMS["phase_flat_to_hz"],
         "fbagen": None if fs.phase_at_claim_deg is None
         else f"{fs.phase_at_claim_deg:.0f} deg at 383.1 Hz (the phase drifts slowly)",
         "fbagen_value": fs.phase_at_claim_deg, "agrees": None,
         "rule": "not judged: the paper gives no phase value"},
        {"figure": f"Fig. 5: max displacement, {s['step']['amplitude'] if s['step'] else 2.5:g} "
                   f"{iu} step",
         "paper": "60 um", "paper_value": PAPER_CLAIMS["step_max_displacement_um"],
         "fbagen": None if not step else f"{step['max_displacement']:.2f} {du}",
         "fbagen_value": step.get("max_displacement"),
         "agrees": _agrees(step.get("max_displacement"),
                           PAPER_CLAIMS["step_max_displacement_um"], 0.2),
         "rule": "within 20 %"},
        {"figure": f"Fig. 6d / 11d: displacement at 200 Hz, 2.5 {iu}",
         "paper": "~5 um (experiment)", "paper_value": PAPER_CLAIMS["displacement_200hz_um"],
         "fbagen": None if d200 is None else f"{d200:.2f} {du} (2.5 x the 1 {iu} run)",
         "fbagen_value": d200,
         "agrees": _agrees(d200, PAPER_CLAIMS["displacement_200hz_um"], 0.3),
         "rule": "within 30 %"},
        {"figure": "Figs. 4, 6: squares 0.5 / 2.5 g and sines 25 / 200 / 500 Hz followed",
         "paper": "yes", "paper_value": None,
         "fbagen": ("steady-state error " + ", ".join(
             f"{r.stats['steady_state_error_db']:.0f} dB ({r.stats['frequency_hz']:g} Hz)"
             for r in sines) + "; squares: " + ", ".join(
             f"{r.stats['scenario']} rms error {r.stats['rms_error']:.3g} {iu}"
             for r in squares)),
         "fbagen_value": None, "agrees": bool(followed),
         "rule": "every sine's steady-state error below -10 dB and the step settles"},
    ]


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


def timing_section(cfg: DesignConfig, gen: GenerateStage | None, archs: dict | None) -> dict:
    """``summary.json["timing"]``: the board's place and route, and each core's xc7 estimate.

    ``met`` is the verdict: nextpnr's post-route slack where fbagen ran the
    board's flow (ECP5), else the configured core's xc7 logic-only arrival
    against :data:`XC7_LOGIC_SHARE` of the period (an estimate, said so);
    ``None`` when neither was measured.
    """
    period_ns = 1e9 / cfg.hdl.clock_hz
    board = None if gen is None else gen.description.get("timing")
    rows = []
    for r in (archs or {}).get("rows", ()):
        t = r.get("timing")
        if t is not None:
            arrival = 1e9 / t["fmax_hz"]
            rows.append({"label": r["label"], "configured": r["configured"],
                         "latency_cycles": r["latency_cycles"], "arrival_ns": arrival,
                         "logic_levels": t["logic_levels"], "start": t["start"], "end": t["end"],
                         "tool": t["tool"],
                         "within_budget": arrival <= XC7_LOGIC_SHARE * period_ns})
    if board:
        met, basis = bool(board["met"]), "nextpnr-ecp5 post-route (board at its pins)"
    elif any(r["configured"] for r in rows):
        met = next(r["within_budget"] for r in rows if r["configured"])
        basis = (f"xc7 estimate of the configured core: logic only, no routing, within "
                 f"{XC7_LOGIC_SHARE:.0%} of the {period_ns:g} ns period")
    else:
        met, basis = None, "not measured (no synthesis)"
    return {"target_hz": cfg.hdl.clock_hz, "period_ns": period_ns, "met": met, "basis": basis,
            "board": board, "cores_xc7_estimate": rows,
            "note": None if archs is None else archs.get("timing_note")}


def bit_exact_basis(cfg: DesignConfig, opts: BuildOptions, runs: list[dict] | None) -> str | None:
    """What ``verdict["bit_exact"]`` rests on, one phrase per co-simulation run:
    ``"core 2000 samples, pins 20 samples = 0.2 ms"`` (a run on another backend than the
    build's names it: ``"pins in verilator 20000 samples = 200 ms"``); None without a run."""
    if not runs:
        return None
    parts = []
    for r in runs:
        where = "core" if r["level"] == "core" else "pins"
        if r["backend"] != opts.backend.value:
            where += f" in {r['backend']}"
        n = r["samples"]
        span = "" if r["level"] == "core" else f" = {n / cfg.rate_hz * 1e3:.4g} ms"
        parts.append(f"{where} {n} samples{span}")
    return ", ".join(parts)


def summary_of(cfg: DesignConfig, opts: BuildOptions, fs: FloatStage, runs, fixed, compare,
               gen, archs, cosim, refused: list[dict], spec=None,
               board: Board | None = None) -> dict:
    """``summary.json``: every figure of the build, JSON-able, no wall times or paths.

    ``verdict["complete"]`` needs every stage done and the timing not failed
    (:func:`timing_section`). ``board`` is ``opts.board``'s, loaded when not given.
    """
    board = load_board(opts.board) if board is None else board
    timing = timing_section(cfg, gen, archs)
    cos_runs = None if cosim is None else cosim["runs"]
    bit_exact = None if not cos_runs else all(r["passed"] for r in cos_runs)
    delay = None if gen is None else gen.description["delay"]
    fits, fit_note = board_fit(cfg, fixed, gen, board.part.device)
    verdict = {
        "float_stable": bool(fs.summary["stable"]),
        "overflow_proved": None if fixed is None else bool(fixed.fd.overflow_proved),
        "bit_exact": bit_exact,
        "bit_exact_basis": bit_exact_basis(cfg, opts, cos_runs),
        "fits_board": fits,
        # None: synthesised (or not known); else the cost model's estimate, said so
        "fits_board_note": fit_note,
        "delay_budget_cycles_off": None if delay is None else delay["mismatch_cycles"],
        "timing_met": timing["met"],
        "complete": not refused and timing["met"] is not False,
        # The paper's idealisation (every state measured) has no hardware by intent: its
        # refused hardware stages are expected, not a failure of the build.
        "float_only": cfg.observer.mode is ObserverMode.FULL_STATE,
    }
    return {
        "fbagen": __version__,
        "config": cfg.name,
        "board": {"name": board.name, "part": board.part.name, "device": board.part.device},
        "settings": {"backend": opts.backend.value, "core_samples": opts.samples,
                     "top_samples": opts.top_samples, "verilator_pins": opts.verilator_pins,
                     "synth": bool(gen.synth) if gen is not None else opts.synth},
        "verdict": verdict,
        "refused": refused,
        "design": fs.summary,
        "paper_scenarios": [r.stats for r in runs],
        "paper_vs_fbagen": paper_table(cfg, fs, runs),
        "quantize": None if fixed is None else fixed.summary,
        "compare": None if compare is None else compare.summary,
        "generate": None if gen is None else {"files": sorted(gen.files),
                                              "top": gen.description},
        "architectures": archs,
        "timing": timing,
        "cosim": cosim,
        "spec_sheet": None if spec is None else spec.summary(),
    }


def _clean(v):
    """JSON-able and deterministic: numpy to Python, non-finite floats to ``None``."""
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, np.ndarray):
        return _clean(v.tolist())
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer, int)):
        return int(v)
    if isinstance(v, (np.floating, float)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, complex):
        return [_clean(v.real), _clean(v.imag)]
    if isinstance(v, Path):
        return v.as_posix()
    if hasattr(v, "value") and isinstance(getattr(v, "value"), (str, int)):   # enums
        return v.value
    return v


def to_json(obj) -> str:
    """The text of ``summary.json`` (sorted keys, two-space indent, trailing newline)."""
    return json.dumps(_clean(obj), indent=2, sort_keys=True, allow_nan=False) + "\n"
