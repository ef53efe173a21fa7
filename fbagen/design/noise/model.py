"""The noise model: ADC and DAC quantisation through the linear closed loop, as spectra."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ...config import AdcConfig, DacConfig, DesignConfig
from ..analysis import frequency_response
from ..closed_loop import DacModel, Loop, lti_matrices, loop_state_size, loop_step

__all__ = ["G0_MS2", "UG_PER_UNIT", "DEFAULT_MU_STEPS_G", "DEFAULT_FULL_SCALES_UM", "ug_per_unit",
           "default_grid", "ConverterNoise", "adc_noise", "dac_noise", "noise_transfer",
           "OutputNoise", "output_noise", "loop_noise", "band_rms_asd", "integrated_rms",
           "ErrorSpectrum", "measurement_error_spectrum"]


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
    adc = loop.adc.config if loop.adc.with_noise else \
        dataclasses.replace(loop.adc.config, noise_rms_lsb=0.0)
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
