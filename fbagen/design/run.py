"""Run a design-file scenario through the closed loop."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import DesignConfig, Scenario
from ..records import Record
from .stimuli import adc_noise, stimulus
from .closed_loop import Engine, Loop, SimResult, simulate
from .controller import ControllerDesign
from .synthesis import make_loop

__all__ = ["ScenarioRun", "run_scenario", "ScenarioSummary", "Units",
           "scenario_summary"]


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


@dataclass(frozen=True)
class Units(Record):
    """The plant's units: of the input (acceleration) and of the displacement."""

    input: str
    displacement: str


@dataclass(frozen=True)
class ScenarioSummary(Record):
    """The figures of a run (``fbagen simulate --json``), in the plant's units.

    The errors are ``e(k) = F(k) - U(k - l)`` once the pipeline is full.
    """

    scenario: str
    kind: str
    samples: int
    engine: Engine
    adc_quantized: bool
    dac_quantized: bool
    units: Units
    max_displacement: float
    max_u: float
    rms_error: float
    max_error: float
    dac_saturated_samples: int


def scenario_summary(cfg: DesignConfig, run: ScenarioRun) -> ScenarioSummary:
    """The figures of a run (:class:`ScenarioSummary`)."""
    r, ell = run.result, run.result.delay_samples
    err = r.mu1[ell:, 0]          # F(k) - U(k - l), once the pipeline is full
    lsb, top = cfg.dac.lsb, 2 ** (cfg.dac.bits - 1)
    sat = int(np.sum((r.u >= (top - 1) * lsb * (1 - 1e-12)) | (r.u <= -top * lsb * (1 - 1e-12))))
    return ScenarioSummary(
        scenario=run.scenario.name, kind=run.scenario.kind, samples=int(r.t.size),
        engine=r.engine, adc_quantized=bool(run.loop.adc.quantize),
        dac_quantized=bool(run.loop.dac.quantize),
        units=Units(cfg.plant.input_unit, cfg.plant.displacement_unit),
        max_displacement=float(np.max(np.abs(r.x))), max_u=float(np.max(np.abs(r.u))),
        rms_error=float(np.sqrt(np.mean(err ** 2))) if err.size else 0.0,
        max_error=float(np.max(np.abs(err))) if err.size else 0.0,
        dac_saturated_samples=sat)
