"""Guaranteed ranges of every datapath node, from the closed loop's peak gains.

For a stable LTI loop the largest value a node can take, over all input
sequences bounded by ``|w_i| <= W_i``, is ``sum_i W_i ||h_i||_1``, where
``h_i`` is the impulse response from input ``i`` to the node (its L1 norm is
the worst-case peak gain). The inputs are the acceleration (``F`` at the
start and end of each period, each within ``+-input_full_scale``), the ADC
error (quantisation plus noise, bounded by ``1/2 + k sigma`` codes) and the
rounding error of every operation (half an LSB, a whole one for floor).

The bound is exact for the linear loop, and the linear loop is the hardware
loop as long as nothing saturates. The integrator saturates only beyond the
DAC range, so if the bound on ``U`` is inside the DAC range the saturation is
never reached for inputs within full scale and the analysis is self-consistent;
if it is not, the design is refused. Outside full scale every node saturates
(never wraps) and the event is counted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .datapath import Datapath, Dot, Gate, Integrate, Requant, Select, Supervise
from .linear import LinearLoop, LoopInput
from .qformat import QFormat, Rounding

__all__ = ["InputBounds", "PeakGains", "peak_gains", "RHO_MAX", "PEAK_SAMPLES", "node_bounds",
           "int_bits_for", "fits", "accumulator_bound",
           "rounding_error_bound", "worst_case_input", "format_magnitude"]


@dataclass(frozen=True)
class InputBounds:
    """Bounds on the loop's inputs, in their own units."""

    accel: float          # |F| <= accel, input units (g)
    adc_error: float      # |y - X/lsb| <= adc_error, ADC codes


@dataclass(frozen=True, eq=False)
class PeakGains:
    """Impulse responses and their norms from every loop input to every node.

    Attributes
    ----------
    l1, h2 : ndarray, (nodes, inputs)
        ``sum_k |h_k|`` and ``sum_k h_k**2``.
    impulse : ndarray, (samples, nodes, inputs)
        The impulse responses themselves (for worst-case inputs).
    """

    node_names: tuple[str, ...]
    l1: np.ndarray
    h2: np.ndarray
    impulse: np.ndarray
    tail: float


#: The impulse responses are summed over at most this many samples, until the state
#: has decayed below this fraction of its start.
PEAK_SAMPLES, PEAK_TOL = 200_000, 1e-13
#: The largest spectral radius whose impulse response decays within that window
#: (0.99985): a loop closer to the unit circle cannot be bounded.
RHO_MAX = PEAK_TOL ** (1 / PEAK_SAMPLES)


def peak_gains(loop: LinearLoop, max_samples: int = PEAK_SAMPLES,
               tol: float = PEAK_TOL) -> PeakGains:
    """Impulse responses of the linear loop until the state has decayed below ``tol``.

    Raises
    ------
    ValueError
        If the loop is not stable (its spectral radius is not below 1), or its
        impulse response has not decayed within ``max_samples`` (the sums would
        not bound it).
    """
    a, b, c, d = loop.matrices
    rho = float(np.max(np.abs(np.linalg.eigvals(a))))
    if not rho < 1:
        raise ValueError(f"the fixed-point loop is unstable (spectral radius {rho:.6f})")
    x = b.copy()
    hs = [d]
    scale = max(np.abs(b).max(), 1e-300)
    for _ in range(max_samples):
        hs.append(c @ x)
        x = a @ x
        if np.abs(x).max() < tol * scale:
            break
    else:
        raise ValueError(f"the fixed-point loop's impulse response has not decayed after "
                         f"{max_samples} samples (spectral radius {rho:.6f})")
    imp = np.array(hs)
    return PeakGains(tuple(loop.node_names), np.abs(imp).sum(0), (imp ** 2).sum(0), imp,
                     float(np.abs(x).max() / scale))


def rounding_error_bound(op, dp: Datapath) -> float:
    """Largest rounding error an operation can add, in its destination's units."""
    if isinstance(op, (Integrate, Gate, Select, Supervise)):   # exact (in the envelope)
        return 0.0
    lsb = 2.0 ** -dp.fmt(op.dst).frac_bits
    if isinstance(op, Dot) and dp.is_exact(op):
        return 0.0
    if isinstance(op, Requant):
        if dp.fmt(op.src).frac_bits <= dp.fmt(op.dst).frac_bits:
            return 0.0
    return lsb if op.rounding is Rounding.FLOOR else lsb / 2


def node_bounds(loop: LinearLoop, gains: PeakGains, inputs: InputBounds) -> dict[str, float]:
    """``{node: bound on |value|}`` in node units (``code * 2**-frac``)."""
    dp = loop.dp
    w = np.zeros(loop.n_input)
    w[loop.input_index(LoopInput.F0)] = inputs.accel
    w[loop.input_index(LoopInput.F1)] = inputs.accel
    w[loop.input_index(LoopInput.ADC)] = inputs.adc_error
    for op in dp.ops:
        w[loop.input_index(LoopInput.OP, op.dst)] = rounding_error_bound(op, dp)
    bounds = gains.l1 @ w
    out = dict(zip(gains.node_names, bounds))
    for name in dp.inputs:                 # the ADC code is also clipped by the converter
        out[name] = min(out[name], -dp.fmt(name).min_code * 2.0 ** -dp.fmt(name).frac_bits)
    return out


def int_bits_for(bound: float, frac_bits: int) -> int:
    """Fewest signed integer bits whose largest code is at least ``bound``."""
    need = bound * 2.0 ** frac_bits
    ib = 1 - frac_bits
    while (1 << (ib + frac_bits - 1)) - 1 < need:
        ib += 1
    return max(ib, 1 - frac_bits + 1)


def accumulator_bound(op: Dot, dp: Datapath, bounds: dict[str, float]) -> float:
    """``sum |c_i| bound(src_i)``: a bound on a :class:`Dot`'s exact sum, in dst units."""
    return sum(abs(c) * 2.0 ** -cf * bounds[s]
               for s, c, cf in zip(op.srcs, op.coefs, op.coef_fracs))


def worst_case_input(gains: PeakGains, node: str, loop: LinearLoop, amplitude: float
                     ) -> tuple[np.ndarray, int]:
    """A piecewise-constant acceleration sequence that drives ``node`` to its peak.

    ``F(k) = A sign(h(K - k))`` with ``h`` the response from a held ``F``;
    returns the sequence and the sample ``K`` at which the peak occurs.
    """
    j = gains.node_names.index(node)
    h = gains.impulse[:, j, loop.input_index(LoopInput.F0)] + gains.impulse[:, j, loop.input_index(LoopInput.F1)]
    seq = amplitude * np.sign(h[::-1])
    seq[seq == 0] = amplitude
    return seq, len(h) - 1


def fits(fmt: QFormat, bound: float) -> bool:
    """Whether a format's range covers ``+-bound``."""
    return bool(fmt.max_code * 2.0 ** -fmt.frac_bits >= bound)


def format_magnitude(fmt: QFormat) -> int:
    """The largest ``|code|`` of a format.

    Every node is brought into its format (saturated, or wrapped) each
    sample, so this bounds it for any input, beyond ``input_full_scale`` too;
    the batch engine (:mod:`fbagen.fixed.batch`) bounds its ``int64``
    intermediates from it.
    """
    return max(-fmt.min_code, fmt.max_code)
