"""The unconstrained MPC gain over the delay-augmented state (paper eq. 10-22).

Unconstrained MPC is a constant linear feedback ``U_hat(k) = -K Z(k)``. Three
ways to compute ``K`` are provided:

* :func:`batch_gain` -- the paper's batch least-squares problem (eq. 17-22),
  solved by an orthogonal factorisation (never ``(A3' A3)^-1``);
* :func:`riccati_gain` -- the backward Riccati recursion over the same horizon;
* :func:`dare_gain` -- the infinite-horizon limit, from the discrete algebraic
  Riccati equation.

The two finite-horizon gains are the same mathematical object and agree to
rounding.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..config.schema import GainMethod

__all__ = ["GainMethod", "weight_root", "batch_gain", "riccati_gain", "dare_gain",
           "mpc_gain"]


def weight_root(w: np.ndarray) -> np.ndarray:
    """A factor ``F`` with ``F.T @ F == w`` for a symmetric positive semi-definite ``w``."""
    vals, vecs = np.linalg.eigh((w + w.T) / 2)
    return (vecs * np.sqrt(np.clip(vals, 0.0, None))).T


def batch_gain(e: np.ndarray, g: np.ndarray, q: np.ndarray, r: np.ndarray,
               qf: np.ndarray, horizon: int) -> np.ndarray:
    """The paper's batch MPC gain (eq. 11-22).

    Builds ``Zbar = S Z + H Ubar`` and minimises ``||A3 Ubar + B3||^2`` with
    ``A3 = [Gz H; Gu]`` and ``B3 = [Gz S Z; 0]``; the first ``m`` rows of the
    least-squares solution for ``B3 = [Gz S; 0]`` are ``K``.

    Parameters
    ----------
    e, g : ndarray
        ``Z(k+1) = E Z(k) + G U_hat(k)``.
    q, r, qf : ndarray
        Stage, input and terminal weights.
    horizon : int
        Prediction horizon ``N``.

    Returns
    -------
    ndarray, shape (m, nz)
    """
    nz, m = g.shape
    n = horizon
    powers = np.empty((n + 1, nz, nz))
    powers[0] = np.eye(nz)
    for i in range(1, n + 1):
        powers[i] = e @ powers[i - 1]
    eg = powers[:n] @ g                                    # E^i G, i = 0..N-1
    h = np.zeros((n + 1, nz, n, m))
    for d in range(n):
        j = np.arange(n - d)
        h[j + d + 1, :, j, :] = eg[d]
    fq, fqf, fr = weight_root(q), weight_root(qf), weight_root(r)
    gz = [fq] * n + [fqf]
    gz_h = np.concatenate([gz[i] @ h[i].reshape(nz, n * m) for i in range(n + 1)])
    gz_s = np.concatenate([gz[i] @ powers[i] for i in range(n + 1)])
    a3 = np.vstack([gz_h, np.kron(np.eye(n), fr)])
    b3 = np.vstack([gz_s, np.zeros((n * m, nz))])
    q_, r_ = np.linalg.qr(a3)
    sol = scipy.linalg.solve_triangular(r_[:m * 1 * n, :], q_.T @ b3)
    return sol[:m]


def riccati_gain(e: np.ndarray, g: np.ndarray, q: np.ndarray, r: np.ndarray,
                 qf: np.ndarray, horizon: int) -> np.ndarray:
    """First-step gain of the backward Riccati recursion over ``horizon`` steps."""
    p = qf.copy()
    k = np.zeros((g.shape[1], e.shape[0]))
    for _ in range(horizon):
        gp = g.T @ p
        k = np.linalg.solve(r + gp @ g, gp @ e)
        p = q + e.T @ p @ (e - g @ k)
        p = (p + p.T) / 2
    return k


def dare_gain(e: np.ndarray, g: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Infinite-horizon LQR gain from the discrete algebraic Riccati equation."""
    p = scipy.linalg.solve_discrete_are(e, g, q, r)
    gp = g.T @ p
    return np.linalg.solve(r + gp @ g, gp @ e)


def mpc_gain(method: GainMethod, e: np.ndarray, g: np.ndarray, q: np.ndarray,
             r: np.ndarray, qf: np.ndarray, horizon: int | None) -> np.ndarray:
    """Dispatch on :class:`GainMethod`; ``horizon`` is ignored for DARE."""
    if method is GainMethod.DARE:
        return dare_gain(e, g, q, r)
    fn = batch_gain if method is GainMethod.BATCH else riccati_gain
    return fn(e, g, q, r, qf, horizon)
