"""The datapath executed on reals, with an additive error at every rounding.

This is the analysis twin of :mod:`fbagen.fixed.bittrue`: the same list of
operations, with ``shift_round`` replaced by "exact value + injected error"
and overflow left out. Probing it gives the LTI closed loop from which the
range analysis takes its peak gains and the noise analysis its noise gains.
"""

from __future__ import annotations

import enum

import numpy as np

from ..model.truth import TruthPlant, plant_step
from .datapath import Datapath, Dot, Gate, Integrate, Requant, Select, Supervise

__all__ = ["LoopInput", "coefficient_values", "linear_step", "LinearLoop", "linear_loop"]


class LoopInput(enum.Enum):
    """The inputs of a :class:`LinearLoop`."""

    F0 = "f0"     #: acceleration at the start of the period
    F1 = "f1"     #: acceleration at the end of the period
    ADC = "adc"   #: ADC error (quantisation and noise), in codes
    OP = "op"     #: rounding error of one operation, in its destination's units


def coefficient_values(op: Dot, quantized: bool = True) -> np.ndarray:
    """The real coefficients of a :class:`Dot` (of its integers, or the float originals)."""
    if quantized:
        return np.array([c * 2.0 ** -cf for c, cf in zip(op.coefs, op.coef_fracs)])
    return np.array(op.float_coefs)


def linear_step(dp: Datapath, state: dict, inputs: dict, errors: dict,
                quantized: bool = True) -> tuple[dict, dict]:
    """One sample on real values (in node units: ``code * 2**-frac``).

    ``errors[dst]`` is added to the result of the operation writing ``dst``.
    Returns the next state and every node's value in this sample.
    """
    env = dict(state)
    env.update(inputs)
    for op in dp.ops:
        e = errors.get(op.dst, 0.0)
        if isinstance(op, Dot):
            c = coefficient_values(op, quantized)
            v = sum(ci * env[s] for ci, s in zip(c, op.srcs)) + e
            env[op.dst] = v + (env[op.base] if op.base is not None else 0.0)
        elif isinstance(op, Integrate):
            env[op.dst] = env[op.state] + env[op.src] + e
            env[op.delta] = env[op.dst] - env[op.state]
        elif isinstance(op, Requant):
            env[op.dst] = env[op.src] + e
        elif isinstance(op, Gate):     # within the envelope the ADC never reaches a rail
            env[op.dst] = env[op.src] + e
        elif isinstance(op, Select):   # ... and the supervisor stays locked: the b branch
            env[op.dst] = env[op.b] if isinstance(op.b, str) else float(op.b)
        elif isinstance(op, Supervise):
            for r in op.results:
                env[r] = 0.0
    return {s: env[src] for s, src in dp.updates}, env


class LinearLoop:
    """The linear closed loop of the truth plant and a datapath.

    State: ``[x (2n), DAC history U(k-1)..U(k-H) (H n), datapath states]``;
    input: ``[F0 (n), F1 (n), e_adc (n, ADC codes), e_op (one per operation)]``;
    output: the value of every node, in :attr:`node_names` order.
    """

    def __init__(self, dp: Datapath, truth: TruthPlant, adc_lsb: float, dac_lsb: float,
                 quantized: bool = True):
        self.dp, self.truth = dp, truth
        self.adc_lsb, self.dac_lsb, self.quantized = adc_lsb, dac_lsb, quantized
        self.n = truth.n_axes
        self.hist = truth.delay.samples + 1
        self.state_names = [s.name for s in dp.states()]
        self.op_names = [op.dst for op in dp.ops]
        self.node_names = [nd.name for nd in dp.nodes]
        self.dac_fmt = dp.fmt(dp.output("dac"))
        self.n_state = 2 * self.n + self.hist * self.n + len(self.state_names)
        self.n_input = 3 * self.n + len(self.op_names)
        self.matrices = self._probe()

    def step(self, s: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One sample of the linear loop."""
        n, h = self.n, self.hist
        x, hist = s[:2 * n], s[2 * n:2 * n + h * n]
        dps = dict(zip(self.state_names, s[2 * n + h * n:]))
        f0, f1, e_adc = w[:n], w[n:2 * n], w[2 * n:3 * n]
        errs = dict(zip(self.op_names, w[3 * n:]))
        y = x[:n] / self.adc_lsb + e_adc
        nxt, env = linear_step(self.dp, dps, dict(zip(self.dp.inputs, y)), errs, self.quantized)
        u = np.array([env[self.dp.output("dac")]]) * self.dac_lsb
        past = lambda d: hist[(d - 1) * n:d * n]  # noqa: E731
        wx = self.truth.psi0 @ f0 + self.truth.psi1 @ f1
        x_next = plant_step(self.truth, x, past, u, wx)
        s_next = np.concatenate([x_next, u, hist[:-n], [nxt[k] for k in self.state_names]])
        return s_next, np.array([env[k] for k in self.node_names])

    def _probe(self):
        ns, nw = self.n_state, self.n_input
        cols_s = [self.step(e, np.zeros(nw)) for e in np.eye(ns)]
        cols_w = [self.step(np.zeros(ns), e) for e in np.eye(nw)]
        a = np.array([c[0] for c in cols_s]).T
        c = np.array([c[1] for c in cols_s]).T
        b = np.array([c[0] for c in cols_w]).T
        d = np.array([c[1] for c in cols_w]).T
        return a, b, c, d

    def input_index(self, kind: LoopInput, name: str | None = None, axis: int = 0) -> int:
        """Column of an input; ``name`` is the operation's destination for ``LoopInput.OP``."""
        n = self.n
        if kind is LoopInput.OP:
            return 3 * n + self.op_names.index(name)
        return {LoopInput.F0: 0, LoopInput.F1: n, LoopInput.ADC: 2 * n}[kind] + axis


def linear_loop(dp: Datapath, truth: TruthPlant, adc_lsb: float, dac_lsb: float,
                quantized: bool = True) -> LinearLoop:
    """Build and probe the linear closed loop."""
    return LinearLoop(dp, truth, adc_lsb, dac_lsb, quantized)
