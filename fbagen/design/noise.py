"""Noise of the readings: ADC (and DAC) quantisation through the closed loop.

The ADC sees ``X + v``. Its error ``v`` is modelled as white: uniform
quantisation of variance ``LSB^2 / 12`` plus the converter's own Gaussian noise
of ``noise_rms_lsb`` LSB, so ``sigma_v^2 = LSB^2 / 12 + (noise_rms_lsb LSB)^2``
and the one-sided PSD is ``2 T0 sigma_v^2`` per Hz. (The quantisation error is
white only when something dithers the converter: a fraction of an LSB of noise
is enough; a noiseless ADC at rest sits on one code.) The DAC rounding is
treated the same way (``LSB^2 / 12``).

Both go through the linear loop: ``U/v`` and ``F_hat/v`` are the responses of
:func:`fbagen.design.analysis.noise_response` (evaluated here in one batched
solve); the DAC rounding is an extra input probed from
:func:`fbagen.design.closed_loop.loop_step` itself. Output spectra are in
input units/sqrt(Hz) and in micro-g/sqrt(Hz).

Two facts the sweep shows, and that follow from the loop:

* Below the loop bandwidth the controller holds the *measured* displacement at
  zero, so ADC noise ``v`` looks like a displacement ``-v``, which the spring
  balances: ``U/v -> 1/G(0)`` (``G(0)`` the plant's static gain). The in-band
  noise floor is set by the ADC LSB alone, not by the observer.
* The observer tuning decides the noise near and above the bandwidth (the
  gain on ``X`` times the observer amplifies ``v`` by orders of magnitude up
  to Nyquist) and how far the proof mass moves on a step, which sets how small
  the ADC full scale, and so the LSB, may be.

Everything here is a pure function of the design; :func:`sweep` evaluates a
grid of observer tunings and ADC full scales, :func:`choose_point` picks one by
a stated rule, and :func:`measured_bandwidth_hz` / :func:`simulated_noise_psd`
measure the same figures in the quantised event-driven simulation.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.signal

from ..config import AdcConfig, DacConfig, DesignConfig, ObserverConfig
from .closed_loop import DacModel, Engine, Loop, lti_matrices, loop_state_size, loop_step, \
    simulate
from .analysis import bandwidth_hz, frequency_response, spectral_radius, step_metrics
from .controller import ControllerDesign
from .observer import ObserverMode, kalman_gain, measurement_matrix

__all__ = ["G0_MS2", "UG_PER_UNIT", "ug_per_unit", "ConverterNoise", "adc_noise", "dac_noise",
           "OutputNoise", "output_noise", "noise_transfer", "loop_noise", "band_rms_asd",
           "integrated_rms", "ErrorSpectrum", "measurement_error_spectrum", "NoisePoint", "NoiseSweep",
           "evaluate_point", "sweep", "choose_point", "ChoiceRule", "DEFAULT_MU_STEPS_G",
           "DEFAULT_FULL_SCALES_UM", "default_grid", "point_config",
           "measured_error_gain", "measured_bandwidth_hz", "simulated_noise_psd"]

G0_MS2 = 9.80665
#: micro-g per input unit.
UG_PER_UNIT = {"g": 1e6, "m/s^2": 1e6 / G0_MS2}
_UM_PER_UNIT = {"um": 1.0, "nm": 1e-3, "mm": 1e3, "m": 1e6}

#: The default sweep grid in physical units (converted to the design's units).
DEFAULT_MU_STEPS_G = (1e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1, 1.0)
DEFAULT_FULL_SCALES_UM = (3.125, 6.25, 12.5, 25.0, 50.0, 100.0, 200.0)


def ug_per_unit(input_unit: str) -> float:
    """Micro-g per input unit (``"g"`` or ``"m/s^2"``)."""
    try:
        return UG_PER_UNIT[input_unit]
    except KeyError:
        raise ValueError(f"input unit must be one of {sorted(UG_PER_UNIT)}, "
                         f"not {input_unit!r}") from None


def default_grid(cfg: DesignConfig) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """:data:`DEFAULT_MU_STEPS_G` and :data:`DEFAULT_FULL_SCALES_UM` in the design's units."""
    mu_scale = 1.0 if cfg.plant.input_unit == "g" else G0_MS2
    fs_scale = 1.0 / _UM_PER_UNIT[cfg.plant.displacement_unit]
    return (tuple(m * mu_scale for m in DEFAULT_MU_STEPS_G),
            tuple(f * fs_scale for f in DEFAULT_FULL_SCALES_UM))


# --------------------------------------------------------------------- converters

@dataclass(frozen=True)
class ConverterNoise:
    """White error of one converter, in its own unit.

    Attributes
    ----------
    lsb : float
        One code.
    quantisation_var : float
        ``lsb^2 / 12`` (zero when the converter is ideal).
    noise_var : float
        Variance of the converter's own Gaussian noise.
    """

    lsb: float
    quantisation_var: float
    noise_var: float

    @property
    def var(self) -> float:
        """Total variance per sample."""
        return self.quantisation_var + self.noise_var

    @property
    def std(self) -> float:
        """Total standard deviation per sample."""
        return math.sqrt(self.var)

    def psd(self, t0: float) -> float:
        """One-sided PSD ``2 T0 sigma^2`` (unit^2/Hz) of the white error sampled every ``t0``."""
        return 2.0 * t0 * self.var


def adc_noise(adc: AdcConfig, *, quantize: bool | None = None) -> ConverterNoise:
    """The ADC error ``v``: quantisation (if on) plus ``noise_rms_lsb`` LSB of Gaussian noise."""
    q = adc.quantize if quantize is None else quantize
    lsb = adc.lsb
    return ConverterNoise(lsb, lsb ** 2 / 12 if q else 0.0, (adc.noise_rms_lsb * lsb) ** 2)


def dac_noise(dac: DacConfig, *, quantize: bool = True) -> ConverterNoise:
    """The DAC rounding error: ``LSB^2 / 12`` when quantised."""
    return ConverterNoise(dac.lsb, dac.lsb ** 2 / 12 if quantize else 0.0, 0.0)


# --------------------------------------------------------------------- spectra

@dataclass(frozen=True)
class _OffsetDac(DacModel):
    """A linear DAC that adds ``offset`` to every value: probes the DAC-error input."""

    offset: np.ndarray | float = 0.0

    def convert(self, u: np.ndarray) -> np.ndarray:  # noqa: D102
        return u + self.offset


def _noise_inputs(loop: Loop, axis: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                       np.ndarray]:
    """``A``, ``C`` and the input columns ``[b_v b_e]``, ``[d_v d_e]`` of the two noises.

    ``v`` is the ADC error on ``axis`` (the loop's own ``v`` input, as in
    :func:`fbagen.design.analysis.noise_response`); ``e`` is a DAC error on
    ``axis``, added to the DAC output (the force the plant gets and the value
    the readings record) but not to the controller's integrator. The loop is
    linear in ``(state, stimulus, e)`` with the quantisers off, so one probe of
    :func:`loop_step` from the zero state gives the ``e`` column exactly, for any
    delay (fractional included).
    """
    lin = loop.linear()
    n = lin.n_axes
    a, b, c, d = lti_matrices(lin)
    e = np.zeros(n)
    e[axis] = 1.0
    probe = dataclasses.replace(lin, dac=_OffsetDac(lin.dac.bits, lin.dac.full_scale,
                                                      False, False, e))
    b_e, d_e = loop_step(probe, np.zeros(loop_state_size(lin)), np.zeros(n), np.zeros(2 * n),
                         np.zeros(n))
    bv, dv = b[:, 3 * n + axis], d[:, 3 * n + axis]
    return a, c, np.column_stack([bv, b_e]), np.column_stack([dv, d_e])


def _transfer(a: np.ndarray, c: np.ndarray, b: np.ndarray, d: np.ndarray, freq_hz: np.ndarray,
              t0: float, chunk: int = 256) -> np.ndarray:
    """``C (zI - A)^-1 B + D`` at ``z = exp(j 2 pi f T0)``: shape (freqs, outputs, inputs).

    Batched linear solves (no eigendecomposition: the delay chain makes ``A``
    defective).
    """
    eye = np.eye(a.shape[0])
    z = np.exp(2j * np.pi * np.asarray(freq_hz, float) * t0)
    out = np.empty((z.size, c.shape[0], b.shape[1]), complex)
    for i in range(0, z.size, chunk):
        zz = z[i:i + chunk]
        m = zz[:, None, None] * eye - a
        x = np.linalg.solve(m, np.broadcast_to(b, (zz.size,) + b.shape))
        out[i:i + chunk] = c @ x + d
    return out


def noise_transfer(loop: Loop, freq_hz: np.ndarray, axis: int = 0) -> dict[str, np.ndarray]:
    """Responses of ``U`` and ``F_hat`` to the ADC error ``v`` and the DAC error ``e``.

    Returns ``{"U": (freqs, 2), "F_hat": (freqs, 2)}``, column 0 per unit ``v``
    (input unit per displacement unit), column 1 per unit ``e``.
    """
    n = loop.n_axes
    a, c, b, d = _noise_inputs(loop, axis)
    h = _transfer(a, c, b, d, np.atleast_1d(freq_hz), loop.design.t0)
    return {"U": h[:, 2 * n + axis, :], "F_hat": h[:, 4 * n + axis, :]}


@dataclass(frozen=True, eq=False)
class OutputNoise:
    """One-sided PSDs of the noise on the readings, per frequency.

    Attributes
    ----------
    freq_hz : ndarray
    psd_adc, psd_dac : dict
        ``{"U": ..., "F_hat": ...}``, input unit^2/Hz, from each source.
    input_unit : str
    """

    freq_hz: np.ndarray
    psd_adc: dict[str, np.ndarray]
    psd_dac: dict[str, np.ndarray]
    input_unit: str

    def psd(self, output: str = "U") -> np.ndarray:
        """Total one-sided PSD of ``output`` (input unit^2/Hz)."""
        return self.psd_adc[output] + self.psd_dac[output]

    def asd(self, output: str = "U") -> np.ndarray:
        """Total ASD of ``output`` in input units/sqrt(Hz)."""
        return np.sqrt(self.psd(output))

    def asd_ug(self, output: str = "U") -> np.ndarray:
        """Total ASD of ``output`` in micro-g/sqrt(Hz)."""
        return self.asd(output) * ug_per_unit(self.input_unit)


def output_noise(loop: Loop, freq_hz: np.ndarray, adc_psd: float, dac_psd: float = 0.0,
                 input_unit: str = "g", axis: int = 0) -> OutputNoise:
    """PSDs of ``U`` and ``F_hat`` for white ADC and DAC errors of the given PSDs.

    Parameters
    ----------
    loop : Loop
        The closed loop; it is linearised (quantisers off) for the transfer functions.
    freq_hz : ndarray
        Frequencies, 0 to Nyquist.
    adc_psd : float
        One-sided PSD of the ADC error, displacement unit^2/Hz.
    dac_psd : float
        One-sided PSD of the DAC error, input unit^2/Hz.
    """
    freq_hz = np.atleast_1d(np.asarray(freq_hz, float))
    h = noise_transfer(loop, freq_hz, axis)
    psd_adc = {k: np.abs(h[k][:, 0]) ** 2 * adc_psd for k in ("U", "F_hat")}
    psd_dac = {k: np.abs(h[k][:, 1]) ** 2 * dac_psd for k in ("U", "F_hat")}
    return OutputNoise(freq_hz, psd_adc, psd_dac, input_unit)


def loop_noise(cfg: DesignConfig, loop: Loop, freq_hz: np.ndarray, *,
               include_dac: bool = True, axis: int = 0) -> OutputNoise:
    """:func:`output_noise` with the converters of ``loop`` (its ADC quantiser and noise)."""
    adc = AdcConfig(loop.adc.bits, loop.adc.full_scale,
                    loop.adc.noise_rms / loop.adc.lsb, loop.adc.quantize)
    dac = DacConfig(loop.dac.bits, loop.dac.full_scale)
    return output_noise(loop, freq_hz, adc_noise(adc).psd(cfg.t0),
                        dac_noise(dac).psd(cfg.t0) if include_dac and loop.dac.quantize else 0.0,
                        cfg.plant.input_unit, axis)


def band_rms_asd(freq_hz: np.ndarray, psd: np.ndarray, band: tuple[float, float]) -> float:
    """RMS average of the ASD over ``band``: ``sqrt(integral(PSD) / (f_hi - f_lo))``.

    ``freq_hz`` must cover the band; the integral is trapezoidal.
    """
    lo, hi = band
    m = (freq_hz >= lo) & (freq_hz <= hi)
    if m.sum() < 2:
        raise ValueError(f"the frequency grid has fewer than 2 points in {band}")
    return float(np.sqrt(np.trapezoid(psd[m], freq_hz[m]) / (freq_hz[m][-1] - freq_hz[m][0])))


def integrated_rms(freq_hz: np.ndarray, psd: np.ndarray, f_hi: float | None = None) -> float:
    """RMS ``sqrt(integral_0^f_hi PSD df)`` (trapezoidal; the grid should start at 0)."""
    m = np.ones(freq_hz.size, bool) if f_hi is None else freq_hz <= f_hi
    return float(np.sqrt(np.trapezoid(psd[m], freq_hz[m])))


@dataclass(frozen=True, eq=False)
class ErrorSpectrum:
    """One-sided PSD of a reading's error, split by cause (input unit^2/Hz).

    ``signal`` is the tracking error of the input itself, ``adc``/``dac`` the
    converter noise; they are uncorrelated, so the PSDs add.
    """

    freq_hz: np.ndarray
    output: str
    signal: np.ndarray
    adc: np.ndarray
    dac: np.ndarray
    input_unit: str

    @property
    def total(self) -> np.ndarray:
        """Total error PSD."""
        return self.signal + self.adc + self.dac

    def asd_ug(self) -> np.ndarray:
        """Total error ASD in micro-g/sqrt(Hz)."""
        return np.sqrt(self.total) * ug_per_unit(self.input_unit)


def measurement_error_spectrum(loop: Loop, freq_hz: np.ndarray,
                               input_psd: float | np.ndarray | Callable[[np.ndarray], np.ndarray],
                               adc_psd: float, dac_psd: float = 0.0, *, output: str = "U",
                               input_unit: str = "g", axis: int = 0) -> ErrorSpectrum:
    """The measurement-error spectrum for an acceleration input plus converter noise.

    Parameters
    ----------
    input_psd : float, ndarray or callable
        One-sided PSD of the acceleration ``F`` (input unit^2/Hz): a constant,
        values at ``freq_hz``, or a function of frequency.
    output : {"U", "F_hat"}
        ``"U"``: the delay-aligned reading ``U(k - l)``, whose error is ``-mu1``
        (signal part ``|mu1/F|^2 S_F``); ``"F_hat"``: the observer-corrected
        reading, error ``F_hat - F`` (signal part ``|1 - F_hat/F|^2 S_F``).
    """
    if output not in ("U", "F_hat"):
        raise ValueError(f"output must be 'U' or 'F_hat', not {output!r}")
    freq_hz = np.atleast_1d(np.asarray(freq_hz, float))
    s_f = input_psd(freq_hz) if callable(input_psd) else np.broadcast_to(
        np.asarray(input_psd, float), freq_hz.shape)
    fr = frequency_response(loop.linear(), freq_hz, axis).response
    h = fr["mu1"][:, axis] if output == "U" else 1 - fr["F_hat"][:, axis]
    noise = output_noise(loop, freq_hz, adc_psd, dac_psd, input_unit, axis)
    return ErrorSpectrum(freq_hz, output, np.abs(h) ** 2 * s_f, noise.psd_adc[output],
                         noise.psd_dac[output], input_unit)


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

    def as_dict(self) -> dict:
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
    from .synthesis import make_loop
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

    def as_dict(self) -> dict:
        """JSON-serialisable form."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "rows"}
        d["rows"] = [r.as_dict() for r in self.rows]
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
    from .summary import full_state_variant
    from .synthesis import design_controller, make_loop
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


# --------------------------------------------------------------------- measured in simulation

def _settle_samples(loop: Loop, tol: float = 1e-6) -> int:
    rho = spectral_radius(loop.linear())
    return int(min(20000, max(200, math.ceil(math.log(tol) / math.log(max(rho, 1e-3))))))


def measured_error_gain(loop: Loop, freq_hz: float, amplitude: float = 1.0, *,
                        cycles: int = 10, seed: int = 0, output: str = "mu1",
                        engine: Engine = Engine.EVENT) -> float:
    """``|mu1|/A`` (or ``|F - F_hat|/A``) at ``freq_hz``, fitted from a simulated run.

    The loop runs as given (with its ADC/DAC quantisers and saturation if on),
    with ADC noise of ``loop.adc.noise_rms``, for a sine ``F = A sin(w t)``
    (linear between samples). After the transient, a least-squares fit of
    ``a sin + b cos + c`` to the error over ``cycles`` periods gives its
    amplitude at the stimulus frequency.
    """
    t0 = loop.design.t0
    n = loop.n_axes
    settle = _settle_samples(loop)
    n_fit = int(math.ceil(cycles / (freq_hz * t0)))
    k = np.arange(settle + n_fit + 1)
    w = 2 * np.pi * freq_hz * t0
    s = amplitude * np.sin(w * k)
    f0 = np.zeros((k.size - 1, n))
    f1 = np.zeros((k.size - 1, n))
    f0[:, 0], f1[:, 0] = s[:-1], s[1:]
    rng = np.random.default_rng(seed)
    v = rng.normal(0.0, loop.adc.noise_rms, f0.shape) if loop.adc.noise_rms > 0 else None
    r = simulate(loop, f0, f1, v, engine)
    if output == "mu1":
        err = r.mu1[settle:, 0]
    elif output == "F_hat":
        err = r.f[settle:, 0] - r.f_hat[settle:, 0]
    else:
        raise ValueError(f"output must be 'mu1' or 'F_hat', not {output!r}")
    kk = k[settle:-1]
    basis = np.column_stack([np.sin(w * kk), np.cos(w * kk), np.ones(kk.size)])
    coef, *_ = np.linalg.lstsq(basis, err, rcond=None)
    return float(np.hypot(coef[0], coef[1]) / abs(amplitude))


def measured_bandwidth_hz(loop: Loop, guess_hz: float, level_db: float = -10.0, *,
                          amplitude: float = 1.0, span: float = 0.1, refine: int = 2,
                          output: str = "mu1", seed: int = 0, cycles: int = 10) -> float:
    """The ``level_db`` bandwidth measured in simulation around ``guess_hz``.

    Simulates sines at ``guess * (1 - span), guess, guess * (1 + span)`` (widening
    until the level is bracketed), interpolates the crossing linearly in
    (log f, dB), then refines it ``refine`` times by regula falsi on further
    simulated points.
    """
    nyquist = 0.5 / loop.design.t0

    def gain_db(f):
        if not 0 < f < nyquist:
            raise RuntimeError(f"the {level_db:g} dB level is not crossed between "
                               f"{guess_hz * (1 - span):g} Hz and Nyquist")
        g = measured_error_gain(loop, f, amplitude, cycles=cycles, seed=seed, output=output)
        if g == 0:
            raise ValueError(f"the {output} error is exactly zero at {f:g} Hz (a full-state "
                             "design has F_hat = F): there is no bandwidth to measure")
        return 20 * math.log10(g)

    pts = {f: gain_db(f) for f in (guess_hz * (1 - span), guess_hz, guess_hz * (1 + span))}
    for _ in range(8):
        fs = sorted(pts)
        if pts[fs[0]] < level_db <= pts[fs[-1]]:
            break
        f_new = fs[0] * (1 - span) if pts[fs[0]] >= level_db else fs[-1] * (1 + span)
        pts[f_new] = gain_db(f_new)
    else:
        raise RuntimeError(f"could not bracket the {level_db:g} dB level around {guess_hz:g} Hz")

    def bracket():
        fs = sorted(pts)
        for a, b in zip(fs, fs[1:]):
            if pts[a] < level_db <= pts[b]:
                return a, b
        raise RuntimeError("the measured error is not monotone near the level")

    def cross(a, b):
        la, lb = math.log(a), math.log(b)
        return math.exp(la + (level_db - pts[a]) * (lb - la) / (pts[b] - pts[a]))

    a, b = bracket()
    f = cross(a, b)
    for _ in range(refine):
        pts[f] = gain_db(f)
        a, b = bracket()
        f = cross(a, b)
    return float(f)


def simulated_noise_psd(loop: Loop, n_samples: int, *, seed: int = 0, nperseg: int = 16384,
                        engine: Engine = Engine.EVENT) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Welch one-sided PSDs of ``U`` and ``F_hat`` with zero input.

    The loop runs as given (quantisers on if configured) with Gaussian ADC noise
    of ``loop.adc.noise_rms``; the first settling stretch is dropped.
    Returns ``(freq_hz, {"U": psd, "F_hat": psd})`` in input unit^2/Hz.
    """
    n = loop.n_axes
    settle = _settle_samples(loop)
    rng = np.random.default_rng(seed)
    f = np.zeros((n_samples + settle, n))
    v = rng.normal(0.0, loop.adc.noise_rms, f.shape) if loop.adc.noise_rms > 0 else None
    r = simulate(loop, f, f, v, engine)
    fs = 1.0 / loop.design.t0
    out = {}
    for k, x in (("U", r.u[settle:, 0]), ("F_hat", r.f_hat[settle:, 0])):
        freq, out[k] = scipy.signal.welch(x, fs, nperseg=nperseg, detrend="constant")
    return freq, out
