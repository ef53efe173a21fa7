"""The figures of a float design: :class:`DesignSummary`, ``fbagen design --json``'s."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..config import DesignConfig, ObserverConfig
from ..model import Hold
from ..records import Record
from .analysis import (DelayCase, StepMetrics, bandwidth_hz, controller_poles,
                       delay_robustness, spectral_radius, step_metrics)
from .controller import ControllerDesign
from .margins import Margin, PlantParameter, delay_margin, plant_margins
from .observer import ObserverMode
from .run import Units
from .synthesis import DesignLoops, design_controller, make_loop

__all__ = ["DesignSummary", "ByMode", "DelaySplit", "design_summary",
           "observer_variant", "full_state_variant"]


def full_state_variant(design: ControllerDesign) -> ControllerDesign:
    """The same gain with the paper's full-state idealisation."""
    return dataclasses.replace(design, observer_gain=None, mode=ObserverMode.FULL_STATE)


def observer_variant(cfg: DesignConfig, design: ControllerDesign) -> ControllerDesign:
    """The design with its observer; a default Kalman filter if the file has none."""
    if design.mode is not ObserverMode.FULL_STATE:
        return design
    kcfg = dataclasses.replace(cfg, observer=ObserverConfig(ObserverMode.KALMAN))
    return design_controller(kcfg)


def _plant_warnings(cfg: DesignConfig) -> list[str]:
    """What the design assumes of an open-loop unstable plant (a pole in the right half plane,
    e.g. a negative stiffness): said, since it builds like any other."""
    a1, _ = cfg.plant.first_order()
    poles = np.linalg.eigvals(a1)
    right = sorted({float(round(p.real, 6)) for p in poles if p.real > 0}, reverse=True)
    if not right:
        return []
    tf = cfg.plant.n_axes == 1
    if np.min(np.linalg.eigvals(np.linalg.solve(cfg.plant.mass, cfg.plant.stiffness)).real) < 0:
        why = ("a negative stiffness: plant.transfer_function.denominator[2] < 0" if tf
               else "a negative stiffness: plant.stiffness is not positive semidefinite")
    else:
        why = ("a negative damping: plant.transfer_function.denominator[1] < 0" if tf
               else "a negative damping in plant.damping")
    return [f"the plant is open-loop UNSTABLE, a pole at s = +{right[0]:.4g} 1/s ({why}): "
            f"only the closed loop holds the proof mass; while the DAC saturates or the "
            f"controller is in reset it runs away"]


@dataclass(frozen=True)
class ByMode(Record):
    """A figure of the full-state loop and of the observer loop (``None``: unstable)."""

    full_state: float | None
    observer: float | None

    def of(self, mode: ObserverMode) -> float | None:
        """The figure of the loop a design of ``mode`` runs."""
        return self.full_state if mode is ObserverMode.FULL_STATE else self.observer


@dataclass(frozen=True)
class DelaySplit(Record):
    """The loop delay ``tau = (l - 1) T0 + eps`` (DESIGN.md, case 1: ``eps = 0``)."""

    seconds: float
    samples_l: int
    eps_s: float
    case: int


@dataclass(frozen=True, eq=False)
class DesignSummary(Record):
    """Everything ``fbagen design --json`` reports, against the ZOH truth plant.

    Attributes
    ----------
    spectral_radius, stable, step
        The design's own loop (observer, or full state in the paper's idealisation).
    spectral_radius_by_mode, bandwidth_hz : ByMode
        Both loops; a bandwidth is ``None`` when its loop is unstable.
    delay_margin_samples, plant_margin_pct
        The margins around nominal; ``None`` when the nominal loop is unstable.
    warnings : tuple of str
        What makes the design unstable or degraded, one sentence each.
    """

    name: str
    units: Units
    hold: Hold
    observer_mode: ObserverMode
    delay: DelaySplit
    state_labels: tuple[str, ...]
    gain: np.ndarray
    observer_gain: np.ndarray | None
    observer_state_labels: tuple[str, ...]
    observer_gain_used_for_observer_figures: np.ndarray
    spectral_radius: float
    spectral_radius_by_mode: ByMode
    stable: bool
    bandwidth_hz: ByMode
    bandwidth_level_db: float
    bandwidth_f_hat_hz: float | None
    controller_max_pole_magnitude: float
    max_displacement_step: float | None
    step: StepMetrics | None
    delay_robustness: tuple[DelayCase, ...]
    delay_margin_samples: Margin | None
    plant_margin_pct: dict[PlantParameter, Margin] | None
    warnings: tuple[str, ...]


def _warnings(cfg: DesignConfig, design: ControllerDesign, rho: ByMode,
              robust: tuple[DelayCase, ...], step: StepMetrics | None) -> tuple[str, ...]:
    """What makes the design unstable or degraded, one sentence each."""
    warnings = _plant_warnings(cfg)
    for k, r in dataclasses.asdict(rho).items():
        if r >= 1:
            warnings.append(f"the {k} loop is UNSTABLE against the ZOH truth plant "
                            f"(spectral radius {r:.6f})")
        elif r > 0.99:
            warnings.append(f"the {k} loop is barely stable against the ZOH truth plant "
                            f"(spectral radius {r:.6f})")
    if cfg.hold is Hold.RAMP and design.mode is not ObserverMode.FULL_STATE:
        warnings.append('hold = "ramp" assumes U ramps between samples; the DAC holds it '
                        "(ZOH), so the observer's model does not match the hardware")
    unstable = [r.offset_samples for r in robust
                if abs(r.offset_samples) <= 1 and r.offset_samples != 0 and not r.stable]
    if unstable:
        warnings.append("the loop is UNSTABLE if the true delay is off the design delay by "
                        + ", ".join(f"{o:+g}" for o in unstable) + " sample(s): "
                        "plant.delay_s must match the hardware to a fraction of a sample")
    if step is not None and step.max_u > cfg.dac.full_scale:
        warnings.append(f"a {step.amplitude:g} {cfg.plant.input_unit} step needs U up to "
                        f"{step.max_u:.3g}, beyond dac.full_scale = {cfg.dac.full_scale:g}: "
                        "the DAC saturates")
    return tuple(warnings)


def design_summary(cfg: DesignConfig, design: ControllerDesign,
                   made: DesignLoops | None = None) -> DesignSummary:
    """Everything ``fbagen design --json`` reports (:class:`DesignSummary`).

    Every loop figure is against the ZOH truth plant (the real DAC), with the
    quantisers off; ``warnings`` says when a design is unstable or degraded.
    ``made``: the design's loops, when the caller has made them.
    """
    obs = observer_variant(cfg, design)
    lvl = cfg.analysis.bandwidth_level_db
    if made is None:
        fs, ob = (make_loop(cfg, full_state_variant(design), quantized=False),
                  make_loop(cfg, obs, quantized=False))
    else:
        fs, ob = made.full_state, made.observer
    rho = ByMode(spectral_radius(fs), spectral_radius(ob))
    bw = ByMode(bandwidth_hz(fs, level_db=lvl) if rho.full_state < 1 else None,
                bandwidth_hz(ob, level_db=lvl) if rho.observer < 1 else None)
    own, rho_own = (fs, rho.full_state) if design.mode is ObserverMode.FULL_STATE else \
        (ob, rho.observer)
    step = step_metrics(own, cfg.analysis.step_amplitude) if rho_own < 1 else None
    robust = delay_robustness(
        lambda tau: dataclasses.replace(own, truth=own.truth.with_delay(tau)),
        cfg.delay_s, cfg.t0, cfg.analysis.delay_mismatch_samples)
    stable = rho_own < 1
    labels = tuple(design.model.state_labels())
    d = design.model.model.delay
    return DesignSummary(
        name=cfg.name,
        units=Units(cfg.plant.input_unit, cfg.plant.displacement_unit),
        hold=cfg.hold, observer_mode=design.mode,
        delay=DelaySplit(d.tau, d.samples, d.eps, 1 if d.is_integer else 2),
        state_labels=labels, gain=design.gain, observer_gain=design.observer_gain,
        observer_state_labels=labels[:obs.observer_gain.shape[0]],
        observer_gain_used_for_observer_figures=obs.observer_gain,
        spectral_radius=rho_own, spectral_radius_by_mode=rho, stable=bool(stable),
        bandwidth_hz=bw, bandwidth_level_db=lvl,
        bandwidth_f_hat_hz=bandwidth_hz(ob, "F_hat", lvl) if rho.observer < 1 else None,
        controller_max_pole_magnitude=float(np.max(np.abs(controller_poles(obs)))),
        max_displacement_step=None if step is None else step.max_displacement,
        step=step, delay_robustness=robust,
        delay_margin_samples=delay_margin(cfg, design, base=own) if stable else None,
        plant_margin_pct=plant_margins(cfg, design, base=own) if stable else None,
        warnings=_warnings(cfg, design, rho, robust, step))
