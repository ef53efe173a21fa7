"""Closed-loop simulation: truth plant, ADC, float controller, DAC.

One function, :func:`loop_step`, describes a sample of the loop. Two engines
run it:

* ``Engine.EVENT`` calls it sample by sample, with ADC quantisation, ADC noise,
  DAC quantisation and DAC saturation (any delay, fractional included);
* ``Engine.LTI`` probes it once for its matrices (it is linear when the
  quantisers and saturation are off) and runs the resulting discrete LTI
  system in lifted blocks, which is fast enough for millions of samples.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass

import numpy as np

from ..config import AdcConfig
from ..model.truth import TruthPlant, force_in_effect, plant_step
from .controller import (ControllerDesign, controller_step, initial_controller_state,
                         reference_weights)
from .observer import ObserverMode

__all__ = ["AdcModel", "DacModel", "Loop", "Engine", "SimResult", "loop_step",
           "loop_state_size", "plant_drive", "lti_matrices", "simulate", "lifted_lsim", "OUTPUTS"]

#: Names of the per-sample output groups, each ``n`` wide, in order.
OUTPUTS = ("X", "dX", "U", "mu1", "F_hat", "y")


@dataclass(frozen=True)
class AdcModel:
    """The design file's ADC (``[adc]``) as a run sees it: ``code = round((X + noise) / lsb)``,
    clipped; ``with_noise`` adds the converter's own noise (``adc.noise_rms_lsb``)."""

    config: AdcConfig = AdcConfig(quantize=False)
    with_noise: bool = False

    @property
    def bits(self) -> int:
        return self.config.bits

    @property
    def full_scale(self) -> float:
        return self.config.full_scale

    @property
    def quantize(self) -> bool:
        return self.config.quantize

    @property
    def lsb(self) -> float:
        """Displacement per code."""
        return self.config.lsb

    @property
    def noise_rms(self) -> float:
        """The run's ADC noise, displacement units (0 without ``with_noise``)."""
        return self.config.noise_rms_lsb * self.lsb if self.with_noise else 0.0

    def ideal(self) -> "AdcModel":
        """The same converter without quantisation (its noise switch kept)."""
        return dataclasses.replace(self, config=dataclasses.replace(self.config, quantize=False))

    def convert(self, x: np.ndarray) -> np.ndarray:
        """The ADC value in displacement units (the code times the LSB)."""
        if not self.quantize:
            return x
        top = 2 ** (self.bits - 1)
        return np.clip(np.round(x / self.lsb), -top, top - 1) * self.lsb


@dataclass(frozen=True)
class DacModel:
    """A bipolar coil DAC: ``U`` held (ZOH), optionally quantised and saturated."""

    bits: int = 20
    full_scale: float = 10.0
    quantize: bool = True
    saturate: bool = True

    @property
    def lsb(self) -> float:
        """Input units (force) per code."""
        return self.full_scale / 2 ** (self.bits - 1)

    def convert(self, u: np.ndarray) -> np.ndarray:
        """The force the DAC actually produces for a requested ``u``."""
        if self.quantize:
            top = 2 ** (self.bits - 1)
            return np.clip(np.round(u / self.lsb), -top, top - 1) * self.lsb
        if self.saturate:
            return np.clip(u, -self.full_scale, self.full_scale)
        return u


@dataclass(frozen=True, eq=False)
class Loop:
    """Everything a closed-loop run needs, except the stimulus."""

    design: ControllerDesign
    truth: TruthPlant
    adc: AdcModel = AdcModel()
    dac: DacModel = DacModel(quantize=False, saturate=False)

    @property
    def n_axes(self) -> int:
        """Number of axes."""
        return self.design.n_axes

    @property
    def history(self) -> int:
        """How many past DAC values the loop state keeps."""
        return max(self.truth.delay.samples, self.design.delay_samples) + 1

    def linear(self) -> "Loop":
        """The same loop with every quantiser and saturation off."""
        return dataclasses.replace(
            self, design=dataclasses.replace(self.design, u_limit=np.inf),
            adc=self.adc.ideal(),
            dac=dataclasses.replace(self.dac, quantize=False, saturate=False))


class Engine(enum.Enum):
    """Which simulation engine runs a loop."""

    AUTO = "auto"
    EVENT = "event"
    LTI = "lti"


def loop_state_size(loop: Loop) -> int:
    """Length of the flat loop state ``[x, U(k-1)..U(k-H), controller]``."""
    n = loop.n_axes
    return 2 * n + loop.history * n + initial_controller_state(loop.design).size


def loop_step(loop: Loop, s: np.ndarray, f0: np.ndarray, wx: np.ndarray,
              v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One sample of the closed loop.

    Parameters
    ----------
    s : ndarray
        Loop state ``[x (2n), U(k-1) .. U(k-H) (H n), controller state]``.
    f0 : ndarray, (n,)
        Acceleration ``F(k)`` at the sample.
    wx : ndarray, (2n,)
        The exact increment of the plant state over the period due to ``F``
        (see :func:`plant_drive`).
    v : ndarray, (n,)
        ADC noise added to ``X(k)`` before conversion.

    Returns
    -------
    s_next : ndarray
    out : ndarray, (6 n,)
        ``X, X', U(k), F(k) - U(k - l), F_hat(k) = U_ref(k) + mu1_hat(k), y(k)``.
        ``U_ref`` is the DAC force that ``mu1_hat`` is measured against (see
        :func:`~fbagen.design.controller.reference_weights`); ``F_hat == F``
        exactly in full-state mode.
    """
    n, hist = loop.n_axes, loop.history
    t, ld = loop.truth, loop.design.delay_samples
    x, h, c = s[:2 * n], s[2 * n:2 * n + hist * n], s[2 * n + hist * n:]
    past = lambda d: h[(d - 1) * n:d * n]  # noqa: E731  U(k - d), d >= 1
    y = loop.adc.convert(x[:n] + v)
    # Physical mu1 at the sample instant: the DAC value in force just before it.
    in_force = force_in_effect(t, past)
    alpha_true = np.concatenate([x, f0 - in_force])
    c_next, u_req, mu1_hat = controller_step(loop.design, c, y, alpha_true)
    u = loop.dac.convert(u_req)
    x_next = plant_step(t, x, past, u, wx)
    s_next = np.concatenate([x_next, u, h[:-n], c_next])
    # mu1_hat is F minus the force the *model* says the plant feels at the sample:
    # the truth's in_force in full-state mode, the design model's otherwise.
    ref = in_force if loop.design.mode is ObserverMode.FULL_STATE else \
        sum(w * past(d) for d, w in reference_weights(loop.design).items())
    out = np.concatenate([x, u, f0 - past(ld), ref + mu1_hat, y])
    return s_next, out


def plant_drive(truth: TruthPlant, f0: np.ndarray, f1: np.ndarray) -> np.ndarray:
    """``wx(k) = psi0 F0(k) + psi1 F1(k)`` for a stimulus linear over each period.

    ``f0``/``f1`` are (samples, n): ``F`` at the start of each period and its
    left limit at the end (equal for a piecewise-constant stimulus).
    """
    return f0 @ truth.psi0.T + f1 @ truth.psi1.T


def lti_matrices(loop: Loop) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Probe the linear loop for ``s' = A s + B w, out = C s + D w``.

    The input is ``w = [F(k) (n), wx(k) (2n), v(k) (n)]``.
    """
    lin = loop.linear()
    n, ns = lin.n_axes, loop_state_size(lin)

    def run(s, w):
        return loop_step(lin, s, w[:n], w[n:3 * n], w[3 * n:])

    cols_s = [run(e, np.zeros(4 * n)) for e in np.eye(ns)]
    cols_w = [run(np.zeros(ns), e) for e in np.eye(4 * n)]
    a = np.array([col[0] for col in cols_s]).T
    c = np.array([col[1] for col in cols_s]).T
    b = np.array([col[0] for col in cols_w]).T
    d = np.array([col[1] for col in cols_w]).T
    return a, b, c, d


def lifted_lsim(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray,
                w: np.ndarray, s0: np.ndarray | None = None, block: int = 64) -> np.ndarray:
    """Simulate ``s' = A s + B w, y = C s + D w`` in lifted blocks of ``block`` samples.

    Exact to rounding: within a block the response is one matrix product, so
    the Python loop runs once per block instead of once per sample.
    """
    ns, nw = b.shape
    ny = c.shape[0]
    n_samp = w.shape[0]
    nb = -(-n_samp // block)
    wp = np.zeros((nb * block, nw))
    wp[:n_samp] = w
    powers = [np.eye(ns)]
    for _ in range(block):
        powers.append(a @ powers[-1])
    obs = np.vstack([c @ p for p in powers[:block]])                     # (L ny, ns)
    ctrb = np.hstack([powers[block - 1 - j] @ b for j in range(block)])   # (ns, L nw)
    markov = [d] + [c @ powers[i] @ b for i in range(block - 1)]
    toe = np.zeros((block * ny, block * nw))
    for i in range(block):
        for j in range(i + 1):
            toe[i * ny:(i + 1) * ny, j * nw:(j + 1) * nw] = markov[i - j]
    wb = wp.reshape(nb, block * nw)
    drive = wb @ ctrb.T
    states = np.empty((nb, ns))
    s = np.zeros(ns) if s0 is None else s0
    a_l = powers[block]
    for i in range(nb):
        states[i] = s
        s = a_l @ s + drive[i]
    y = states @ obs.T + wb @ toe.T
    return y.reshape(nb * block, ny)[:n_samp]


@dataclass(frozen=True, eq=False)
class SimResult:
    """Per-sample outputs of a closed-loop run (arrays of shape (samples, n))."""

    t: np.ndarray
    f: np.ndarray
    x: np.ndarray
    dx: np.ndarray
    u: np.ndarray
    mu1: np.ndarray
    f_hat: np.ndarray
    y: np.ndarray
    engine: Engine
    delay_samples: int

    def measured(self) -> np.ndarray:
        """The acceleration reading ``U(k)`` aligned to ``F(k - l)`` (phase compensated)."""
        return self.u


def simulate(loop: Loop, f0: np.ndarray, f1: np.ndarray, v: np.ndarray | None = None,
             engine: Engine = Engine.AUTO) -> SimResult:
    """Run the loop over a stimulus; ``f0``, ``f1`` and ``v`` have shape (samples, n).

    ``f0``/``f1`` are as in :func:`plant_drive`; ``v`` is the ADC noise.
    ``Engine.AUTO`` takes the LTI engine when nothing is quantised, and falls
    back to the event engine if the run would have saturated.
    """
    n_samp, n = f0.shape
    v = np.zeros_like(f0) if v is None else v
    wx = plant_drive(loop.truth, f0, f1)
    if engine is Engine.AUTO:
        nonlinear = loop.adc.quantize or loop.dac.quantize
        engine = Engine.EVENT if nonlinear else Engine.LTI
        if engine is Engine.LTI:
            res = _run_lti(loop, f0, wx, v)
            needs_sat = (np.isfinite(loop.design.u_limit) or loop.dac.saturate)
            limit = min(loop.design.u_limit, loop.dac.full_scale if loop.dac.saturate else np.inf)
            if needs_sat and np.max(np.abs(res[:, 2 * n:3 * n])) > limit:
                engine = Engine.EVENT
            else:
                return _result(loop, res, f0, Engine.LTI)
    if engine is Engine.LTI:
        return _result(loop, _run_lti(loop, f0, wx, v), f0, Engine.LTI)
    return _result(loop, _run_event(loop, f0, wx, v), f0, Engine.EVENT)


def _run_lti(loop, f0, wx, v):
    a, b, c, d = lti_matrices(loop)
    return lifted_lsim(a, b, c, d, np.hstack([f0, wx, v]))


def _run_event(loop, f0, wx, v):
    s = np.zeros(loop_state_size(loop))
    out = np.empty((f0.shape[0], 6 * loop.n_axes))
    for k in range(f0.shape[0]):
        s, out[k] = loop_step(loop, s, f0[k], wx[k], v[k])
    return out


def _result(loop, out, f0, engine):
    n = loop.n_axes
    parts = [out[:, i * n:(i + 1) * n] for i in range(len(OUTPUTS))]
    t = np.arange(f0.shape[0]) * loop.design.t0
    return SimResult(t, f0, *parts, engine=engine, delay_samples=loop.design.delay_samples)
