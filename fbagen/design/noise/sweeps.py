"""The noise sweep: bandwidth, noise and headroom over observer tunings and ADC full scales."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...config import DesignConfig, ObserverConfig
from ..analysis import bandwidth_hz, spectral_radius, step_metrics
from ..closed_loop import Loop
from ..controller import ControllerDesign
from ..observer import ObserverMode, kalman_gain, measurement_matrix
from ..summary import full_state_variant
from ..synthesis import design_controller, make_loop
from .model import adc_noise, band_rms_asd, dac_noise, integrated_rms, output_noise, ug_per_unit

__all__ = ["NoisePoint", "evaluate_point", "NoiseSweep", "point_config", "sweep", "ChoiceRule",
           "choose_point"]


# --------------------------------------------------------------------- one design point

@dataclass(frozen=True)
class NoisePoint:
    """Bandwidth, noise and headroom of one design (one row of the sweep).

    Displacements are in the design's displacement unit, forces in its input
    unit, noise in micro-g. ``None`` where the loop is unstable.

    Attributes
    ----------
    mu_step_std : float or None
        Kalman tuning (``None`` for a full-state or pole-placement design).
    adc_full_scale, adc_lsb : float
    spectral_radius : float
    bandwidth_hz, bandwidth_f_hat_hz : float or None
        Lowest frequency where ``|mu1/F|`` (resp. ``|1 - F_hat/F|``) reaches the level.
    noise_floor_u_ug, noise_floor_f_hat_ug : float or None
        RMS average of the reading's noise ASD over the noise band, micro-g/sqrt(Hz).
    rms_u_to_bw_ug, rms_f_hat_to_bw_ug : float or None
        RMS noise of the reading integrated from 0 to its own bandwidth, micro-g.
    rms_u_total_ug : float or None
        RMS noise of ``U`` from 0 to Nyquist (the coil drive's jitter), micro-g.
    step_max_displacement, step_max_u : float or None
        Peaks for a step of ``step_amplitude`` (linear loop).
    adc_headroom, dac_headroom : float or None
        Full scale over that peak; below 1 the converter rails.
    """

    mu_step_std: float | None
    adc_full_scale: float
    adc_lsb: float
    adc_noise_std: float
    dac_full_scale: float
    spectral_radius: float
    bandwidth_hz: float | None
    bandwidth_f_hat_hz: float | None
    noise_floor_u_ug: float | None
    noise_floor_f_hat_ug: float | None
    rms_u_to_bw_ug: float | None
    rms_f_hat_to_bw_ug: float | None
    rms_u_total_ug: float | None
    step_amplitude: float
    step_max_displacement: float | None
    step_max_u: float | None

    @property
    def stable(self) -> bool:
        """Whether the linear loop is stable."""
        return self.spectral_radius < 1

    @property
    def adc_headroom(self) -> float | None:
        """ADC full scale over the step's peak displacement."""
        return None if self.step_max_displacement is None else \
            self.adc_full_scale / self.step_max_displacement

    @property
    def dac_headroom(self) -> float | None:
        """DAC full scale over the step's peak force."""
        return None if self.step_max_u is None else self.dac_full_scale / self.step_max_u

    @property
    def adc_rails(self) -> bool | None:
        """Whether the step drives the ADC to its full scale."""
        h = self.adc_headroom
        return None if h is None else h <= 1

    @property
    def dac_saturates(self) -> bool | None:
        """Whether the step drives the DAC to its full scale."""
        h = self.dac_headroom
        return None if h is None else h <= 1

    def as_json(self) -> dict[str, Any]:
        """JSON-serialisable fields and derived figures."""
        d = dataclasses.asdict(self)
        d.update(stable=self.stable, adc_headroom=self.adc_headroom,
                 dac_headroom=self.dac_headroom, adc_rails=self.adc_rails,
                 dac_saturates=self.dac_saturates)
        return d


def _noise_grids(cfg: DesignConfig) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = cfg.analysis.noise_band_hz
    return np.linspace(lo, hi, 201), np.linspace(0.0, 0.5 * cfg.rate_hz, 4001)


def _rms_to(lin: Loop, f_hi: float, output: str, adc_psd: float, dac_psd: float,
            unit: str) -> float:
    """RMS noise of ``output`` from 0 to ``f_hi`` on its own fine grid, micro-g."""
    grid = np.linspace(0.0, f_hi, 801)
    psd = output_noise(lin, grid, adc_psd, dac_psd, unit).psd(output)
    return integrated_rms(grid, psd * ug_per_unit(unit) ** 2)


def evaluate_point(cfg: DesignConfig, design: ControllerDesign, *,
                   include_dac: bool = True) -> NoisePoint:
    """The figures of one design, against the ZOH truth plant with its converters.

    ``cfg.adc`` gives the ADC (its quantiser counts as noise only if
    ``cfg.adc.quantize``), ``cfg.dac`` the DAC; the bandwidths and the step are
    of the linear loop.
    """
    loop = make_loop(cfg, design, quantized=True)
    lin = loop.linear()
    rho = spectral_radius(lin)
    mu = cfg.observer.mu_step_std if design.mode is ObserverMode.KALMAN else None
    amp = cfg.analysis.step_amplitude
    an = adc_noise(cfg.adc)
    common = dict(mu_step_std=mu, adc_full_scale=cfg.adc.full_scale, adc_lsb=cfg.adc.lsb,
                  adc_noise_std=an.std, dac_full_scale=cfg.dac.full_scale,
                  spectral_radius=rho, step_amplitude=amp)
    if rho >= 1:
        return NoisePoint(**common, bandwidth_hz=None, bandwidth_f_hat_hz=None,
                          noise_floor_u_ug=None, noise_floor_f_hat_ug=None,
                          rms_u_to_bw_ug=None, rms_f_hat_to_bw_ug=None, rms_u_total_ug=None,
                          step_max_displacement=None, step_max_u=None)
    lvl = cfg.analysis.bandwidth_level_db
    bw = bandwidth_hz(lin, "mu1", lvl)
    bwf = bandwidth_hz(lin, "F_hat", lvl)
    band_grid, full_grid = _noise_grids(cfg)
    dac_psd = dac_noise(cfg.dac).psd(cfg.t0) if include_dac else 0.0
    nb = output_noise(lin, band_grid, an.psd(cfg.t0), dac_psd, cfg.plant.input_unit)
    nf = output_noise(lin, full_grid, an.psd(cfg.t0), dac_psd, cfg.plant.input_unit)
    ug2 = ug_per_unit(cfg.plant.input_unit) ** 2
    band = cfg.analysis.noise_band_hz
    st = step_metrics(lin, amp)
    return NoisePoint(
        **common, bandwidth_hz=bw, bandwidth_f_hat_hz=bwf,
        noise_floor_u_ug=band_rms_asd(band_grid, nb.psd("U") * ug2, band),
        noise_floor_f_hat_ug=band_rms_asd(band_grid, nb.psd("F_hat") * ug2, band),
        rms_u_to_bw_ug=_rms_to(lin, bw, "U", an.psd(cfg.t0), dac_psd, cfg.plant.input_unit),
        rms_f_hat_to_bw_ug=_rms_to(lin, bwf, "F_hat", an.psd(cfg.t0), dac_psd,
                                   cfg.plant.input_unit),
        rms_u_total_ug=integrated_rms(full_grid, nf.psd("U") * ug2),
        step_max_displacement=st.max_displacement, step_max_u=st.max_u)


# --------------------------------------------------------------------- the sweep

@dataclass(frozen=True, eq=False)
class NoiseSweep:
    """A grid of :class:`NoisePoint` over observer tuning x ADC full scale.

    ``full_state_bandwidth_hz`` is the bandwidth of the same gain with the
    paper's full-state idealisation: the limit a fast observer approaches.
    """

    rows: tuple[NoisePoint, ...]
    mu_steps: tuple[float, ...]
    full_scales: tuple[float, ...]
    input_unit: str
    displacement_unit: str
    hold: str
    adc_bits: int
    adc_noise_rms_lsb: float
    dac_bits: int
    dac_full_scale: float
    noise_band_hz: tuple[float, float]
    bandwidth_level_db: float
    step_amplitude: float
    full_state_bandwidth_hz: float | None

    def as_json(self) -> dict[str, Any]:
        """JSON-serialisable form."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "rows"}
        d["rows"] = [r.as_json() for r in self.rows]
        return d


def _kalman_design(cfg: DesignConfig, base: ControllerDesign) -> ControllerDesign:
    """``base`` (its MPC gain) with the Kalman observer of ``cfg``.

    The same computation as :func:`fbagen.design.synthesis.design_controller`'s
    Kalman branch (a test holds them equal); it skips re-solving the MPC gain,
    which does not depend on the observer or the ADC.
    """
    obs, n = cfg.observer, cfg.plant.n_axes
    meas = obs.measurement_std
    if meas is None:
        meas = adc_noise(dataclasses.replace(cfg.adc, quantize=True)).std
    lgain = kalman_gain(base.model.model.a_hat, measurement_matrix(n), obs.mu_step_std ** 2,
                        obs.velocity_std ** 2, meas ** 2)
    return dataclasses.replace(base, observer_gain=lgain, mode=ObserverMode.KALMAN)


def point_config(cfg: DesignConfig, mu_step_std: float, adc_full_scale: float) -> DesignConfig:
    """``cfg`` with a Kalman observer of ``mu_step_std`` and a quantising ADC of ``adc_full_scale``.

    The ADC's bits and its noise in LSB stay as in ``cfg``; its quantiser is on
    whatever ``cfg.adc.quantize`` says (the sweep is about quantisation). A
    Kalman ``velocity_std``/``measurement_std`` in ``cfg`` is kept.
    """
    o = cfg.observer
    obs = ObserverConfig(ObserverMode.KALMAN, mu_step_std, o.velocity_std, o.measurement_std) \
        if o.mode is ObserverMode.KALMAN else ObserverConfig(ObserverMode.KALMAN, mu_step_std)
    return dataclasses.replace(cfg, observer=obs, adc=dataclasses.replace(
        cfg.adc, full_scale=adc_full_scale, quantize=True))


def sweep(cfg: DesignConfig, mu_steps: Sequence[float], full_scales: Sequence[float], *,
          base: ControllerDesign | None = None,
          progress: Callable[[int, int, NoisePoint], None] | None = None) -> NoiseSweep:
    """Evaluate every (Kalman ``mu_step_std``, ADC full scale) pair.

    Parameters
    ----------
    cfg : DesignConfig
        Everything else (plant, hold, MPC weights, ADC bits and noise in LSB,
        DAC) comes from here; the observer becomes a Kalman filter.
    mu_steps, full_scales : sequence of float
        Positive values, in the input unit per sample and the displacement unit.
    base : ControllerDesign, optional
        A design of ``cfg`` whose MPC gain is reused (saves re-solving it).
    progress : callable, optional
        Called as ``progress(i, total, point)`` after each point.
    """
    if not mu_steps or not full_scales or min(mu_steps) <= 0 or min(full_scales) <= 0:
        raise ValueError("mu_steps and full_scales must be non-empty and positive")
    if base is None:
        base = design_controller(point_config(cfg, float(mu_steps[0]), float(full_scales[0])))
    fs_loop = make_loop(cfg, full_state_variant(base), quantized=False)
    bw_fs = bandwidth_hz(fs_loop, "mu1", cfg.analysis.bandwidth_level_db) \
        if spectral_radius(fs_loop) < 1 else None
    rows = []
    total = len(mu_steps) * len(full_scales)
    for fs in full_scales:
        for mu in mu_steps:
            pc = point_config(cfg, float(mu), float(fs))
            row = evaluate_point(pc, _kalman_design(pc, base))
            rows.append(row)
            if progress is not None:
                progress(len(rows), total, row)
    return NoiseSweep(tuple(rows), tuple(float(m) for m in mu_steps),
                      tuple(float(f) for f in full_scales), cfg.plant.input_unit,
                      cfg.plant.displacement_unit, cfg.hold.value, cfg.adc.bits,
                      cfg.adc.noise_rms_lsb, cfg.dac.bits, cfg.dac.full_scale,
                      cfg.analysis.noise_band_hz, cfg.analysis.bandwidth_level_db,
                      cfg.analysis.step_amplitude, bw_fs)


@dataclass(frozen=True)
class ChoiceRule:
    """How :func:`choose_point` picks the design.

    1. Admissible: stable with spectral radius at most ``max_spectral_radius``;
       the step leaves ``adc_margin`` of ADC and ``dac_margin`` of DAC headroom.
    2. Lowest in-band noise floor of ``U``; floors within ``floor_tolerance``
       (relative) of the best count as equal.
    3. Among those, the points whose bandwidth is at least ``bandwidth_fraction``
       of the full-state bandwidth (the knee: more observer gain buys less than
       the rest of the bandwidth but keeps raising the broadband noise).
    4. Of these, the least broadband ``U`` noise (0 to Nyquist); if none reaches
       the bandwidth fraction, the widest bandwidth.
    """

    adc_margin: float = 3.0
    dac_margin: float = 1.5
    max_spectral_radius: float = 0.95
    floor_tolerance: float = 0.1
    bandwidth_fraction: float = 0.95


def choose_point(sw: NoiseSweep, rule: ChoiceRule = ChoiceRule()) -> NoisePoint | None:
    """The sweep point picked by ``rule``; ``None`` when no point is admissible."""
    ok = [r for r in sw.rows if r.stable and r.spectral_radius <= rule.max_spectral_radius
          and r.adc_headroom >= rule.adc_margin and r.dac_headroom >= rule.dac_margin]
    if not ok:
        return None
    best = min(r.noise_floor_u_ug for r in ok)
    low = [r for r in ok if r.noise_floor_u_ug <= best * (1 + rule.floor_tolerance)]
    ref = sw.full_state_bandwidth_hz or max(r.bandwidth_hz for r in low)
    knee = [r for r in low if r.bandwidth_hz >= rule.bandwidth_fraction * ref]
    if knee:
        return min(knee, key=lambda r: r.rms_u_total_ug)
    return max(low, key=lambda r: r.bandwidth_hz)
