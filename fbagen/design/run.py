"""Run a design-file scenario through the closed loop."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import DesignConfig, Scenario
from .stimuli import adc_noise, stimulus
from .closed_loop import Engine, Loop, SimResult, simulate
from .controller import ControllerDesign
from .synthesis import make_loop

__all__ = ["ScenarioRun", "run_scenario", "scenario_summary"]


@dataclass(frozen=True, eq=False)
class ScenarioRun:
    """A scenario, the loop it ran in, and the result."""

    scenario: Scenario
    loop: Loop
    result: SimResult
    quantized: bool


def run_scenario(cfg: DesignConfig, design: ControllerDesign, sc: Scenario, *,
                 quantized: bool = True, engine: Engine = Engine.AUTO,
                 loop: Loop | None = None) -> ScenarioRun:
    """Simulate one scenario against the ZOH truth plant.

    ``loop``: ``make_loop(cfg, design, quantized=quantized)``, when the caller has made it.
    """
    loop = make_loop(cfg, design, quantized=quantized) if loop is None else loop
    f0, f1 = stimulus(sc, cfg.t0, cfg.plant.n_axes, cfg.base_dir)
    v = adc_noise(sc, f0.shape[0], cfg.plant.n_axes, loop.adc.noise_rms)
    return ScenarioRun(sc, loop, simulate(loop, f0, f1, v, engine), quantized)


def scenario_summary(cfg: DesignConfig, run: ScenarioRun) -> dict:
    """The figures of a run, JSON-serialisable, in the plant's units."""
    r, ell = run.result, run.result.delay_samples
    err = r.mu1[ell:, 0]          # F(k) - U(k - l), once the pipeline is full
    lsb, top = cfg.dac.lsb, 2 ** (cfg.dac.bits - 1)
    sat = int(np.sum((r.u >= (top - 1) * lsb * (1 - 1e-12)) | (r.u <= -top * lsb * (1 - 1e-12))))
    return {
        "scenario": run.scenario.name,
        "kind": run.scenario.kind,
        "samples": int(r.t.size),
        "engine": r.engine.value,
        "adc_quantized": run.loop.adc.quantize,
        "dac_quantized": run.loop.dac.quantize,
        "units": {"input": cfg.plant.input_unit, "displacement": cfg.plant.displacement_unit},
        "max_displacement": float(np.max(np.abs(r.x))),
        "max_u": float(np.max(np.abs(r.u))),
        "rms_error": float(np.sqrt(np.mean(err ** 2))) if err.size else 0.0,
        "max_error": float(np.max(np.abs(err))) if err.size else 0.0,
        "dac_saturated_samples": sat,
    }
