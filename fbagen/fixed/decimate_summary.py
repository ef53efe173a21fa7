"""The decimation chain's figures for ``fbagen quantize`` (:class:`DecimationSummary`)."""

from __future__ import annotations

from dataclasses import dataclass

from ..config import DesignConfig
from ..records import Record
from .decimate import DecimationChain, chain_figures, output_chain
from .design import FixedDesign

__all__ = ["ChainStageSummary", "ChainOutputSummary", "DecimationSummary",
           "decimation_summary"]


@dataclass(frozen=True)
class ChainStageSummary(Record):
    """One FIR decimator: its factor and input rate, its taps and their width, its formats."""

    factor: int
    input_rate_hz: float
    taps: int
    multiplies_per_output: int
    coef_bits: int
    halfband: bool
    input_format: str
    accumulator_format: str
    output_format: str


@dataclass(frozen=True)
class ChainOutputSummary(Record):
    """One reported rate: the chain's delay to it and its response, quantised taps."""

    rate_hz: int
    group_delay_s: float
    output_format: str
    passband_ripple_db: float
    stopband_attenuation_db: float
    worst_stopband_hz: float


@dataclass(frozen=True)
class DecimationSummary(Record):
    """The ``[output]`` table's chain: stages in order, the outputs along it, and the
    multiplies per loop sample a shared multiplier must do (of the cycles a sample holds)."""

    phase: str
    multiplies_per_input_sample: float
    stages: tuple[ChainStageSummary, ...]
    outputs: tuple[ChainOutputSummary, ...]


def _summary(chain: DecimationChain) -> DecimationSummary:
    stages = tuple(ChainStageSummary(
        s.factor, s.plan.input_rate_hz, len(s.coefs.codes), s.macs_per_output, s.coefs.bits,
        s.plan.halfband, str(s.input_fmt), str(s.acc_fmt), str(s.output_fmt))
        for s in chain.stages)
    outputs = []
    for o in chain.outputs:
        fig = chain_figures(chain, o.rate_hz)
        outputs.append(ChainOutputSummary(o.rate_hz, o.group_delay_s, o.output_fmt,
                                          fig.passband_ripple_db, fig.stopband_attenuation_db,
                                          fig.worst_stopband_hz))
    return DecimationSummary(chain.spec.phase.value, chain.macs_per_input_sample, stages,
                             tuple(outputs))


def decimation_summary(cfg: DesignConfig, fd: FixedDesign) -> DecimationSummary | None:
    """The chain of ``cfg``'s ``[output]`` table over ``fd``'s F_hat words, or ``None``
    without one; raises :class:`~fbagen.errors.DesignError` if it cannot meet its targets."""
    chain = output_chain(cfg, fd)
    return None if chain is None else _summary(chain)
