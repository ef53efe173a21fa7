"""The one definition of *locked*: the tracking error, its sliding rms, the re-lock verdict.

There is one definition of *locked*, :func:`lock_recovery`, used everywhere
(table, tests, the build's spec sheet, the sweep). The tracking error is

    e(k) = F(k) - U(k - l)

(input units: the acceleration at sample ``k`` minus the DAC's feedback
``l`` samples earlier, ``l`` the loop delay in whole samples). Its sliding
rms over a window of ``W`` samples starting at sample ``s`` is
``r(s) = rms(e[s : s + W])``. The pre-fault level is ``P = r(k0 - W)``, the
window just before the overload starts at ``k0``; the threshold is
``T = max(factor * P, floor)``. The loop is *re-locked at* ``s*``, the first
sample at or after the overload's end such that every window starting from
``s*`` to the end of the run has ``r(s) <= T``; the recovery time is
``s* - end`` samples. The loop has *re-locked* if ``s*`` exists and the
criterion held for at least ``hold`` samples of window starts before the run
ends; else the row reads "not re-locked" (within the run). Defaults
(:func:`default_criterion`): ``W`` = 5 ms (one period of the 200 Hz sine),
``factor`` = 2 (+6 dB), ``hold`` = 10 ms, ``floor`` = 2 DAC LSB.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import DesignConfig
from ..errors import DesignError

__all__ = ["LockCriterion", "Relock", "default_criterion", "tracking_error", "lock_recovery"]


@dataclass(frozen=True)
class LockCriterion:
    """When the loop counts as locked (see the module's text).

    Attributes
    ----------
    window : int
        ``W``, samples of the sliding rms of the tracking error.
    factor : float
        The rms allowed, relative to the pre-fault rms.
    hold : int
        Samples of window starts the criterion must hold for before the run ends.
    floor : float
        The least threshold, input units (a noiseless loop at rest has ``P = 0``).
    """

    window: int
    factor: float
    hold: int
    floor: float

    def __post_init__(self):
        for name in ("window", "hold"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise DesignError(f"lock criterion {name} must be a positive integer, not {v!r}")
        for name in ("factor", "floor"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 \
                    or (name == "factor" and v < 1):
                raise DesignError(f"lock criterion {name} must be a finite number "
                                  f"{'of at least 1' if name == 'factor' else '>= 0'}, not {v!r}")


def default_criterion(cfg: DesignConfig) -> LockCriterion:
    """``W`` = 5 ms, factor 2, hold 10 ms, floor 2 DAC LSB (samples of ``cfg``'s rate)."""
    return LockCriterion(window=max(1, round(5e-3 / cfg.t0)), factor=2.0,
                         hold=max(1, round(10e-3 / cfg.t0)), floor=2.0 * cfg.dac.lsb)


@dataclass(frozen=True)
class Relock:
    """The verdict of :func:`lock_recovery` on one run."""

    pre_rms: float               #: ``P``, input units
    threshold: float             #: ``T``
    peak_rms: float              #: the largest ``r(s)`` from the overload's start on
    samples: int | None          #: ``s* - end`` (None: not re-locked)

    @property
    def relocked(self) -> bool:
        return self.samples is not None


def tracking_error(f: np.ndarray, dac: np.ndarray, dac_lsb: float, ell: int) -> np.ndarray:
    """``e(k) = F(k) - U(k - l)``, ``U(k) = dac(k) * dac_lsb`` (``U = 0`` before the run)."""
    f = np.asarray(f, dtype=float).reshape(-1)
    u = np.asarray(dac, dtype=float).reshape(-1) * dac_lsb
    if ell < 0 or f.shape != u.shape:
        raise ValueError(f"need ell >= 0 and F, U of one length, not {ell}, {f.shape}, {u.shape}")
    lagged = np.concatenate([np.zeros(ell), u[:len(u) - ell]]) if ell else u
    return f - lagged


def _window_rms(e: np.ndarray, w: int) -> np.ndarray:
    """``r(s)`` for ``s = 0 .. len(e) - w`` (exact: cumulative sums of squares)."""
    c = np.concatenate([[0.0], np.cumsum(np.square(e, dtype=float))])
    return np.sqrt(np.maximum(c[w:] - c[:-w], 0.0) / w)


def lock_recovery(e: np.ndarray, k0: int, end: int, crit: LockCriterion) -> Relock:
    """The re-lock of the tracking error ``e`` after an overload over ``k0 .. end - 1``.

    Raises
    ------
    ValueError
        If there is not one window before ``k0``, or ``k0 .. end`` does not fit the run.
    """
    e = np.asarray(e, dtype=float).reshape(-1)
    w = crit.window
    if not (w <= k0 <= end <= len(e) - w):
        raise ValueError(f"need window {w} <= k0 {k0} <= end {end} <= {len(e) - w} "
                         f"(one window before the overload and one after it)")
    r = _window_rms(e, w)
    pre = float(r[k0 - w])
    thr = max(crit.factor * pre, crit.floor)
    after = r[end:]
    bad = np.flatnonzero(after > thr)
    start = 0 if bad.size == 0 else int(bad[-1]) + 1       # s* - end
    held = after.size - start                               # window starts that hold
    samples = start if held >= crit.hold else None
    return Relock(pre, thr, float(r[k0:].max()), samples)
