"""The output decimation chain: F_hat's ``accel`` words from the loop rate down to the reported rates.

:func:`design_chain` turns the ``[output]`` table (:class:`~fbagen.config.OutputSpec`)
into a :class:`DecimationChain`: the stage plan (:mod:`.decimate_plan`), each
stage's FIR and its integer taps (:mod:`.decimate_fir`), and the fixed-point
formats. The chain is what a later HDL stage runs on one time-shared
multiply-accumulate and what the bit-true model (:mod:`.decimate_run`) computes.

Every stage computes, on every ``M``-th input (``n = m M``, from the first one
after reset, the delay line holding zeros), the exact sum
``acc = sum_k c_k x[m M - k]`` and rounds it once, with the design's rounding
(:func:`~fbagen.fixed.qformat.shift_round`), to its output format. The criteria:

* **ranges** (proved): a stage's output and accumulator hold ``||c||_1 max|x|``,
  ``max|x|`` the largest code of its input format (the ``accel`` word's format
  for the first stage: a bound for every input, beyond full scale too), so
  nothing can overflow (the output still saturates, :class:`~.qformat.Overflow`);
* **coefficients**: the fewest bits whose quantised response still meets the
  stage's share of the ripple and the attenuation; the chain's composite
  response is checked against the whole target (:func:`chain_response`);
* **rounding noise**: each stage rounds to an LSB ``q`` whose in-band density
  ``q / sqrt(6 fs_out)`` is at most the input word's own quantisation density
  ``q_in / sqrt(6 fs_in)`` divided by ``sqrt(stages)``: all the roundings together
  add at most the ``accel`` word's own quantisation noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import DesignConfig
from ..config.schema import OutputSpec
from ..errors import DesignError
from ..records import Record
from .decimate_fir import QuantisedTaps, design_taps, quantise_taps, stage_error
from .design import FixedDesign
from .decimate_plan import (RIPPLE_MARGIN, STOP_MARGIN_DB, StagePlan, plan_stages, stage_ripple,
                            stage_stop_gain)
from .qformat import QFormat, Rounding
from .ranges import format_magnitude

__all__ = ["FirStage", "ChainOutput", "DecimationChain", "design_chain", "output_chain",
           "chain_response",
           "ChainFigures", "chain_figures"]


@dataclass(frozen=True, eq=False)
class FirStage:
    """One polyphase FIR decimator of the chain.

    Attributes
    ----------
    plan : StagePlan
        The factor, rates and band edges.
    taps : ndarray
        The float design (its gain at DC is 1).
    coefs : QuantisedTaps
        The integer taps the hardware multiplies by (``taps`` rounded).
    input_fmt, acc_fmt, output_fmt : QFormat
        The input word, the exact accumulator and the rounded output.
    rounding : Rounding
        How the accumulator is rounded to the output.
    """

    plan: StagePlan
    taps: np.ndarray
    coefs: QuantisedTaps
    input_fmt: QFormat
    acc_fmt: QFormat
    output_fmt: QFormat
    rounding: Rounding

    @property
    def factor(self) -> int:
        return self.plan.factor

    @property
    def macs_per_output(self) -> int:
        """Non-zero taps: the multiplies of one output."""
        return sum(1 for c in self.coefs.codes if c)

    @property
    def l1(self) -> int:
        """``sum |codes|``: the peak gain, in units of ``2**-coefs.frac``."""
        return sum(abs(c) for c in self.coefs.codes)


@dataclass(frozen=True)
class ChainOutput(Record):
    """One reported rate: the output of stage ``last_stage``, with the chain's delay to it."""

    rate_hz: int
    last_stage: int
    group_delay_s: float      #: at DC; for linear phase, at every frequency
    output_fmt: str


@dataclass(frozen=True, eq=False)
class DecimationChain:
    """The whole chain: stages in order, each reading the one before; outputs along it.

    ``unit`` is the input quantity per unit of the input word's value (the
    ``accel`` word counts DAC LSB: ``unit`` is the DAC LSB in the input unit).
    """

    spec: OutputSpec
    input_rate_hz: float
    input_fmt: QFormat
    unit: float
    stages: tuple[FirStage, ...]
    outputs: tuple[ChainOutput, ...]

    def output(self, rate_hz: int) -> ChainOutput:
        for o in self.outputs:
            if o.rate_hz == rate_hz:
                return o
        raise ValueError(f"rate_hz must be one of {[o.rate_hz for o in self.outputs]}, "
                         f"not {rate_hz!r}")

    @property
    def macs_per_input_sample(self) -> float:
        """Multiplies per chain input sample (of the 1000 clock cycles a sample holds)."""
        d, total = 1, 0.0
        for s in self.stages:
            d *= s.factor
            total += s.macs_per_output / d
        return total

    def values(self, rate_hz: int, codes: np.ndarray) -> np.ndarray:
        """Output codes of ``rate_hz`` in the input unit."""
        fmt = self.stages[self.output(rate_hz).last_stage].output_fmt
        return np.asarray(codes, dtype=float) * 2.0 ** -fmt.frac_bits * self.unit


def _signed_fmt(bound_code: int, frac: int) -> QFormat:
    """The narrowest signed format whose codes hold ``+-bound_code``."""
    return QFormat(bound_code.bit_length() + 1 - frac, frac)


def _formats(coefs: QuantisedTaps, in_fmt: QFormat, out_frac: int
             ) -> tuple[QFormat, QFormat]:
    """The accumulator and output formats from the ``l1`` bound (:mod:`.ranges`' criterion)."""
    x = format_magnitude(in_fmt)
    acc_bound = sum(abs(c) for c in coefs.codes) * x
    acc_frac = in_fmt.frac_bits + coefs.frac
    shift = acc_frac - out_frac
    out_bound = -(-acc_bound // (1 << shift)) if shift > 0 else acc_bound << -shift
    return _signed_fmt(acc_bound, acc_frac), _signed_fmt(out_bound, out_frac)


def _out_frac(in_frac: int, input_rate_hz: float, rate_hz: float, stages: int) -> int:
    """Fraction bits whose rounding density is at most the input word's ``/ sqrt(stages)``."""
    return in_frac + max(0, math.ceil(0.5 * math.log2(stages * input_rate_hz / rate_hz)))


def _group_delay(stage_taps: list[np.ndarray], plans: list[StagePlan]) -> float:
    """The delay at DC, seconds: ``sum_n n h[n] / sum_n h[n]`` of each stage at its rate."""
    return float(sum(np.dot(np.arange(len(h)), h) / np.sum(h) / p.input_rate_hz
                     for h, p in zip(stage_taps, plans)))


def design_chain(spec: OutputSpec, *, input_rate_hz: float, input_fmt: QFormat, unit: float,
                 rounding: Rounding) -> DecimationChain | None:
    """The decimation chain of ``spec`` for input words of ``input_fmt`` at ``input_rate_hz``.

    ``None`` if ``spec`` asks for no output rate (no ``[output]`` table).

    Raises
    ------
    DesignError
        If a stage cannot meet its share, or the quantised chain misses the target.
    """
    if not isinstance(input_fmt, QFormat):
        raise TypeError(f"input_fmt must be a QFormat, not {input_fmt!r}")
    if not spec.rates_hz:
        return None
    plans = list(plan_stages(spec, input_rate_hz))
    ripple = stage_ripple(spec, len(plans))
    stages, fmt = [], input_fmt
    for p in plans:
        taps = design_taps(p, ripple * RIPPLE_MARGIN, stage_stop_gain(spec, STOP_MARGIN_DB),
                           spec.phase)
        coefs = quantise_taps(taps, p, ripple, stage_stop_gain(spec, STOP_MARGIN_DB / 6))
        acc, out = _formats(coefs, fmt, _out_frac(input_fmt.frac_bits, input_rate_hz,
                                                  p.output_rate_hz, len(plans)))
        stages.append(FirStage(p, taps, coefs, fmt, acc, out, rounding))
        fmt = out
    outputs = tuple(ChainOutput(p.ends_output, i, _group_delay(
        [s.coefs.values() for s in stages[:i + 1]], plans[:i + 1]), str(stages[i].output_fmt))
        for i, p in enumerate(plans) if p.ends_output is not None)
    chain = DecimationChain(spec, float(input_rate_hz), input_fmt, float(unit), tuple(stages),
                            outputs)
    _check(chain)
    return chain


def _stage_gain(taps: np.ndarray, rate_hz: float, f: np.ndarray) -> np.ndarray:
    """``|H(f)|`` of one stage: its FFT on a grid of 32 points per ``rate / taps``, interpolated
    linearly (with wrap-around: the response is periodic in the stage's rate)."""
    n = 1 << max(16, math.ceil(math.log2(32 * len(taps))))
    grid = np.abs(np.fft.fft(taps, n))
    pos = np.mod(f / rate_hz, 1.0) * n
    i = np.floor(pos).astype(np.int64)
    t = pos - i
    return grid[i % n] * (1 - t) + grid[(i + 1) % n] * t


def output_chain(cfg: DesignConfig, fd: FixedDesign) -> DecimationChain | None:
    """The chain of ``cfg``'s ``[output]`` table over ``fd``'s ``accel`` words (F_hat)."""
    dp = fd.datapath
    return design_chain(cfg.output, input_rate_hz=cfg.rate_hz,
                        input_fmt=dp.fmt(dp.output("accel")), unit=fd.dac_lsb,
                        rounding=fd.spec.rounding)


def chain_response(chain: DecimationChain, rate_hz: int, f: np.ndarray,
                   quantised: bool = True) -> np.ndarray:
    """``|H(f)|`` of the cascade up to ``rate_hz``, at input frequencies ``f`` (Hz).

    Each stage's gain is read at ``f`` modulo its own input rate: the cascade
    run at the loop rate and sampled at the output rate has exactly this gain
    for a sine of frequency ``f``.
    """
    f = np.asarray(f, dtype=float)
    h = np.ones(f.shape)
    for s in chain.stages[:chain.output(rate_hz).last_stage + 1]:
        taps = s.coefs.values() if quantised else s.taps
        h = h * _stage_gain(taps, s.plan.input_rate_hz, f)
    return h


@dataclass(frozen=True)
class ChainFigures(Record):
    """The composite response of one output, on a dense grid: ripple p-p and least attenuation."""

    rate_hz: int
    passband_ripple_db: float
    stopband_attenuation_db: float
    worst_stopband_hz: float


def chain_figures(chain: DecimationChain, rate_hz: int, quantised: bool = True,
                  points: int = 200_001) -> ChainFigures:
    """:class:`ChainFigures` of ``rate_hz`` over ``[0, passband]`` and ``[stopband, fs_in / 2]``."""
    s = chain.spec
    fp, fst = s.passband_edge * rate_hz, s.stopband_edge * rate_hz
    pb = 20 * np.log10(chain_response(chain, rate_hz, np.linspace(0, fp, 2001), quantised))
    f = np.linspace(fst, chain.input_rate_hz / 2, points)
    sb = chain_response(chain, rate_hz, f, quantised)
    i = int(np.argmax(sb))
    return ChainFigures(rate_hz, float(pb.max() - pb.min()), float(-20 * np.log10(sb[i])),
                        float(f[i]))


def _check(chain: DecimationChain) -> None:
    """Refuse a chain whose quantised stages miss their shares or whose outputs miss the target."""
    s = chain.spec
    for st in chain.stages:
        err = stage_error(st.coefs.values(), st.plan)
        if not err.meets(stage_ripple(s, len(chain.stages)), stage_stop_gain(s)):
            raise DesignError(f"output: the quantised stage by {st.factor} at "
                              f"{st.plan.input_rate_hz:g} Hz misses its share ({err})")
    for o in chain.outputs:
        fig = chain_figures(chain, o.rate_hz, points=20_001)
        if fig.passband_ripple_db > s.passband_ripple_db \
                or fig.stopband_attenuation_db < s.stopband_attenuation_db:
            raise DesignError(f"output.rates_hz: the chain to {o.rate_hz} Hz gives "
                              f"{fig.passband_ripple_db:.3g} dB ripple and "
                              f"{fig.stopband_attenuation_db:.1f} dB attenuation "
                              f"(target {s.passband_ripple_db:g} dB, "
                              f"{s.stopband_attenuation_db:g} dB)")

