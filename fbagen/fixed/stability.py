"""Refuse a float design whose closed loop cannot be bounded, naming the key to change.

The overflow proof bounds every node by the loop's peak gain (the L1 norm of
its impulse response), which exists only for a stable loop. A design that is
not stable against the ZOH truth plant is refused here, before quantisation,
with the design-file key that makes it so:

* a zero MPC gain (the horizon does not reach past the loop delay, so no
  control inside it changes a weighted state): ``mpc.horizon``;
* an unstable full-state loop: ``mpc.horizon``, ``mpc.q_state``, ``mpc.r``
  (and ``model.hold`` for the paper's ramp model);
* a stable full-state loop with an unstable observer loop: ``model.hold``
  for the ramp model, else the observer's tuning keys.
"""

from __future__ import annotations

import numpy as np

from ..config import DesignConfig
from ..design.analysis import spectral_radius
from ..design.controller import ControllerDesign
from ..design.observer import ObserverMode
from ..design.summary import full_state_variant
from ..design.synthesis import make_loop
from ..errors import DesignError
from ..model import Hold
from .ranges import PEAK_SAMPLES, RHO_MAX

__all__ = ["check_stable"]

_NOT_PROVABLE = "overflow cannot be proved"


def _horizon(cfg: DesignConfig) -> str:
    h = cfg.mpc.horizon
    return '"infinite"' if h is None else str(h)


def _unstable(rho: float) -> str:
    return "unstable" if rho >= 1 else "barely stable"


def _need(rho: float) -> str:
    """What a barely stable loop misses (the peak-gain sums' window)."""
    return "" if rho >= 1 else (f"; the proof sums the impulse response over "
                                f"{PEAK_SAMPLES} samples and needs below {RHO_MAX:.5f}")


def check_stable(cfg: DesignConfig, design: ControllerDesign, setup=None, loop=None) -> None:
    """Raise :class:`DesignError` unless the float loop of ``design`` is stable.

    The loop the hardware runs (the gain with its observer) is checked against
    the ZOH truth plant with ideal converters; if it is unstable, the
    full-state loop (the gain alone) tells the gain's fault from the observer's.
    ``setup`` is the design's :func:`~fbagen.design.synthesis.loop_setup` (made
    when not given), ``loop`` the design's loop with ideal converters (made when
    not given).

    Raises
    ------
    DesignError
        One line: what is unstable, its spectral radius, and the keys to change.
    """
    ell = design.delay_samples
    if not np.any(design.gain):
        if cfg.mpc.horizon is not None and cfg.mpc.horizon <= ell:
            raise DesignError(
                f"mpc.horizon = {cfg.mpc.horizon} does not reach past the loop delay ({ell} "
                f"samples): no control inside the horizon changes a weighted state, so the MPC "
                f"gain is zero, the loop is open and {_NOT_PROVABLE}; raise mpc.horizon above "
                f"{ell} (the paper uses 500)")
        raise DesignError(
            f"mpc.q_state: the MPC gain is zero (mpc.horizon = {_horizon(cfg)}): the loop "
            f"is open and {_NOT_PROVABLE}; weight X or mu1 in mpc.q_state")
    rho = spectral_radius(make_loop(cfg, design, quantized=False, setup=setup)
                          if loop is None else loop)
    if rho < RHO_MAX:
        return                            # the loop the hardware runs can be bounded
    rho_fs = spectral_radius(make_loop(cfg, full_state_variant(design), quantized=False,
                                       setup=setup))
    if not rho_fs < RHO_MAX:
        ramp = (' or set model.hold = "zoh" (the ramp model does not match the DAC)'
                if cfg.hold is Hold.RAMP else "")
        raise DesignError(
            f"mpc: the closed loop is {_unstable(rho_fs)} (spectral radius {rho_fs:.6g} with "
            f"full-state feedback against the ZOH truth plant{_need(rho_fs)}): "
            f"{_NOT_PROVABLE}; raise mpc.horizon (now {_horizon(cfg)}, the loop delay is {ell} "
            f"samples) or change mpc.q_state or mpc.r{ramp} (fbagen design shows the loop)")
    where = f"(spectral radius {rho:.6g} against the ZOH truth plant{_need(rho)}; with " \
            f"full-state feedback it is {rho_fs:.6g})"
    if cfg.hold is Hold.RAMP:
        raise DesignError(
            f'model.hold = "ramp": the observer loop is {_unstable(rho)} {where}: the observer '
            f"predicts a ramping U but the DAC holds it, and {_NOT_PROVABLE}; set "
            f'model.hold = "zoh"')
    keys = ("observer.poles" if design.mode is ObserverMode.POLES else
            "observer.mu_step_std, observer.velocity_std or observer.measurement_std")
    raise DesignError(f"observer: the observer loop is {_unstable(rho)} {where}: "
                      f"{_NOT_PROVABLE}; change {keys}")
