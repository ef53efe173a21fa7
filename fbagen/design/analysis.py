"""Closed-loop analysis of a float design against the truth plant.

Frequency responses are computed analytically from the loop's LTI matrices:
for ``F(t) = exp(j w t)`` the plant drive over a period is exact
(:func:`fbagen.model.truth.sine_input_vector`), so ``mu1/F`` at the samples is
``C (zI - A)^-1 b(w) + d(w)`` with ``z = exp(j w T0)``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from ..model.truth import sine_input_vector
from ..records import Record
from .closed_loop import OUTPUTS, Engine, Loop, lti_matrices, simulate
from .controller import controller_step, initial_controller_state

__all__ = ["closed_loop_poles", "spectral_radius", "frequency_response", "controller_poles",
           "StepMetrics", "step_metrics", "DelayCase", "delay_robustness",
           "noise_response", "bandwidth_hz", "FrequencyResponse", "BODE_FROM_HZ", "bode_grid",
           "phase_deg", "phase_at_deg"]

#: The lowest frequency of every Bode plot and phase figure; the phase is continued from here.
BODE_FROM_HZ = 1.0


def closed_loop_poles(loop: Loop) -> np.ndarray:
    """Eigenvalues of the linear closed loop (truth plant + controller)."""
    return np.linalg.eigvals(lti_matrices(loop)[0])


def spectral_radius(loop: Loop) -> float:
    """Largest closed-loop pole magnitude; the loop is stable when it is below 1."""
    return float(np.max(np.abs(closed_loop_poles(loop))))


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """Complex responses per frequency, one column per output group and axis."""

    freq_hz: np.ndarray
    response: dict[str, np.ndarray]

    def db(self, name: str) -> np.ndarray:
        """Magnitude in dB of one output group (axis 0)."""
        return 20 * np.log10(np.abs(self.response[name][:, 0]))


def _solve(loop, freq_hz, input_vec, matrices=None):
    a, b, c, d = lti_matrices(loop) if matrices is None else matrices
    n, t0 = loop.n_axes, loop.design.t0
    out = {k: np.empty((len(freq_hz), n), complex) for k in OUTPUTS}
    eye = np.eye(a.shape[0])
    for i, f in enumerate(np.atleast_1d(freq_hz)):
        w = input_vec(2 * np.pi * f)
        z = np.exp(2j * np.pi * f * t0)
        resp = c @ np.linalg.solve(z * eye - a, b @ w) + d @ w
        for j, k in enumerate(OUTPUTS):
            out[k][i] = resp[j * n:(j + 1) * n]
    return FrequencyResponse(np.atleast_1d(freq_hz), out)


def frequency_response(loop: Loop, freq_hz: np.ndarray, axis: int = 0,
                       matrices=None) -> FrequencyResponse:
    """Response of every output to ``F = exp(j w t)`` on one axis.

    ``response["mu1"]`` is the measurement error ``F - U(k - l)`` over ``F``;
    ``response["F_hat"]`` is the observer-corrected reading over ``F``.
    ``matrices`` may pass in :func:`lti_matrices` of the loop, computed once.
    """
    n = loop.n_axes

    def vec(omega):
        f = np.zeros(n, complex)
        f[axis] = 1.0
        wx = sine_input_vector(loop.truth, omega) @ f
        return np.concatenate([f, wx, np.zeros(n)])

    return _solve(loop, freq_hz, vec, matrices)


def bode_grid(rate_hz: float, points: int) -> np.ndarray:
    """The frequencies of a Bode plot: ``points`` log-spaced from :data:`BODE_FROM_HZ` to
    0.45 of the sample rate ``rate_hz``."""
    return np.geomspace(BODE_FROM_HZ, 0.45 * rate_hz, points)


def phase_deg(h: np.ndarray) -> np.ndarray:
    """The phase of a response sampled on increasing frequencies, in degrees: continuous
    along them (unwrapped), its lowest-frequency point in (-180, 180].

    The one phase convention of fbagen's figures, report and JSON; a grid starting at
    :data:`BODE_FROM_HZ` (:func:`bode_grid`) gives every one the same branch.
    """
    return np.degrees(np.unwrap(np.angle(h)))


def phase_at_deg(loop: Loop, f_hz: float, output: str = "mu1", points: int = 400) -> float:
    """:func:`phase_deg` of ``loop``'s ``output`` at ``f_hz``: the value a Bode plot's phase
    curve reads there (continued from :data:`BODE_FROM_HZ` over ``points`` frequencies)."""
    grid = np.geomspace(BODE_FROM_HZ, f_hz, points)
    return float(phase_deg(frequency_response(loop, grid).response[output][:, 0])[-1])


def noise_response(loop: Loop, freq_hz: np.ndarray, axis: int = 0) -> FrequencyResponse:
    """Response of every output to ADC noise ``v`` (displacement units) on one axis."""
    n = loop.n_axes

    def vec(_omega):
        w = np.zeros(4 * n)
        w[3 * n + axis] = 1.0
        return w

    return _solve(loop, freq_hz, vec)


def bandwidth_hz(loop: Loop, output: str = "mu1", level_db: float = -10.0,
                 f_max: float | None = None) -> float:
    """Lowest frequency at which the relative measurement error reaches ``level_db``.

    For ``output="mu1"`` the error is ``|mu1/F|``; for ``"F_hat"`` it is
    ``|1 - F_hat/F|`` (the error of the observer-corrected reading).
    """
    t0 = loop.design.t0
    f_max = f_max or 0.5 / t0
    lin = 10 ** (level_db / 20)

    if output not in ("mu1", "F_hat"):
        raise ValueError(f"output must be 'mu1' or 'F_hat', not {output!r}")

    mats = lti_matrices(loop)

    def errs(freqs):
        r = frequency_response(loop, np.atleast_1d(freqs), matrices=mats).response
        return np.abs(r["mu1"][:, 0]) if output == "mu1" else np.abs(1 - r["F_hat"][:, 0])

    def err(f):
        return float(errs(f)[0])

    grid = np.geomspace(0.1, f_max * 0.999, 400)
    vals = errs(grid)
    above = np.nonzero(vals >= lin)[0]
    if len(above) == 0:
        return float(f_max)
    i = above[0]
    if i == 0:
        return float(grid[0])
    return float(scipy.optimize.brentq(lambda f: err(f) - lin, grid[i - 1], grid[i],
                                       xtol=1e-6))


def controller_poles(design) -> np.ndarray:
    """Eigenvalues of the controller on its own (observer + gain + integrator).

    With a Kalman observer these reach outside the unit circle: the controller
    is open-loop unstable and only the plant stabilises it.
    """

    lin = dataclasses.replace(design, u_limit=np.inf)
    n = design.n_axes
    c0 = initial_controller_state(lin)
    cols = [controller_step(lin, e, np.zeros(n), np.zeros(3 * n))[0] for e in np.eye(c0.size)]
    return np.linalg.eigvals(np.array(cols).T)


@dataclass(frozen=True)
class StepMetrics(Record):
    """Response of the linear loop to an acceleration step."""

    amplitude: float
    max_displacement: float
    max_u: float
    u_overshoot_ratio: float
    settling_time_s: float


def step_metrics(loop: Loop, amplitude: float, duration_s: float = 0.05) -> StepMetrics:
    """Step of ``amplitude`` at ``t = 0`` through the linear loop.

    Settling is when the reading error ``|F - U(k - l)|`` stays within 2 % of the step.
    """
    n = loop.n_axes
    k = int(round(duration_s / loop.design.t0))
    f = np.zeros((k, n))
    f[:, 0] = amplitude
    r = simulate(loop.linear(), f, f, engine=Engine.LTI)
    err = np.abs(r.mu1[:, 0])
    outside = np.nonzero(err > 0.02 * abs(amplitude))[0]
    settle = (outside[-1] + 1) * loop.design.t0 if len(outside) else 0.0
    umax = float(np.max(np.abs(r.u[:, 0])))
    return StepMetrics(amplitude, float(np.max(np.abs(r.x))), umax, umax / abs(amplitude),
                       float(settle))


@dataclass(frozen=True)
class DelayCase(Record):
    """The loop when the true delay is ``offset_samples`` off the design delay."""

    offset_samples: float
    spectral_radius: float
    stable: bool


def delay_robustness(loop_for_delay, design_delay_s: float, t0: float,
                     max_offset: int, step: float = 0.5) -> tuple[DelayCase, ...]:
    """Spectral radius when the true delay is off the design delay by ``+-step, +-2 step, ..``
    samples, up to ``max_offset`` (half samples by default: a fraction of a sample
    matters, because the DAC update then crosses a sampling instant).

    ``loop_for_delay(tau)`` builds the loop with the true delay ``tau``.
    """
    rows = []
    n = int(round(max_offset / step))
    for i in range(-n, n + 1):
        off = i * step
        tau = design_delay_s + off * t0
        if tau <= 0:
            continue
        rho = spectral_radius(loop_for_delay(tau))
        rows.append(DelayCase(off, rho, bool(rho < 1)))
    return tuple(rows)
