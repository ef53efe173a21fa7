"""A scaled, delta-form realisation of the float controller.

The float controller (current-estimator observer, MPC gain over the delay
buffer, integrator) is rewritten over integer-friendly units:

* ``X_hat`` in ADC LSB, ``X'_hat`` in ADC LSB per sample, ``mu1_hat`` in DAC LSB;
* the delay buffer holds ``dU = T0 U_hat`` (the DAC increments) in DAC LSB;
* the integrator ``U`` is in DAC LSB.

With the observer folded into the gain, one sample is

* ``du = K_du . [alpha_p, buf, y]`` (the new increment),
* ``U' = sat(U + du)``, ``du_eff = U' - U`` (anti-windup),
* ``alpha_p' = alpha_p + K_d . [alpha_p, buf, y, du_eff]`` (delta form),
* ``accel = F_hat = U_ref + mu1_hat``, with ``U_ref = sum_d w_d D(k - d)``: ``D(k - d)``
  is the code the DAC held at ``k - d`` (``U(k - d) = U - sum_{j<d} buf`` rounded to
  the DAC resolution; the datapath keeps the past DAC codes in a delay line). From
  the unrounded ``U`` instead, F_hat would carry the DAC's rounding error
  (LSB/sqrt(12), white) unshaped: the loop shapes it out of ``U``'s band, and the
  force acting on the mass is the DAC's.

The delta form keeps the identity part of the state matrix exact, and its
accumulator carries only the increment. With a per-coefficient exponent (see
:mod:`fbagen.fixed.quantize`) it measures no less sensitive than the direct
form (``fbagen quantize`` prints both against the coefficient width): the
entries of ``A_hat`` near 1 are not the limit once every coefficient keeps its
own relative precision.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..design.controller import ControllerDesign, reference_weights
from ..design.observer import ObserverMode, measurement_matrix
from ..errors import DesignError

__all__ = ["Realisation", "realise", "state_names"]


@dataclass(frozen=True, eq=False)
class Realisation:
    """Float coefficients of every linear node, over named sources.

    Attributes
    ----------
    rows : dict
        ``{dst: {src: coefficient}}`` in destination units per source unit.
    units : dict
        ``{node: (unit, unit_name)}``: a node's code 1 at fraction 0 is ``unit``.
    deltas : tuple of str
        The observer states, each updated as ``x' = x + row``.
    n, ell : int
    references : tuple of (str, str)
        ``(U(k - d) node, its DAC-code node)`` for each delay ``d`` of ``U_ref``;
        the accel row reads the DAC-code nodes.
    reference_delays : tuple of int
        The delay ``d`` of each reference.
    plant_tau_samples : float
        The slowest time constant of the design model's plant (``1/(zeta omega_n)``), in samples.
    """

    rows: dict
    units: dict
    deltas: tuple[str, ...]
    buffer: tuple[str, ...]
    integrators: tuple[str, ...]
    inputs: tuple[str, ...]
    n: int
    ell: int
    references: tuple[tuple[str, str], ...] = ()
    plant_tau_samples: float = 0.0
    reference_delays: tuple[int, ...] = ()


def state_names(n: int, ell: int) -> tuple[list[str], list[str], list[str], list[str]]:
    """Names of the observer states, buffer slots, integrators and inputs."""
    ax = (lambda i: f"_{i}") if n > 1 else (lambda i: "")
    alpha = [f"{q}{ax(i)}" for q in ("xhat", "vhat", "muhat") for i in range(n)]
    buf = [f"du_km{ell - j}{ax(i)}" for j in range(ell) for i in range(n)]
    integ = [f"u{ax(i)}" for i in range(n)]
    inputs = [f"y{ax(i)}" for i in range(n)]
    return alpha, buf, integ, inputs


def realise(design: ControllerDesign, adc_lsb: float, dac_lsb: float) -> Realisation:
    """Scaled delta-form realisation of an observer-based design.

    Raises
    ------
    DesignError
        For a full-state design (the hardware measures only ``X``), or a zero gain.
    """
    _check_realisable(design)
    n, ell, t0 = design.n_axes, design.delay_samples, design.t0
    alpha, buf, integ, inputs = state_names(n, ell)
    units, du, du_eff, accel = _units(n, t0, adc_lsb, dac_lsb, alpha, buf, integ, inputs)
    weights = reference_weights(design)
    rows: dict = {}

    def put(dst, src, value):
        unit_dst, unit_src = units[dst][0], units[src][0]
        v = float(value) * unit_src / unit_dst
        if v != 0.0:
            rows.setdefault(dst, {})[src] = rows.get(dst, {}).get(src, 0.0) + v

    _update_rows(design, put, alpha, buf, inputs, du, du_eff)
    refs = _reading_rows(design, put, units, dac_lsb, weights, alpha, buf, integ, inputs,
                         accel)
    # The observer's re-initial value of mu1 from a settled measurement (the coil held):
    # X = G0 mu1, with G0 the model's static gain from mu1 to X.
    a_hat = design.model.model.a_hat
    app, apm = a_hat[:2 * n, :2 * n], a_hat[:2 * n, 2 * n:]
    g0 = np.linalg.solve(np.eye(2 * n) - app, apm)[:n]
    for i in range(n):
        init = f"{alpha[2 * n + i]}_init"
        units[init] = units[alpha[2 * n + i]]
        if g0[i, i] != 0:
            put(init, inputs[i], 1.0 / g0[i, i])
    rho = float(np.max(np.abs(np.linalg.eigvals(app))))
    tau = -1.0 / np.log(rho) if 0 < rho < 1 else 0.0
    return Realisation(_prune(rows), units, tuple(alpha), tuple(buf), tuple(integ),
                       tuple(inputs), n, ell, tuple(refs), tau,
                       tuple(d for _ in range(n) for d in weights))


def _check_realisable(design: ControllerDesign) -> None:
    """Refuse a design the fixed-point controller cannot realise (one line, the key)."""
    if design.mode is ObserverMode.FULL_STATE:
        raise DesignError('observer.mode must be "kalman" or "poles" for a fixed-point '
                          'controller (the hardware measures only X), not "full_state"')
    if not np.any(design.gain):
        raise DesignError(f"mpc.horizon: the MPC gain is zero, so the loop is open (a horizon "
                          f"that does not reach past the {design.delay_samples}-sample loop "
                          f"delay gives it); raise mpc.horizon")


def _units(n: int, t0: float, adc_lsb: float, dac_lsb: float, alpha: list, buf: list,
           integ: list, inputs: list) -> tuple[dict, list, list, list]:
    """``{node: (physical unit of one code, its name)}``, and the names of ``du``,
    ``du_eff`` and ``accel`` per axis."""
    units = {}
    for i in range(n):
        units[alpha[i]] = (adc_lsb, "ADC LSB")
        units[alpha[n + i]] = (adc_lsb / t0, "ADC LSB/sample")
        units[alpha[2 * n + i]] = (dac_lsb, "DAC LSB")
        units[integ[i]] = (dac_lsb, "DAC LSB")
        units[inputs[i]] = (adc_lsb, "ADC LSB")
    for b in buf:
        units[b] = (dac_lsb, "DAC LSB")
    du = [f"du{'_%d' % i if n > 1 else ''}" for i in range(n)]
    du_eff = [f"du_eff{'_%d' % i if n > 1 else ''}" for i in range(n)]
    accel = [f"accel{'_%d' % i if n > 1 else ''}" for i in range(n)]
    for name in du + du_eff + accel + ["dac"]:
        units[name] = (dac_lsb, "DAC LSB")
    return units, du, du_eff, accel


def _update_rows(design: ControllerDesign, put, alpha: list, buf: list, inputs: list,
                 du: list, du_eff: list) -> None:
    """The rows of ``du`` and of the observer's update ``alpha_p'`` (``put(dst, src, value)``
    with physical-unit coefficients)."""
    n, ell, t0 = design.n_axes, design.delay_samples, design.t0
    na = 3 * n
    a_hat, taps = design.model.model.a_hat, design.model.model.taps
    lg = design.observer_gain
    cm = measurement_matrix(n)
    ka, kb = design.gain[:, :na], design.gain[:, na:]
    i_lc = np.eye(na) - lg @ cm
    # Physical-unit coefficient blocks, columns [alpha_p (3n), buf (l n, Uhat units), y (n)].
    # du = T0 * U_hat = -T0 Ka (I - L C) alpha_p - T0 Ka L y - T0 Kb U_hat_buf
    du_alpha = -t0 * ka @ i_lc
    du_y = -t0 * ka @ lg
    du_buf = -t0 * kb                    # per U_hat; a buffer slot holds dU = T0 U_hat
    # alpha_p' = A (I - LC) alpha_p + A L y + sum_d taps_d U_hat(k-d) + taps_0 U_hat_eff
    nx_alpha = a_hat @ i_lc - np.eye(na)
    nx_y = a_hat @ lg
    nx_buf = np.hstack([taps[ell - j] for j in range(ell)])     # slot j holds U_hat(k-l+j)
    nx_du = taps[0]
    for i in range(n):
        for j in range(na):
            put(du[i], alpha[j], du_alpha[i, j])
        for j in range(ell * n):
            put(du[i], buf[j], du_buf[i, j] / t0)
        for j in range(n):
            put(du[i], inputs[j], du_y[i, j])
    for r in range(na):
        for j in range(na):
            put(alpha[r], alpha[j], nx_alpha[r, j])
        for j in range(ell * n):
            put(alpha[r], buf[j], nx_buf[r, j] / t0)
        for j in range(n):
            put(alpha[r], inputs[j], nx_y[r, j])
            put(alpha[r], du_eff[j], nx_du[r, j] / t0)


def _reading_rows(design: ControllerDesign, put, units: dict, dac_lsb: float, weights: dict,
                  alpha: list, buf: list, integ: list, inputs: list, accel: list) -> list:
    """The rows of the reading ``accel = U_ref + mu1_hat`` and of the held DAC codes it
    reads; return the ``(reference, held code)`` node pairs."""
    n, ell = design.n_axes, design.delay_samples
    na = 3 * n
    lg = design.observer_gain
    i_lc = np.eye(na) - lg @ measurement_matrix(n)
    mu_alpha, mu_y = i_lc[2 * n:], lg[2 * n:]
    # accel = U_ref + mu1_hat, U_ref = sum_d w_d D(k - d): the DAC code at k - d, from
    # U(k - d) = U(k-1) - sum_{j=1}^{d-1} dU(k-j) (requantised by the datapath).
    refs = []
    for i in range(n):
        for d, w in weights.items():
            ref = f"u_km{d}{'_%d' % i if n > 1 else ''}"
            held = f"dac_km{d}{'_%d' % i if n > 1 else ''}"
            units[ref] = units[held] = (dac_lsb, "DAC LSB")
            refs.append((ref, held))
            put(ref, integ[i], 1.0)
            for j in range(1, d):
                put(ref, buf[(ell - j) * n + i], -1.0)
            put(accel[i], held, w)
        for j in range(na):
            put(accel[i], alpha[j], mu_alpha[i, j])
        for j in range(n):
            put(accel[i], inputs[j], mu_y[i, j])
    return refs


def _prune(rows: dict, rel: float = 1e-12) -> dict:
    """Drop coefficients that are rounding noise of structural zeros.

    A term whose coefficient is below ``rel`` times the row's largest is a
    structural zero computed in floating point (e.g. the mu1 row of
    ``A_hat (I - L C) - I``); keeping it would ask for ~60 fraction bits.
    """
    out = {}
    for dst, terms in rows.items():
        top = max(abs(v) for v in terms.values())
        out[dst] = {s: v for s, v in terms.items() if abs(v) >= rel * top}
    return out
