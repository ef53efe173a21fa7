"""Fixed against float: the one-step error, limit cycles, and over-range recovery.

The observer-based controller is open-loop unstable, so replaying one ADC
record through a float and a fixed controller separately only measures how
fast a rounding difference grows. Instead, at every sample of a closed-loop
bit-true run, the float controller is evaluated from the fixed controller's
own state (converted exactly) on the same ADC code, and the two outputs are
compared: the **one-step error**, the arithmetic error of one sample.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..design.controller import controller_step
from ..design.error import measurement_error
from ..design.observer import ObserverMode, measurement_matrix
from .datapath import Dot, NodeRole
from .design import FixedDesign
from .loop import FixedRun, run_fixed_loop

__all__ = ["float_state", "OneStepError", "one_step_error", "OneStepTerms", "one_step_terms",
           "limit_cycle_amplitude",
           "ShockResult", "shock_recovery"]


def float_state(fd: FixedDesign, names: list[str], codes: tuple) -> np.ndarray:
    """The float controller's state ``[alpha_p, U_hat buffer, U(k-1)]`` for fixed codes."""
    dp, t0 = fd.datapath, fd.design.t0
    val = {nm: c * 2.0 ** -dp.fmt(nm).frac_bits * dp.node(nm).unit for nm, c in zip(names, codes)}
    real = fd.realisation
    alpha = [val[a] for a in real.deltas]
    buf = [val[b] / t0 for b in real.buffer]              # dU -> U_hat
    return np.array(alpha + buf + [val[u] for u in real.integrators])


@dataclass(frozen=True)
class OneStepError:
    """One-step error of the controller output ``U``, in DAC LSB, over a run."""

    rms_lsb: float
    max_lsb: float
    samples: int
    errors: np.ndarray = dataclasses.field(repr=False)


def one_step_error(fd: FixedDesign, run: FixedRun) -> OneStepError:
    """Float output from the fixed state, minus the fixed integrator output, per sample.

    The observer's controller step is evaluated for every sample at once (the
    same arithmetic as :func:`~fbagen.design.controller.controller_step`, as
    matrix products over the run).
    """
    dp = fd.datapath
    u_name, = fd.realisation.integrators
    iu = run.state_names.index(u_name)
    f_u = dp.fmt(u_name).frac_bits
    n = len(run.states) - 1
    design = fd.design
    if design.mode is not ObserverMode.FULL_STATE and design.n_axes == 1 and n > 0:
        real, names = fd.realisation, run.state_names
        scale = np.array([2.0 ** -dp.fmt(nm).frac_bits * dp.node(nm).unit for nm in names])
        val = np.array(run.states[:n], dtype=float) * scale
        col = {nm: i for i, nm in enumerate(names)}
        alpha_pred = val[:, [col[a] for a in real.deltas]]
        buf = val[:, [col[b] for b in real.buffer]] / design.t0       # dU -> U_hat
        u_prev = val[:, [col[u] for u in real.integrators]]
        y = np.asarray(run.adc[:n], dtype=float).reshape(n, 1) * fd.adc_lsb
        alpha = alpha_pred + (y - alpha_pred @ measurement_matrix(1).T) @ design.observer_gain.T
        z = np.concatenate([alpha, buf], axis=1)
        u = np.clip(u_prev + design.t0 * -(z @ design.gain.T), -design.u_limit, design.u_limit)
        u_fixed = np.array([s[iu] for s in run.states[1:n + 1]], dtype=float) * 2.0 ** -f_u
        err = u_fixed - u[:, 0] / fd.dac_lsb
        return OneStepError(float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err))), n,
                            err)
    err = np.empty(n)
    for k in range(n):
        c = float_state(fd, run.state_names, run.states[k])
        y = np.array([run.adc[k] * fd.adc_lsb])
        _, u, _ = controller_step(fd.design, c, y)
        u_fixed = run.states[k + 1][iu] * 2.0 ** -f_u
        err[k] = u_fixed - u[0] / fd.dac_lsb
    return OneStepError(float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err))), n, err)


@dataclass(frozen=True)
class OneStepTerms:
    """The one-step error of ``U`` split into its causes, DAC LSB per sample.

    The fixed ``U`` row (the ``du`` :class:`~fbagen.fixed.datapath.Dot`) differs
    from the float controller only by its coefficients' quantisation and the
    rounding of the result, so, exactly,
    ``one_step_error = sum(coefficient.values()) + rounding``.

    Attributes
    ----------
    coefficient : dict
        ``{source: (c_fixed - c_float) * value}`` per source of the row: a
        deterministic error proportional to the state, not noise.
    rounding : ndarray
        The rest: the rounding of ``du`` to ``U``'s resolution.
    bound : float
        The worst case over the proved envelope: ``sum |c_fixed - c_float| *
        bound(source)`` plus half a ``U`` LSB (rounding), from the range proof.
    """

    coefficient: dict
    rounding: np.ndarray
    bound: float


def one_step_terms(fd: FixedDesign, run: FixedRun, err: OneStepError) -> OneStepTerms:
    """:class:`OneStepTerms` of ``err`` (:func:`one_step_error` of ``run``, with states)."""
    dp = fd.datapath
    row = next(op for op in dp.ops if isinstance(op, Dot)
               and op.dst == dp.the(NodeRole.INCREMENT))
    delta = [c * 2.0 ** -cf - f for c, cf, f in zip(row.coefs, row.coef_fracs, row.float_coefs)]
    slot = {nm: i for i, nm in enumerate(run.state_names)}
    n = err.samples
    coef = {}
    for src, dl in zip(row.srcs, delta):
        if src in slot:
            codes = np.array([float(run.states[k][slot[src]]) for k in range(n)])
        else:                               # the (gated) measurement: the ADC code in range
            codes = np.asarray(run.adc[:n], dtype=float)
        coef[src] = dl * codes * 2.0 ** -dp.fmt(src).frac_bits
    rounding = err.errors - np.sum(list(coef.values()), axis=0)
    y = dp.inputs[0]
    bound = sum(abs(dl) * fd.bounds.get(src, fd.bounds[y]) for src, dl in zip(row.srcs, delta))
    f_u = dp.fmt(dp.the(NodeRole.INTEGRATOR)).frac_bits
    return OneStepTerms(coef, rounding, float(bound + 2.0 ** -(f_u + 1)))


def limit_cycle_amplitude(fd: FixedDesign, truth, x0_um: float = 1.0, samples: int = 20000,
                          tail: int = 5000) -> int:
    """Peak-to-peak DAC code over the last ``tail`` samples at zero input, no noise.

    The loop starts from a displaced proof mass; 0 means the code settles.
    """
    z = np.zeros((samples, 1))
    run = run_fixed_loop(fd.datapath, truth, fd.adc_lsb, fd.adc_bits, fd.dac_lsb, z, z,
                         x0=np.array([x0_um, 0.0]), record_states=False)
    last = run.dac[-tail:]
    return int(last.max() - last.min())


@dataclass(frozen=True)
class ShockResult:
    """An over-range shock through the bit-true loop."""

    amplitude: float
    duration_s: float
    saturation_events: dict
    total_events: int
    recovery_time_s: float | None
    dac: np.ndarray = dataclasses.field(repr=False, default=None)


def shock_recovery(fd: FixedDesign, truth, amplitude: float, duration_s: float = 1e-3,
                   settle_s: float = 0.05, tolerance: float = 0.01) -> ShockResult:
    """Apply ``amplitude`` for ``duration_s``, then zero; measure the recovery.

    Recovery is when the reading error ``|F - U(k - l)|`` last exceeds
    ``tolerance * fixed.input_full_scale`` after the shock ends.
    """
    t0 = fd.design.t0
    k_shock, k_total = int(round(duration_s / t0)), int(round((duration_s + settle_s) / t0))
    f = np.zeros((k_total, 1))
    f[:k_shock] = amplitude
    run = run_fixed_loop(fd.datapath, truth, fd.adc_lsb, fd.adc_bits, fd.dac_lsb, f, f,
                         record_states=False)
    ell = truth.delay.samples
    u = run.dac * fd.dac_lsb
    err = np.abs(measurement_error(f[:, 0], u, ell))
    after = np.nonzero(err[k_shock:] > tolerance * fd.spec.input_full_scale)[0]
    rec = None if len(after) and after[-1] >= len(err) - k_shock - 1 else \
        (float((after[-1] + 1) * t0) if len(after) else 0.0)
    return ShockResult(amplitude, duration_s, run.events, int(run.count[-1]), rec, run.dac)
