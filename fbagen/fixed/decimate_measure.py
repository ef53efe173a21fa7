"""Measurements of the bit-true chain: its gain for a sine, and whether it folds noise into the band.

:func:`sine_gain` runs a full-scale integer sine through the bit-true chain and
fits the amplitude of the output at the sine's alias frequency: the gain a
hardware chain has, quantised taps and rounding included.

In :func:`decimated_noise` the two spectra come from the same record (the full-rate ``accel`` words over
the span the decimated words cover once the chain has filled), by Welch with
the same segment duration, so they see the same realisation: a chain that
folds no noise into the band gives the same band ASD as the full-rate words
(the acceptance of issue 25: within 10 %).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal

from ..records import Record
from .decimate import DecimationChain
from .decimate_run import DecimatedRun, run_chain

__all__ = ["DecimatedNoise", "decimated_noise", "band_rms_asd", "sine_gain", "settle_outputs"]


@dataclass(frozen=True)
class DecimatedNoise(Record):
    """Band ASDs (ug/sqrt(Hz)) of the reading at ``rate_hz`` and at the loop rate."""

    rate_hz: int
    band_hz: tuple[float, float]
    segment_s: float
    decimated_ug: float
    full_rate_ug: float

    @property
    def ratio(self) -> float:
        """Decimated over full rate (1: nothing folded in)."""
        return self.decimated_ug / self.full_rate_ug


def band_rms_asd(x: np.ndarray, fs: float, nperseg: int, band: tuple[float, float]) -> float:
    """RMS of the one-sided Welch ASD (Hann, half overlap) of ``x`` over ``band``, units/sqrt(Hz)."""
    f, p = scipy.signal.welch(x, fs, window="hann", nperseg=nperseg, detrend="constant")
    sel = (f >= band[0]) & (f <= band[1])
    return float(np.sqrt(np.mean(p[sel])))


def settle_outputs(chain: DecimationChain, rate_hz: int) -> int:
    """Outputs of ``rate_hz`` until every tap of every stage has seen the record (no reset edge)."""
    span, d = 0.0, 1
    for s in chain.stages[:chain.output(rate_hz).last_stage + 1]:
        span += (len(s.coefs.codes) - 1) * d
        d *= s.factor
    return math.ceil(span / d) + 1


def decimated_noise(chain: DecimationChain, accel: np.ndarray, run: DecimatedRun,
                    rate_hz: int, *, band_hz: tuple[float, float], to_ug: float,
                    segments: int = 8) -> DecimatedNoise:
    """:class:`DecimatedNoise` of ``run`` (the chain over ``accel``) at ``rate_hz``.

    ``band_hz`` is clipped to the output's passband and to 3 Welch bins (the lowest
    bins leak); ``segments``: about this many Welch segments (half overlap) span the
    settled record. ``to_ug``: ug per input unit.
    """
    d = round(chain.input_rate_hz / rate_hz)
    y = chain.values(rate_hz, run.at(rate_hz))
    first = settle_outputs(chain, rate_hz)
    if len(y) - first < 16:
        raise ValueError(f"accel must be a record of at least {(first + 16) * d} samples for "
                         f"{rate_hz} Hz, not {len(accel)}")
    y = y[first:]
    x = chain.input_fmt.to_float(np.asarray(accel)[first * d:len(run.at(rate_hz)) * d]) * chain.unit
    nper = max(8, 2 * len(y) // (segments + 1))
    seg_s = nper / rate_hz
    band = (max(band_hz[0], 3 / seg_s), min(band_hz[1], chain.spec.passband_edge * rate_hz))
    return DecimatedNoise(rate_hz, band, seg_s,
                          band_rms_asd(y, rate_hz, nper, band) * to_ug,
                          band_rms_asd(x, chain.input_rate_hz, nper * d, band) * to_ug)


def sine_gain(chain: DecimationChain, rate_hz: int, f_hz: float, *, amplitude: int,
              fit_outputs: int = 200, phase: float = 0.3) -> float:
    """The bit-true chain's gain at ``f_hz``: a sine of ``amplitude`` input codes in, the
    fitted amplitude (least squares: sine, cosine and a constant at ``f_hz``, which the
    output sees at its alias) of ``fit_outputs`` settled outputs of ``rate_hz`` out.

    Raises
    ------
    ValueError
        If a stage saturated (the input exceeds the proved range).
    """
    d = round(chain.input_rate_hz / rate_hz)
    first = settle_outputs(chain, rate_hz)
    n = (first + fit_outputs) * d
    k = np.arange(n)
    x = np.round(amplitude * np.sin(2 * np.pi * f_hz / chain.input_rate_hz * k + phase))
    run = run_chain(chain, x.astype(np.int64))
    if any(run.saturations):
        raise ValueError(f"amplitude must be within the input format, not {amplitude}")
    fmt = chain.stages[chain.output(rate_hz).last_stage].output_fmt
    y = fmt.to_float(run.at(rate_hz)[first:]) * 2.0 ** chain.input_fmt.frac_bits
    t = np.arange(first, first + len(y)) / rate_hz
    a = np.column_stack([np.sin(2 * np.pi * f_hz * t), np.cos(2 * np.pi * f_hz * t),
                         np.ones_like(t)])
    c = np.linalg.lstsq(a, y, rcond=None)[0]
    return float(np.hypot(c[0], c[1]) / amplitude)
