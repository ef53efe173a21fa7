"""Fixed against float: ``fbagen compare``'s figures (:class:`CompareSummary`), the noise
floor, and the spectra behind the comparison plot (:class:`CompareData`)."""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.signal

from ..config import DesignConfig, Scenario
from ..design.closed_loop import simulate
from ..design.error import measurement_error
from ..design.noise import ug_per_unit
from ..design.run import run_scenario
from ..design.synthesis import DesignLoops, make_loop
from ..progress import Progress, stage, steps
from ..records import Record
from .analysis import bandwidth_of, reading_error
from .compare import limit_cycle_amplitude, one_step_error, shock_recovery
from .datapath import Dot, Integrate
from .design import FixedDesign
from .linear import LinearLoop, LoopInput
from .loop import run_fixed_loop
from .pipeline import run_fixed_scenario
from .summary import ResourceModel, resource_model

__all__ = ["SPECTRUM_SEGMENT", "CompareData", "welch_asd", "one_step_through_loop",
           "accel_values", "NoiseFloor", "noise_floor_check", "ShockSummary", "FloatFixed",
           "CompareSummary", "compare_summary"]

#: Welch segment of the closed-loop measurement-error spectra (Hann window, half
#: overlap): averaging a few segments makes a readable ASD; a single segment of a
#: square's record is a comb of its harmonics with noise-like scatter between.
SPECTRUM_SEGMENT = 1024


@dataclasses.dataclass(frozen=True, eq=False)
class CompareData:
    """Arrays behind the comparison plot."""

    freq_hz: np.ndarray
    bode_float: np.ndarray
    bode_fixed: np.ndarray
    psd_freq: np.ndarray
    error_asd_ug: np.ndarray
    adc_floor_ug: np.ndarray
    rounding_ug: np.ndarray
    t: np.ndarray
    one_step: np.ndarray
    spectra: dict
    #: ASD (ug/sqrt(Hz)) at the DAC output of the measured one-step error sequence
    #: run through the linear closed loop: like the ADC floor, shaped by the loop.
    one_step_closed_ug: np.ndarray | None = None
    #: The scenario of the one-step error and the spectra (not of the Bode curves).
    scenario: Scenario | None = None


def _band_rms(f: np.ndarray, asd: np.ndarray, band: tuple[float, float]) -> float:
    """RMS average of an ASD over a band (the "noise floor" of the band)."""
    sel = (f >= band[0]) & (f <= band[1])
    if not np.any(sel):
        sel = np.argsort(np.abs(f - band[1]))[:1]
    return float(np.sqrt(np.mean(asd[sel] ** 2)))


def _asd(x: np.ndarray, fs: float, unit_to_ug: float):
    f, p = scipy.signal.welch(x, fs, nperseg=min(len(x), 4096))
    return f, np.sqrt(p) * unit_to_ug


def welch_asd(x: np.ndarray, fs: float, unit_to_ug: float = 1.0,
              nperseg: int = SPECTRUM_SEGMENT) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies and one-sided ASD of ``x``: Welch, Hann window, half overlap.

    ``nperseg`` is capped at the record length; the result is in
    ``unit_to_ug`` times the unit of ``x`` per sqrt(Hz).
    """
    f, p = scipy.signal.welch(x, fs, window="hann", nperseg=min(len(x), nperseg),
                              noverlap=None, detrend="constant", scaling="density")
    return f, np.sqrt(p) * unit_to_ug


def one_step_through_loop(loop: LinearLoop, errors: np.ndarray) -> np.ndarray:
    """The DAC output (DAC LSB) of the closed loop driven only by ``errors`` at ``U``.

    ``errors[k]`` is the one-step error of sample ``k`` (DAC LSB), injected
    where it arises, as the error of the integrator's update ``u_next``; the
    loop then carries it on as the fixed controller's state does. The result
    is what those errors do to the DAC output in closed loop, to first order:
    the quantity to set against the ADC floor at ``U``, which is shaped by the
    same loop.
    """
    a, b, c, d = loop.matrices
    u_name, = (op.dst for op in loop.dp.ops if isinstance(op, Integrate))
    i = loop.input_index(LoopInput.OP, u_name)
    j = loop.node_names.index(loop.dp.output("dac"))
    x = np.zeros(a.shape[0])
    out = np.empty(len(errors))
    bi, cj, dji = b[:, i], c[j], d[j, i]
    for k, e in enumerate(np.asarray(errors, float)):
        out[k] = cj @ x + dji * e
        x = a @ x + bi * e
    return out


def accel_values(fd: FixedDesign, words: np.ndarray) -> np.ndarray:
    """The ``accel`` words (F_hat) in the input unit."""
    frac = fd.datapath.fmt(fd.datapath.output("accel")).frac_bits
    return np.asarray(words, dtype=float) * 2.0 ** -frac * fd.dac_lsb


@dataclasses.dataclass(frozen=True)
class NoiseFloor(Record):
    """The in-band noise floor of U at zero input (ug/sqrt(Hz)): measured against the model.

    ``measured``: the float controller with an ideal and with the quantising ADC, and the
    bit-true controller; ``measured_f_hat``: the bit-true run's reading F_hat.
    """

    band_hz: tuple[float, float]
    measured: dict[str, float]
    measured_f_hat: float
    analytic_adc: float
    analytic_adc_and_rounding: float
    analytic_rounding: float


def noise_floor_check(cfg: DesignConfig, fd: FixedDesign, samples: int = 65536,
                      progress: Progress | None = None,
                      loops: DesignLoops | None = None) -> NoiseFloor:
    """The in-band noise floor of U at zero input: measured against the analytic model.

    Three closed-loop runs share one ADC noise sequence: the float controller
    with an ideal ADC (noise only), the float controller with the quantising
    ADC, and the bit-true controller. The analytic floors are the ADC's
    (quantisation plus noise) alone and with the datapath's rounding added;
    the bit-true run verifies the latter. ``measured_f_hat`` is the floor of the
    bit-true run's ``accel`` words (F_hat), the reading the instrument gives.
    Values in ug/sqrt(Hz). ``progress`` (:mod:`fbagen.progress`) counts the runs.
    ``loops``: the float design's loops (:class:`~fbagen.design.synthesis.DesignLoops`),
    made here when not given.
    """
    truth = fd.truth
    to_ug = ug_per_unit(cfg.plant.input_unit)
    band, fs = cfg.analysis.noise_band_hz, cfg.rate_hz
    z = np.zeros((samples, 1))
    rng = np.random.default_rng(2024)
    v = rng.normal(0.0, cfg.adc.noise_rms_lsb * cfg.adc.lsb, z.shape)
    what = f"noise-floor runs ({samples} samples at zero input)"
    if progress is not None:
        progress(what, 0, 3)
    run = run_fixed_loop(fd.datapath, truth, fd.adc_lsb, fd.adc_bits, fd.dac_lsb, z, z, v,
                         record_states=False)
    if progress is not None:
        progress(what, 1, 3)
    ideal = simulate(make_loop(cfg, fd.design, quantized=False, setup=fd.setup)
                     if loops is None else loops.own, z, z, v)
    if progress is not None:
        progress(what, 2, 3)
    quant = simulate(make_loop(cfg, fd.design, quantized=True, setup=fd.setup)
                     if loops is None else loops.quantized, z, z, v)
    if progress is not None:
        progress(what, 3, 3)
    meas = {}
    nper = 16384
    # The lowest Welch bins leak the loop's large broadband (kHz) power: start at 3 bins.
    band = (max(band[0], 3 * fs / nper), band[1])
    for label, u in (("float, ideal ADC", ideal.u[:, 0]), ("float, quantised ADC", quant.u[:, 0]),
                     ("fixed", run.dac * cfg.dac.lsb)):
        f, a = scipy.signal.welch(u, fs, nperseg=nper)
        meas[label] = _band_rms(f, np.sqrt(a) * to_ug, band)
    f, a = scipy.signal.welch(accel_values(fd, run.accel), fs, nperseg=nper)
    f_hat = _band_rms(f, np.sqrt(a) * to_ug, band)
    lq = fd.linear_loop(quantized=True)
    f = np.geomspace(band[0], band[1], 64)
    adc_var = 1 / 12 + cfg.adc.noise_rms_lsb ** 2
    adc = _output_asd(lq, f, cfg, [(lq.input_index(LoopInput.ADC), adc_var)]) * to_ug
    rnd = _rounding_asd(lq, f, cfg) * to_ug
    return NoiseFloor(tuple(band), meas, f_hat, float(np.sqrt(np.mean(adc ** 2))),
                      float(np.sqrt(np.mean(adc ** 2 + rnd ** 2))),
                      float(np.sqrt(np.mean(rnd ** 2))))


@dataclasses.dataclass(frozen=True)
class ShockSummary(Record):
    """A shock of ``amplitude`` (10 x the input full scale) and how the loop recovers."""

    amplitude: float
    duration_s: float
    saturation_events: int
    recovery_time_s: float | None


@dataclasses.dataclass(frozen=True)
class FloatFixed(Record):
    """A figure of the float controller and of the bit-true one."""

    float: float
    fixed: float


@dataclasses.dataclass(frozen=True, eq=False)
class CompareSummary(Record):
    """Fixed against float on one scenario: ``fbagen compare --json``'s figures.

    The errors of U are the bit-true controller's one-step errors against the
    float controller fed the same ADC codes; ``measurement_error_rms`` is the RMS
    of ``e(k) = F(k) - U(k - l)`` of each run (float, ideal and quantised ADC; fixed).
    """

    scenario: str
    samples: int
    rms_error_dac_lsb: float
    max_error_dac_lsb: float
    rms_error_g: float
    max_error_g: float
    one_step_error_asd_ug_rthz: float
    rounding_noise_asd_ug_rthz_in_band: float
    adc_floor_ug_rthz_in_band: float
    bandwidth_hz: FloatFixed
    bandwidth_change_pct: float
    overflow_proved: bool
    saturation_events: dict[str, int]
    resource_model: ResourceModel
    noise_ratio_db: float
    noise_ratio_in_band_db: float
    measurement_error_rms: dict[str, float]
    noise_floor_ug_rthz: NoiseFloor
    limit_cycle_p2p_dac_lsb: float
    shock: ShockSummary


def compare_summary(cfg: DesignConfig, fd: FixedDesign, sc: Scenario,
                    progress: Progress | None = None, loops: DesignLoops | None = None
                    ) -> tuple[CompareSummary, CompareData]:
    """Fixed against float on one scenario, and the statistics the report needs.

    ``progress`` (:mod:`fbagen.progress`) hears of each run and analysis. ``loops``:
    the float design's loops (:class:`~fbagen.design.synthesis.DesignLoops`), made
    here when not given.
    """
    ideal_loop, quant_loop = (None, None) if loops is None else (loops.own, loops.quantized)
    truth = fd.truth
    to_ug = ug_per_unit(cfg.plant.input_unit)
    with stage(progress, f"bit-true run of {sc.name!r}"):
        run = run_fixed_scenario(cfg, fd, sc)
    err = one_step_error(fd, run)
    with stage(progress, "linear loop: bandwidths and noise spectra"):
        lq, lf = fd.linear_loop(quantized=True), fd.linear_loop(quantized=False)
        bw_q, bw_f = bandwidth_of(lq), bandwidth_of(lf)
        freq = np.geomspace(1.0, 0.45 * cfg.rate_hz, 400)
        fs = cfg.rate_hz
        pf, easd = _asd(err.errors * cfg.dac.lsb, fs, 1.0 * to_ug)
        _, closed = _asd(one_step_through_loop(lq, err.errors) * cfg.dac.lsb, fs, to_ug)
        floor = _adc_floor(lq, pf, cfg) * to_ug
        rounding = _rounding_asd(lq, pf, cfg) * to_ug
    ell = fd.design.delay_samples
    spectra = {}
    float_ideal, float_quant = [run_scenario(
        cfg, fd.design, sc, quantized=q, loop=quant_loop if q else ideal_loop)
        for q in steps(progress, f"float runs of {sc.name!r} (ideal, quantised ADC)",
                       (False, True))]
    for label, u in (("float, ideal ADC", float_ideal.result.u[:, 0]),
                     ("float, quantised ADC", float_quant.result.u[:, 0]),
                     ("fixed", run.dac * cfg.dac.lsb)):
        e = measurement_error(float_ideal.result.f[:, 0], u, ell)
        fe, ae = welch_asd(e, fs, to_ug)        # its own frequency axis (segment length)
        spectra[label] = {"rms": float(np.sqrt(np.mean(e ** 2))), "f": fe, "asd": ae}
    floor_check = noise_floor_check(cfg, fd, progress=progress, loops=loops)
    with stage(progress, "limit cycle at zero input"):
        lc = limit_cycle_amplitude(fd, truth)
    with stage(progress, "shock recovery"):
        shock = shock_recovery(fd, truth, 10 * fd.spec.input_full_scale)
    band = cfg.analysis.noise_band_hz
    summary = CompareSummary(
        scenario=sc.name, samples=int(run.dac.size),
        rms_error_dac_lsb=err.rms_lsb, max_error_dac_lsb=err.max_lsb,
        rms_error_g=err.rms_lsb * cfg.dac.lsb, max_error_g=err.max_lsb * cfg.dac.lsb,
        one_step_error_asd_ug_rthz=float(np.sqrt(np.mean(easd[1:] ** 2))),
        rounding_noise_asd_ug_rthz_in_band=_band_rms(pf, rounding, band),
        adc_floor_ug_rthz_in_band=_band_rms(pf, floor, band),
        bandwidth_hz=FloatFixed(bw_f, bw_q),
        bandwidth_change_pct=abs(bw_q - bw_f) / bw_f * 100,
        overflow_proved=fd.overflow_proved, saturation_events=run.events,
        resource_model=resource_model(fd), noise_ratio_db=fd.noise_ratio_db,
        noise_ratio_in_band_db=fd.noise_ratio_in_band_db,
        measurement_error_rms={k: v["rms"] for k, v in spectra.items()},
        noise_floor_ug_rthz=floor_check, limit_cycle_p2p_dac_lsb=lc,
        shock=ShockSummary(shock.amplitude, shock.duration_s, shock.total_events,
                           shock.recovery_time_s))
    data = CompareData(freq, reading_error(lf, freq), reading_error(lq, freq), pf, easd,
                       floor, rounding, np.arange(err.samples) * cfg.t0, err.errors,
                       {k: (v["f"], v["asd"]) for k, v in spectra.items()}, closed, sc)
    return summary, data


def _output_asd(loop: LinearLoop, freq: np.ndarray, cfg: DesignConfig,
                inputs: list[tuple[int, float]]) -> np.ndarray:
    """ASD at the DAC output (input units/sqrt(Hz)) of white inputs ``(column, variance)``."""
    a, b, c, d = loop.matrices
    t0 = cfg.t0
    j = loop.node_names.index(loop.dp.output("dac"))
    eye = np.eye(a.shape[0])
    cols = [i for i, _ in inputs]
    var = np.array([v for _, v in inputs])
    psd = np.empty(len(freq))
    for k, f in enumerate(freq):
        h = c[j] @ np.linalg.solve(np.exp(2j * np.pi * f * t0) * eye - a, b[:, cols]) + d[j, cols]
        psd[k] = np.sum(np.abs(h) ** 2 * var) * 2 * t0
    return np.sqrt(psd) * cfg.dac.lsb


def _adc_floor(loop: LinearLoop, freq: np.ndarray, cfg: DesignConfig) -> np.ndarray:
    """ASD of the DAC output due to ADC quantisation alone."""
    return _output_asd(loop, freq, cfg, [(loop.input_index(LoopInput.ADC), 1 / 12)])


def _rounding_asd(loop: LinearLoop, freq: np.ndarray, cfg: DesignConfig) -> np.ndarray:
    """ASD of the DAC output due to the datapath's own rounding (every Dot node)."""
    dp = loop.dp
    ins = [(loop.input_index(LoopInput.OP, op.dst), 4.0 ** -dp.fmt(op.dst).frac_bits / 12)
           for op in dp.ops if isinstance(op, Dot) and not dp.is_exact(op)]
    return _output_asd(loop, freq, cfg, ins)
