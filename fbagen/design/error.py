"""The reading and its measurement error ``e(k) = F(k) - U(k - l)``, defined once.

The accelerometer's reading is the DAC output ``U`` delayed by the loop's
``l = delay_samples`` (the paper's phase compensation), so ``U(k - l)`` sits
under ``F(k)``. Before the run ``U = 0``; the first ``l`` samples have no
reading yet (the pipeline fills). ``l = 0`` is a loop without delay: the
reading is ``U`` itself.
"""

from __future__ import annotations

import numpy as np

__all__ = ["aligned_reading", "measurement_error"]


def _checked(ell: int, n: int) -> int:
    if isinstance(ell, bool) or not isinstance(ell, (int, np.integer)) or ell < 0:
        raise ValueError(f"the delay must be a non-negative whole number of samples, "
                         f"not {ell!r}")
    return min(int(ell), n)


def aligned_reading(u: np.ndarray, ell: int) -> np.ndarray:
    """``U(k - l)`` for ``k = 0 .. len(u) - 1`` (zeros before the run), a new array.

    The axis of time is the first; further axes (one per input axis) pass through.
    """
    u = np.asarray(u)
    ell = _checked(ell, len(u))
    return np.concatenate([np.zeros((ell,) + u.shape[1:]), u[:len(u) - ell]])


def measurement_error(f: np.ndarray, u: np.ndarray, ell: int) -> np.ndarray:
    """``e(k) = F(k) - U(k - l)`` for ``k = l .. len(f) - 1``: once the pipeline is full.

    ``f`` and ``u`` have one length (time on the first axis); the result has
    ``len(f) - l`` samples.
    """
    f, u = np.asarray(f), np.asarray(u)
    if len(f) != len(u):
        raise ValueError(f"F and U must have one length, not {len(f)} and {len(u)}")
    ell = _checked(ell, len(u))
    return f[ell:] - u[:len(u) - ell]
