"""State observers on ``alpha2 = [X, X', mu1]`` from the displacement measurement.

Only ``X`` is measured. The delay-buffer states are the controller's own past
outputs and are known exactly, so the observer estimates ``alpha2`` alone, with
the buffer as a known input. ``mu1`` is modelled as a random walk (the input
acceleration is unknown and slowly varying).

The observer is a *current* estimator: the measurement ``y(k)`` corrects the
prediction before the control of sample ``k`` is computed,
``alpha_hat(k|k) = alpha_hat(k|k-1) + L (y(k) - X_hat(k|k-1))``.
"""

from __future__ import annotations

import functools

import numpy as np
import scipy.linalg
import scipy.signal

from ..config.schema import ObserverMode
from ..errors import DesignError

__all__ = ["ObserverMode", "measurement_matrix", "kalman_gain", "pole_placement_gain",
           "check_observable"]


@functools.lru_cache(maxsize=8)
def measurement_matrix(n: int) -> np.ndarray:
    """``C_m`` with ``y = C_m alpha2 = X`` (one read-only array per ``n``: the float loop
    asks for it every sample)."""
    c = np.hstack([np.eye(n), np.zeros((n, 2 * n))])
    c.flags.writeable = False
    return c


def check_observable(a_hat: np.ndarray, c: np.ndarray) -> None:
    """Raise :class:`DesignError` unless ``(A_hat, C_m)`` is observable."""
    nx = a_hat.shape[0]
    obs = np.vstack([c @ np.linalg.matrix_power(a_hat, i) for i in range(nx)])
    sv = np.linalg.svd(obs, compute_uv=False)
    if sv[-1] <= 1e-12 * sv[0] or np.linalg.matrix_rank(obs, tol=1e-12 * sv[0]) < nx:
        raise DesignError("observer: the plant is not observable from the displacement "
                          "measurement (check plant.stiffness/damping/mass)")


def kalman_gain(a_hat: np.ndarray, c: np.ndarray, q_mu: float, q_v: float,
                r: float) -> np.ndarray:
    """Steady-state Kalman filter gain (current-estimator form).

    Parameters
    ----------
    a_hat : ndarray, (3n, 3n)
    c : ndarray, (n, 3n)
    q_mu : float
        Variance of the per-sample increment of ``mu1`` (input unit squared).
    q_v : float
        Variance of the per-sample velocity disturbance (displacement unit/s squared).
    r : float
        Measurement noise variance (displacement unit squared).
    """
    check_observable(a_hat, c)
    n = c.shape[0]
    qn = np.diag([0.0] * n + [q_v] * n + [q_mu] * n)
    rn = np.eye(n) * r
    p = scipy.linalg.solve_discrete_are(a_hat.T, c.T, qn, rn)
    return p @ c.T @ np.linalg.inv(c @ p @ c.T + rn)


def pole_placement_gain(a_hat: np.ndarray, c: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """Current-estimator gain placing the eigenvalues of ``(I - L C) A_hat``.

    The current estimator's error dynamics are ``e(k+1) = (I - L C) A_hat e(k)``,
    which is the predictor problem for ``(A_hat.T, (C A_hat).T)``.
    """
    check_observable(a_hat, c)
    ca = c @ a_hat
    res = scipy.signal.place_poles(a_hat.T, ca.T, poles)
    return res.gain_matrix.T
