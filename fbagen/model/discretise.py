"""Exact discretisation with loop delay, and the delay-buffer augmentation.

Implements paper eq. (6)-(9) and Appendix A for both delay cases
(``tau = l T0`` and ``tau = l T0 - eps``) and for two actuator holds:

* :attr:`Hold.RAMP` -- the paper's model: ``U_hat = U'`` is held constant over a
  period, so ``U`` ramps between samples;
* :attr:`Hold.ZOH` -- a real DAC: ``U`` is held, so ``U'`` is a train of impulses
  ``T0 U_hat(j)`` at the update instants ``j T0 + tau``.

Every integral is the matrix exponential of an augmented block matrix.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from .plant import Plant, first_augmentation

__all__ = ["Hold", "DelaySplit", "split_delay", "expm_integral", "DelayModel",
           "discretise", "AugmentedModel", "augment"]

_INTEGER_TOL = 1e-9


class Hold(enum.Enum):
    """How the actuator input behaves between samples in the *design* model."""

    RAMP = "ramp"
    ZOH = "zoh"


@dataclass(frozen=True)
class DelaySplit:
    """A delay ``tau = l T0 - eps`` with ``l >= 1`` and ``0 <= eps < T0``."""

    samples: int
    eps: float
    t0: float

    @property
    def tau(self) -> float:
        """The delay in seconds."""
        return self.samples * self.t0 - self.eps

    @property
    def is_integer(self) -> bool:
        """Case 1 of the paper (``eps == 0``)."""
        return self.eps == 0.0


def split_delay(tau: float, t0: float) -> DelaySplit:
    """Split a positive delay into ``l`` whole samples minus ``eps``.

    Delays within ``1e-9`` samples of an integer are case 1 (``eps = 0``).
    """
    if not tau > 0:
        raise ValueError(f"delay must be positive, not {tau!r}")
    d = tau / t0
    nearest = round(d)
    if nearest >= 1 and abs(d - nearest) < _INTEGER_TOL:
        return DelaySplit(int(nearest), 0.0, t0)
    ell = math.ceil(d)
    return DelaySplit(ell, (ell - d) * t0, t0)


def expm_integral(a: np.ndarray, b: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(exp(A t), integral_0^t exp(A s) ds B)`` from one block exponential."""
    n, m = b.shape
    blk = np.zeros((n + m, n + m))
    blk[:n, :n] = a
    blk[:n, n:] = b
    e = expm(blk * t)
    return e[:n, :n], e[:n, n:]


@dataclass(frozen=True, eq=False)
class DelayModel:
    """``alpha2(k+1) = A_hat alpha2(k) + sum_d taps[d] U_hat(k - d)``.

    Attributes
    ----------
    a_hat : ndarray, (3n, 3n)
    taps : ndarray, (l + 1, 3n, n)
        ``taps[d]`` multiplies ``U_hat(k - d)``; only ``d = l - 1`` and ``d = l``
        are non-zero. The minus sign of ``mu1' = F' - U'(t - tau)`` is included.
    delay : DelaySplit
    hold : Hold
    """

    a_hat: np.ndarray
    taps: np.ndarray
    delay: DelaySplit
    hold: Hold

    def __post_init__(self):
        # C order: a pickled copy (the stage cache, a build's worker process) computes bit
        # for bit as this one does; BLAS takes another path for a strided view.
        for name in ("a_hat", "taps"):
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name)))

    @property
    def n_axes(self) -> int:
        """Number of axes."""
        return self.taps.shape[2]


def discretise(plant: Plant, delay: DelaySplit, hold: Hold) -> DelayModel:
    """Discretise the first augmentation exactly (paper eq. 6a/6b, A7/A8)."""
    a2, b2 = first_augmentation(plant)
    t0, eps, ell = delay.t0, delay.eps, delay.samples
    a_hat, gam_t0 = expm_integral(a2, b2, t0)
    taps = np.zeros((ell + 1, *b2.shape))
    if hold is Hold.RAMP:
        gam_eps = expm_integral(a2, b2, eps)[1] if eps > 0 else np.zeros_like(b2)
        taps[ell] = -(gam_t0 - gam_eps)      # B_hat: integral from eps to T0
        taps[ell - 1] += -gam_eps            # C_hat: integral from 0 to eps
    elif eps == 0.0:
        # Impulse at the start of the interval (just after the sample at k T0).
        taps[ell] = -t0 * a_hat @ b2
    else:
        # Impulse at (k + 1) T0 - eps, driven by the control of sample k - l + 1.
        taps[ell - 1] = -t0 * expm(a2 * eps) @ b2
    return DelayModel(a_hat, taps, delay, hold)


@dataclass(frozen=True, eq=False)
class AugmentedModel:
    """Second augmentation ``Z(k+1) = E Z(k) + G U_hat(k)`` (paper eq. 8-9).

    ``Z = [X, X', mu1, U_hat(k-l), ..., U_hat(k-1)]`` with ``3n + l n`` entries.
    """

    e: np.ndarray
    g: np.ndarray
    model: DelayModel

    def __post_init__(self):
        for name in ("e", "g"):                        # C order, as DelayModel's
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name)))

    @property
    def n_axes(self) -> int:
        """Number of axes."""
        return self.model.n_axes

    @property
    def n_state(self) -> int:
        """Dimension of ``Z``."""
        return self.e.shape[0]

    def state_labels(self) -> list[str]:
        """Human-readable names of the entries of ``Z``, in order."""
        n, ell = self.n_axes, self.model.delay.samples
        ax = (lambda i: f"[{i}]") if n > 1 else (lambda i: "")
        labels = [f"X{ax(i)}" for i in range(n)] + [f"dX{ax(i)}" for i in range(n)]
        labels += [f"mu1{ax(i)}" for i in range(n)]
        for j in range(ell):
            labels += [f"Uhat(k-{ell - j}){ax(i)}" for i in range(n)]
        return labels


def augment(model: DelayModel) -> AugmentedModel:
    """Append the delay buffer ``U_hat(k-l) ... U_hat(k-1)`` to the state."""
    n, ell = model.n_axes, model.delay.samples
    na = 3 * n
    nz = na + ell * n
    e = np.zeros((nz, nz))
    g = np.zeros((nz, n))
    e[:na, :na] = model.a_hat
    for d in range(1, ell + 1):
        col = na + (ell - d) * n               # buffer slot holding U_hat(k - d)
        e[:na, col:col + n] = model.taps[d]
    g[:na] = model.taps[0]
    for j in range(ell - 1):                   # shift the buffer by one sample
        e[na + j * n:na + (j + 1) * n, na + (j + 1) * n:na + (j + 2) * n] = np.eye(n)
    g[na + (ell - 1) * n:] = np.eye(n)
    return AugmentedModel(e, g, model)
