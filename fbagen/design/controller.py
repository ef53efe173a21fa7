"""The float controller: observer, MPC gain over the delay buffer, and integrator.

:class:`ControllerDesign` is the frozen result of the float design stage and
the input of the fixed-point stage. :func:`controller_step` is the one
description of its arithmetic, used by every float simulation: the fast LTI
engine probes it for its matrices, the sample-by-sample engine calls it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import AugmentedModel, Hold
from .observer import ObserverMode, measurement_matrix

__all__ = ["ControllerDesign", "controller_step", "controller_state_size",
           "initial_controller_state", "reference_weights"]


@dataclass(frozen=True, eq=False)
class ControllerDesign:
    """A float force-balance controller.

    Attributes
    ----------
    model : AugmentedModel
        The design model ``Z(k+1) = E Z(k) + G U_hat(k)``.
    gain : ndarray, (n, 3n + l n)
        ``U_hat(k) = -gain @ Z(k)``, in the state order of
        :meth:`AugmentedModel.state_labels`.
    observer_gain : ndarray or None, (3n, n)
        Current-estimator gain ``L``; ``None`` in full-state mode.
    mode : ObserverMode
    u_limit : float
        The integrator ``U`` saturates at ``+-u_limit`` (the DAC full scale);
        the buffer then records the increment actually applied (anti-windup).
    """

    model: AugmentedModel
    gain: np.ndarray
    observer_gain: np.ndarray | None
    mode: ObserverMode
    u_limit: float = np.inf

    def __post_init__(self):
        # C order: a pickled copy (the stage cache, a build's worker process) computes bit
        # for bit as this one does; BLAS takes another path for a strided view.
        object.__setattr__(self, "gain", np.ascontiguousarray(self.gain))
        if self.observer_gain is not None:
            object.__setattr__(self, "observer_gain", np.ascontiguousarray(self.observer_gain))

    @property
    def t0(self) -> float:
        """Sample period in seconds."""
        return self.model.model.delay.t0

    @property
    def n_axes(self) -> int:
        """Number of axes."""
        return self.model.n_axes

    @property
    def delay_samples(self) -> int:
        """``l``, the whole-sample part of the design delay."""
        return self.model.model.delay.samples


def controller_state_size(design: ControllerDesign) -> int:
    """Length of the flat controller state ``[alpha_pred, buffer, U(k-1)]``."""
    n, ell = design.n_axes, design.delay_samples
    return 3 * n + ell * n + n


def initial_controller_state(design: ControllerDesign) -> np.ndarray:
    """All-zero controller state."""
    return np.zeros(controller_state_size(design))


def controller_step(design: ControllerDesign, c: np.ndarray, y: np.ndarray,
                    alpha_true: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Advance the controller by one sample.

    Parameters
    ----------
    c : ndarray
        Flat state ``[alpha_pred (3n), U_hat(k-l) .. U_hat(k-1) (l n), U(k-1) (n)]``.
    y : ndarray, (n,)
        Measured displacement ``X(k)`` in the plant's displacement unit.
    alpha_true : ndarray, (3n,), optional
        ``[X, X', mu1]`` of the truth plant; used only in full-state mode.

    Returns
    -------
    c_next : ndarray
    u : ndarray, (n,)
        ``U(k)``, the new DAC value in the input unit.
    mu1_hat : ndarray, (n,)
        The filtered estimate ``mu1_hat(k|k)`` (``mu1`` itself in full-state mode).
    """
    n, ell, t0 = design.n_axes, design.delay_samples, design.t0
    na = 3 * n
    alpha_pred, buf, u_prev = c[:na], c[na:na + ell * n], c[na + ell * n:]
    if design.mode is ObserverMode.FULL_STATE:
        alpha = alpha_true
    else:
        alpha = alpha_pred + design.observer_gain @ (y - measurement_matrix(n) @ alpha_pred)
    z = np.concatenate([alpha, buf])
    u = np.clip(u_prev + t0 * -(design.gain @ z), -design.u_limit, design.u_limit)
    uhat = (u - u_prev) / t0
    taps = design.model.model.taps
    pred = design.model.model.a_hat @ alpha + taps[0] @ uhat
    for d in range(1, ell + 1):
        pred = pred + taps[d] @ buf[(ell - d) * n:(ell - d + 1) * n]
    c_next = np.concatenate([pred, buf[n:], uhat, u])
    return c_next, u, alpha[2 * n:]


def reference_weights(design: ControllerDesign) -> dict[int, float]:
    """``U_ref = sum_d w_d U(k - d)``: the DAC force in effect at sample ``k`` in the design model.

    ``mu1_hat(k)`` estimates ``F(k) - U_ref(k)``, so ``F_hat = U_ref + mu1_hat``.
    With ``eps = 0`` (both holds) the update of ``U(k - l)`` lands just after the
    sample, so ``U_ref = U(k - l - 1)``. With ``eps > 0`` a ZOH model has already
    applied ``U(k - l)``; the ramp model is ``eps / T0`` of the way from
    ``U(k - l - 1)`` to ``U(k - l)``.
    """
    delay = design.model.model.delay
    ell = delay.samples
    if delay.eps == 0.0:
        return {ell + 1: 1.0}
    if design.model.model.hold is Hold.ZOH:
        return {ell: 1.0}
    w = delay.eps / delay.t0
    return {ell + 1: 1.0 - w, ell: w}
