"""The stage plan of the output decimation chain: the factors, their order and each stage's band edges.

The chain runs from the loop rate down to the highest output rate, then on to
each lower one: a lower output shares every stage of the higher ones and adds
its own (``output.rates_hz`` is a chain of divisors, :mod:`fbagen.config.loader`).
Each segment's decimation ratio is split into the ordered factors whose
estimated multiply-accumulates per input sample are fewest
(:func:`plan_stages`).

A stage from ``fs_in`` to ``fs_out = fs_in / M`` that serves the outputs up to
``fo`` (the highest it serves) keeps ``[0, passband_edge fo]`` and stops
``[fs_out - stopband_edge fo, fs_in / 2]``: everything that would fold onto
``[-stopband_edge fo, stopband_edge fo]`` at ``fs_out``. What lies between
folds onto the later stages' stopbands, and the last stage of a segment
(``fs_out = fo``) stops from ``stopband_edge fo`` itself; so the whole chain's
gain is below the stopband target from ``stopband_edge fo`` up to the loop's
Nyquist frequency. A factor-2 stage whose two edges are symmetric enough about
``fs_in / 4`` is a half-band filter (every other tap zero), in linear phase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

from ..config.schema import OutputSpec, Phase

__all__ = ["StagePlan", "estimate_taps", "plan_stages", "stage_ripple", "stage_stop_gain",
           "count_orderings", "STOP_MARGIN_DB", "RIPPLE_MARGIN", "MAX_STAGES_PER_SEGMENT"]

#: The float design's stopband is this much below the target, for the coefficients' rounding.
STOP_MARGIN_DB = 3.0
#: The float design's passband ripple is this fraction of a stage's share, for the rounding.
RIPPLE_MARGIN = 0.75
#: Most stages between two output rates (the plan search enumerates their orderings).
MAX_STAGES_PER_SEGMENT = 5


@dataclass(frozen=True)
class StagePlan:
    """One stage of the plan: its factor, its rates and its band edges (Hz).

    Attributes
    ----------
    factor : int
        Decimation factor ``M``: one output per ``M`` inputs.
    input_rate_hz : float
    passband_hz, stopband_hz : float
        The band kept and the start of the band stopped (up to ``input_rate_hz / 2``).
    halfband : bool
        A half-band filter (``factor == 2``, symmetric edges, linear phase).
    ends_output : int or None
        The output rate this stage's result is, if any.
    """

    factor: int
    input_rate_hz: float
    passband_hz: float
    stopband_hz: float
    halfband: bool
    ends_output: int | None

    @property
    def output_rate_hz(self) -> float:
        return self.input_rate_hz / self.factor


def stage_ripple(spec: OutputSpec, stages: int) -> float:
    """A stage's share of the passband ripple, as a deviation ``|H - 1|`` (linear).

    The chain's peak-to-peak ripple in dB is at most ``sum_k 2 delta_k 20 / ln 10``
    (to first order); each of ``stages`` stages gets an equal share.
    """
    return spec.passband_ripple_db * math.log(10) / 20 / 2 / stages


def stage_stop_gain(spec: OutputSpec, margin_db: float = 0.0) -> float:
    """The largest stopband gain of a stage (linear): the target, ``margin_db`` below it."""
    return 10.0 ** (-(spec.stopband_attenuation_db + margin_db) / 20)


def estimate_taps(rate_hz: float, passband_hz: float, stopband_hz: float, ripple: float,
                  stop_gain: float) -> int:
    """Bellanger's estimate of an equiripple lowpass's length: ``2/3 log10(1/(10 dp ds)) fs/df``."""
    width = stopband_hz - passband_hz
    return max(3, math.ceil(2 / 3 * math.log10(1 / (10 * ripple * stop_gain)) * rate_hz / width))


def _halfband_fits(fs_out: float, stopband_hz: float, phase: Phase) -> bool:
    """A half-band keeps ``[0, fs_out - stopband]``: it fits when that is below ``fs_out / 2``
    with room for a transition (a tenth of ``fs_out``)."""
    return phase is Phase.LINEAR and fs_out - stopband_hz <= 0.4 * fs_out


def _stages(factors: tuple[int, ...], rate_hz: float, fo: int, spec: OutputSpec
            ) -> list[StagePlan]:
    out, fs = [], rate_hz
    for i, m in enumerate(factors):
        fs_out = fs / m
        stop = fs_out - spec.stopband_edge * fo
        half = m == 2 and _halfband_fits(fs_out, stop, spec.phase)
        out.append(StagePlan(m, fs, spec.passband_edge * fo, stop, half,
                             fo if i == len(factors) - 1 else None))
        fs = fs_out
    return out


def _cost(stages: list[StagePlan], decimated: float, spec: OutputSpec, ripple: float) -> float:
    """Estimated MACs per chain input sample; ``decimated``: the ratio before the first stage."""
    cost, d = 0.0, decimated
    for s in stages:
        if s.halfband:
            n = estimate_taps(s.input_rate_hz, s.output_rate_hz - s.stopband_hz, s.stopband_hz,
                              stage_stop_gain(spec), stage_stop_gain(spec)) / 2 + 1
        else:
            n = estimate_taps(s.input_rate_hz, s.passband_hz, s.stopband_hz, ripple,
                              stage_stop_gain(spec))
        d *= s.factor
        cost += n / d
    return cost


@lru_cache(maxsize=None)
def _factorisations(n: int, most: int) -> tuple[tuple[int, ...], ...]:
    """Every ordered factorisation of ``n`` into at most ``most`` factors of at least 2."""
    if n == 1:
        return ((),)
    if most == 0:
        return ()
    out = []
    for f in range(2, n + 1):
        if n % f == 0:
            out += [(f,) + rest for rest in _factorisations(n // f, most - 1)]
    return tuple(out)


def plan_stages(spec: OutputSpec, input_rate_hz: float) -> tuple[StagePlan, ...]:
    """The chain's stages for every rate of ``spec.rates_hz``, highest first.

    Each segment (the loop rate to the highest output, then each output to the
    next) takes the ordered factorisation of its ratio with the fewest estimated
    MACs per chain input sample (:func:`estimate_taps`; ties: fewer stages, then
    larger factors first). Empty if ``spec`` asks for no output.
    """
    plan: list[StagePlan] = []
    fs, decimated = float(input_rate_hz), 1.0
    guess = stage_ripple(spec, 4) * RIPPLE_MARGIN
    for fo in spec.rates_hz:
        ratio = round(fs / fo)
        options = _factorisations(ratio, MAX_STAGES_PER_SEGMENT)
        best = min(options, key=lambda fs_: (round(_cost(_stages(fs_, fs, fo, spec), decimated,
                                                         spec, guess), 9),
                                             len(fs_), tuple(-f for f in fs_)))
        plan += _stages(best, fs, fo, spec)
        fs, decimated = float(fo), decimated * ratio
    return tuple(plan)


def count_orderings(ratio: int) -> int:
    """How many plans a segment of ``ratio`` chooses from (for the docs and tests)."""
    return len(_factorisations(ratio, MAX_STAGES_PER_SEGMENT))

