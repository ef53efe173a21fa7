"""The figures of a float design, as one JSON-serialisable dictionary."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..config import DesignConfig, ObserverConfig
from ..model import Hold
from .analysis import (bandwidth_hz, controller_poles, delay_robustness, spectral_radius,
                       step_metrics)
from .controller import ControllerDesign
from .margins import delay_margin, plant_margins
from .observer import ObserverMode
from .synthesis import DesignLoops, design_controller, make_loop

__all__ = ["design_summary", "observer_variant", "full_state_variant"]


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


def design_summary(cfg: DesignConfig, design: ControllerDesign,
                   made: DesignLoops | None = None) -> dict:
    """Everything ``fbagen design --json`` reports.

    Every loop figure is against the ZOH truth plant (the real DAC), with the
    quantisers off; ``warnings`` says when a design is unstable or degraded.
    ``made``: the design's loops, when the caller has made them.
    """
    obs = observer_variant(cfg, design)
    lvl = cfg.analysis.bandwidth_level_db
    loops = ({"full_state": make_loop(cfg, full_state_variant(design), quantized=False),
              "observer": make_loop(cfg, obs, quantized=False)} if made is None else
             {"full_state": made.full_state, "observer": made.observer})
    rho = {k: spectral_radius(v) for k, v in loops.items()}
    bw = {k: (bandwidth_hz(v, level_db=lvl) if rho[k] < 1 else None) for k, v in loops.items()}
    bw_fhat = bandwidth_hz(loops["observer"], "F_hat", lvl) if rho["observer"] < 1 else None
    own = "observer" if design.mode is not ObserverMode.FULL_STATE else "full_state"
    warnings = _plant_warnings(cfg)
    for k, r in rho.items():
        if r >= 1:
            warnings.append(f"the {k} loop is UNSTABLE against the ZOH truth plant "
                            f"(spectral radius {r:.6f})")
        elif r > 0.99:
            warnings.append(f"the {k} loop is barely stable against the ZOH truth plant "
                            f"(spectral radius {r:.6f})")
    if cfg.hold is Hold.RAMP and design.mode is not ObserverMode.FULL_STATE:
        warnings.append('hold = "ramp" assumes U ramps between samples; the DAC holds it '
                        "(ZOH), so the observer's model does not match the hardware")
    step = step_metrics(loops[own], cfg.analysis.step_amplitude) if rho[own] < 1 else None
    robust = delay_robustness(
        lambda tau: dataclasses.replace(loops[own], truth=loops[own].truth.with_delay(tau)),
        cfg.delay_s, cfg.t0, cfg.analysis.delay_mismatch_samples)
    unstable = [r["offset_samples"] for r in robust
                if abs(r["offset_samples"]) <= 1 and r["offset_samples"] != 0 and not r["stable"]]
    if unstable:
        warnings.append("the loop is UNSTABLE if the true delay is off the design delay by "
                        + ", ".join(f"{o:+g}" for o in unstable) + " sample(s): "
                        "plant.delay_s must match the hardware to a fraction of a sample")
    if step is not None and step.max_u > cfg.dac.full_scale:
        warnings.append(f"a {step.amplitude:g} {cfg.plant.input_unit} step needs U up to "
                        f"{step.max_u:.3g}, beyond dac.full_scale = {cfg.dac.full_scale:g}: "
                        "the DAC saturates")
    # The margins around nominal (none when the nominal loop is unstable).
    dmargin = delay_margin(cfg, design, base=loops[own]).as_dict() if rho[own] < 1 else None
    pmargin = ({p.value: m.as_dict() for p, m in plant_margins(cfg, design,
                                                               base=loops[own]).items()}
               if rho[own] < 1 else None)
    labels = design.model.state_labels()
    d = design.model.model.delay
    return {
        "name": cfg.name,
        "units": {"input": cfg.plant.input_unit, "displacement": cfg.plant.displacement_unit},
        "hold": cfg.hold.value,
        "observer_mode": design.mode.value,
        "delay": {"seconds": d.tau, "samples_l": d.samples, "eps_s": d.eps,
                  "case": 1 if d.is_integer else 2},
        "state_labels": labels,
        "gain": design.gain.tolist(),
        "observer_gain": None if design.observer_gain is None else design.observer_gain.tolist(),
        "observer_state_labels": labels[:obs.observer_gain.shape[0]],
        "observer_gain_used_for_observer_figures": obs.observer_gain.tolist(),
        "spectral_radius": rho[own],
        "spectral_radius_by_mode": rho,
        "stable": rho[own] < 1,
        "bandwidth_hz": bw,
        "bandwidth_level_db": lvl,
        "bandwidth_f_hat_hz": bw_fhat,
        "controller_max_pole_magnitude": float(np.max(np.abs(controller_poles(obs)))),
        "max_displacement_step": None if step is None else step.max_displacement,
        "step": None if step is None else dataclasses.asdict(step),
        "delay_robustness": robust,
        "delay_margin_samples": dmargin,
        "plant_margin_pct": pmargin,
        "warnings": warnings,
    }
