"""One decimation stage's FIR: the float taps (Remez, half-band, minimum phase) and their integer codes.

A stage meets its share of the chain's specification (:mod:`.decimate_plan`):
``|H - 1| <= ripple`` over ``[0, passband]`` and ``|H| <= stop_gain`` over
``[stopband, fs / 2]``, checked on a dense FFT grid (:func:`stage_error`).
The float design starts at Bellanger's length estimate and grows until it
meets the share with margins (:data:`~.decimate_plan.STOP_MARGIN_DB`,
:data:`~.decimate_plan.RIPPLE_MARGIN`); the codes take the fewest bits whose
quantised taps still meet the share itself (:func:`quantise_taps`). Taps are
rounded to codes by :func:`fbagen.fixed.quantize.quantize_coef_at`, the
controller's own coefficient rounding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal

from ..config.schema import Phase
from ..errors import DesignError
from .decimate_plan import StagePlan, estimate_taps
from .quantize import quantize_coef_at

__all__ = ["StageError", "stage_error", "design_taps", "QuantisedTaps", "quantise_taps",
           "MAX_COEF_BITS", "MAX_GROWTH"]

#: Widest coefficient the search tries (a later stage may take two DSP48E1 B ports).
MAX_COEF_BITS = 34
#: The float design gives up at this multiple of the estimated length.
MAX_GROWTH = 2.0


@dataclass(frozen=True)
class StageError:
    """How far a stage's response is from ideal on the grid (linear gains)."""

    passband_deviation: float    #: max ``| |H| - 1 |`` over the passband
    stopband_gain: float         #: max ``|H|`` over the stopband

    def meets(self, ripple: float, stop_gain: float) -> bool:
        return self.passband_deviation <= ripple and self.stopband_gain <= stop_gain


def _grid_size(taps: int, plan: StagePlan) -> int:
    """FFT length: 16 points per ripple (``fs / N``) and 64 across the passband."""
    need = max(16 * taps, 64 * plan.input_rate_hz / max(plan.passband_hz, 1e-9), 1 << 14)
    return 1 << math.ceil(math.log2(need))


def stage_error(taps: np.ndarray, plan: StagePlan) -> StageError:
    """:class:`StageError` of ``taps`` (float gains) at the stage's input rate."""
    n = _grid_size(len(taps), plan)
    h = np.abs(np.fft.rfft(np.asarray(taps, dtype=float), n))
    f = np.arange(len(h)) * plan.input_rate_hz / n
    return StageError(float(np.max(np.abs(h[f <= plan.passband_hz] - 1))),
                      float(np.max(h[f >= plan.stopband_hz])))


def _remez(n: int, plan: StagePlan, ripple: float, stop_gain: float) -> np.ndarray:
    fs = plan.input_rate_hz
    return scipy.signal.remez(n, [0, plan.passband_hz, plan.stopband_hz, fs / 2], [1, 0],
                              weight=[1, ripple / stop_gain], fs=fs, maxiter=100)


def _halfband(k: int, plan: StagePlan) -> np.ndarray:
    """A half-band of ``4k - 1`` taps keeping ``[0, fs_out - stopband]``.

    The one-band type II filter ``g`` (``2k`` taps, approximating 1 over twice
    the passband) gives ``h(z) = (z^-(2k-1) + g(z^2)) / 2`` (Vaidyanathan and
    Nguyen): every other tap zero, the centre tap exactly 1/2, the same
    ripple (half ``g``'s) in both bands.
    """
    # g runs at half the rate (z^2): its band edge, as a fraction of its Nyquist frequency,
    # is twice the passband's fraction of the stage's (fs_in / 2).
    edge = 2 * (plan.output_rate_hz - plan.stopband_hz) / (plan.input_rate_hz / 2)
    g = scipy.signal.remez(2 * k, [0, edge], [1], fs=2.0, maxiter=100)
    h = np.zeros(4 * k - 1)
    h[0::2] = g / 2
    h[2 * k - 1] = 0.5
    return h


def _first_meeting(make, start: int, limit: int, plan: StagePlan, ripple: float,
                   stop_gain: float) -> np.ndarray | None:
    """The first ``make(n)`` for ``n = start, start + 1, ... <= limit`` that meets the share."""
    for n in range(start, limit + 1):
        try:
            taps = make(n)
        except ValueError:          # Remez did not converge at this length: try the next
            continue
        if stage_error(taps, plan).meets(ripple, stop_gain):
            return taps
    return None


def design_taps(plan: StagePlan, ripple: float, stop_gain: float, phase: Phase) -> np.ndarray:
    """The shortest float taps found that meet ``ripple`` and ``stop_gain``.

    Linear phase: Remez (or a half-band, :func:`_halfband`). Minimum phase: the
    linear-phase taps' minimum-phase version of the same magnitude and length
    (:func:`scipy.signal.minimum_phase`, homomorphic, ``half=False``).

    Raises
    ------
    DesignError
        If no length up to :data:`MAX_GROWTH` times the estimate meets the share.
    """
    if plan.halfband:
        est = estimate_taps(plan.input_rate_hz, plan.output_rate_hz - plan.stopband_hz,
                            plan.stopband_hz, stop_gain, stop_gain)
        k0 = max(1, (est + 1) // 4 - 1)
        taps = _first_meeting(lambda k: _halfband(k, plan), k0, math.ceil(MAX_GROWTH * k0) + 2,
                              plan, ripple, stop_gain)
    else:
        est = estimate_taps(plan.input_rate_hz, plan.passband_hz, plan.stopband_hz, ripple,
                            stop_gain)

        def make(n: int) -> np.ndarray:
            h = _remez(n, plan, ripple, stop_gain)
            if phase is Phase.MINIMUM:
                h = scipy.signal.minimum_phase(h, method="homomorphic", half=False)
            return h

        taps = _first_meeting(make, max(3, est - 2), math.ceil(MAX_GROWTH * est), plan,
                              ripple, stop_gain)
    if taps is None:
        raise DesignError(f"output.stopband_attenuation_db: no FIR of up to {MAX_GROWTH:g} "
                          f"times the estimated length meets the stage by {plan.factor} at "
                          f"{plan.input_rate_hz:g} Hz (lower the attenuation or widen "
                          f"output.stopband_edge - output.passband_edge)")
    return taps


@dataclass(frozen=True)
class QuantisedTaps:
    """Integer taps: ``taps = codes * 2**-frac``, every code within ``bits`` signed bits."""

    codes: tuple[int, ...]
    frac: int
    bits: int

    def values(self) -> np.ndarray:
        return np.ldexp(np.array(self.codes, dtype=float), -self.frac)


def _at_bits(taps: np.ndarray, bits: int, halfband: bool) -> QuantisedTaps:
    """Codes of ``taps`` with the largest exponent that fits ``bits`` signed bits."""
    frac = bits - 1 - math.frexp(float(np.max(np.abs(taps))))[1]
    while True:
        codes = [quantize_coef_at(float(c), frac) for c in taps]
        if halfband:                       # the structure is exact: zeros and the centre 1/2
            centre = (len(taps) - 1) // 2
            codes = [0 if (i % 2 and i != centre) else c for i, c in enumerate(codes)]
            codes[centre] = 1 << (frac - 1)
        if max(abs(c) for c in codes) < 1 << (bits - 1):
            return QuantisedTaps(tuple(codes), frac, bits)
        frac -= 1


def quantise_taps(taps: np.ndarray, plan: StagePlan, ripple: float, stop_gain: float
                  ) -> QuantisedTaps:
    """The fewest-bit codes of ``taps`` whose response still meets ``ripple`` and ``stop_gain``.

    Raises
    ------
    DesignError
        If even :data:`MAX_COEF_BITS` bits do not.
    """
    for bits in range(8, MAX_COEF_BITS + 1):
        q = _at_bits(taps, bits, plan.halfband)
        if stage_error(q.values(), plan).meets(ripple, stop_gain):
            return q
    raise DesignError(f"output.stopband_attenuation_db: the stage by {plan.factor} at "
                      f"{plan.input_rate_hz:g} Hz does not meet it with {MAX_COEF_BITS}-bit "
                      f"coefficients (lower the attenuation)")
