"""The bit-true model of the decimation chain: integer ``accel`` codes in, each output rate's codes out.

A stage with integer taps ``c`` (:class:`~fbagen.fixed.decimate.FirStage`) and
factor ``M`` turns its input codes ``x[n]`` (``x[n < 0] = 0``: the delay line
is cleared at reset) into

``y[m] = overflow(shift_round(sum_k c[k] x[m M - k], acc_frac - out_frac), out_fmt)``

for ``m = 0, 1, ...`` while ``m M`` is a sample of the record: the first output
is due on the first input after reset, then one on every ``M``-th. The sum is
exact (its bound is the accumulator format's, proved by
:func:`~fbagen.fixed.decimate.design_chain`), so the order of the products does
not matter and a multiply-accumulate over the taps in any order gives the same
word; rounding and saturation are :mod:`fbagen.fixed.qformat`'s. The sums run
on numpy ``int64`` where the accumulator fits 63 bits, on Python integers
(``object`` arrays) otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from .decimate import DecimationChain, FirStage
from .qformat import Overflow, overflow, shift_round

__all__ = ["DecimatedRun", "run_stage", "run_chain", "stage_reference", "CHUNK_OUTPUTS"]

#: Outputs computed per block (bounds the windows' memory: outputs x taps words).
CHUNK_OUTPUTS = 8192


@dataclass(frozen=True, eq=False)
class DecimatedRun:
    """Every output rate's codes, and how many of each stage's outputs saturated (0: proved)."""

    rates_hz: tuple[int, ...]
    codes: tuple[np.ndarray, ...]
    saturations: tuple[int, ...]

    def at(self, rate_hz: int) -> np.ndarray:
        """The codes of ``rate_hz``."""
        if rate_hz not in self.rates_hz:
            raise ValueError(f"rate_hz must be one of {list(self.rates_hz)}, not {rate_hz!r}")
        return self.codes[self.rates_hz.index(rate_hz)]


def _dtype(stage: FirStage):
    return np.int64 if stage.acc_fmt.width <= 63 and stage.input_fmt.width <= 63 else object


def run_stage(stage: FirStage, x: np.ndarray) -> tuple[np.ndarray, int]:
    """One stage over a record from reset: its output codes and the saturation count.

    ``x``: the input codes (integers within ``stage.input_fmt``).
    """
    dt = _dtype(stage)
    x = np.asarray(x).astype(dt)
    lo, hi = (int(x.min()), int(x.max())) if len(x) else (0, 0)
    if lo < stage.input_fmt.min_code or hi > stage.input_fmt.max_code:
        raise ValueError(f"x must be codes of {stage.input_fmt}, not codes from {lo} to {hi}")
    codes = np.array(stage.coefs.codes, dtype=dt)
    nz = np.flatnonzero(codes != 0)
    n, m = len(codes), stage.factor
    xp = np.concatenate([np.zeros(n - 1, dtype=dt), x])
    win = sliding_window_view(xp, n)[::m]            # row j: x[j M - n + 1 .. j M]
    rev = codes[::-1]
    cols = n - 1 - nz                                # the window columns of the non-zero taps
    weights = rev[cols]
    shift = stage.acc_fmt.frac_bits - stage.output_fmt.frac_bits
    out = np.empty(len(win), dtype=dt)
    hits = 0
    for a in range(0, len(win), CHUNK_OUTPUTS):
        acc = win[a:a + CHUNK_OUTPUTS][:, cols] @ weights
        y, hit = overflow(shift_round(acc, shift, stage.rounding), stage.output_fmt,
                          Overflow.SATURATE)
        out[a:a + CHUNK_OUTPUTS] = y
        hits += int(np.count_nonzero(hit))
    return out, hits


def run_chain(chain: DecimationChain, accel: np.ndarray) -> DecimatedRun:
    """The chain over a record of ``accel`` codes from reset: :class:`DecimatedRun`."""
    x = np.asarray(accel)
    outs: dict[int, np.ndarray] = {}
    sats = []
    for i, stage in enumerate(chain.stages):
        x, hits = run_stage(stage, x)
        sats.append(hits)
        if stage.plan.ends_output is not None:
            outs[stage.plan.ends_output] = x
    rates = tuple(o.rate_hz for o in chain.outputs)
    return DecimatedRun(rates, tuple(outs[r] for r in rates), tuple(sats))


def stage_reference(stage: FirStage, x: list[int]) -> list[int]:
    """The definition, sample by sample on Python integers: a delay line and one MAC per tap.

    The slow reference the vectorised :func:`run_stage` (and a later HDL core) must equal.
    """
    line = [0] * len(stage.coefs.codes)
    shift = stage.acc_fmt.frac_bits - stage.output_fmt.frac_bits
    out = []
    for n, v in enumerate(x):
        line = [int(v)] + line[:-1]                  # line[k] = x[n - k]
        if n % stage.factor == 0:
            acc = 0
            for c, xv in zip(stage.coefs.codes, line):
                acc += c * xv
            y, _ = overflow(shift_round(acc, shift, stage.rounding), stage.output_fmt,
                            Overflow.SATURATE)
            out.append(int(y))
    return out
