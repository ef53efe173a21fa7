"""The paper's Figs. 3-6, recomputed for a design."""

from __future__ import annotations

from pathlib import Path

from ..config import DesignConfig
from ..design.analysis import bode_grid, frequency_response
from ..design.controller import ControllerDesign
from ..design.error import aligned_reading
from ..design.paper import PAPER_SINES, PAPER_SQUARES, paper_sine, paper_square
from ..design.summary import full_state_variant, observer_variant
from ..design.synthesis import make_loop
from ..design.run import run_scenario
from ..progress import Progress, stage, steps
from .names import ERROR_DEF
from .plots import bode_plot, displacement_plot, overlay_plot

__all__ = ["paper_figures", "PAPER_SQUARES", "PAPER_SINES"]


def paper_figures(cfg: DesignConfig, design: ControllerDesign, out: Path,
                  progress: Progress | None = None) -> list[Path]:
    """Write ``fig3_bode.png`` .. ``fig6_sines.png`` into ``out``; return the paths.

    ``progress`` (:mod:`fbagen.progress`) hears of the observer variant's design and
    counts the scenario runs.
    """
    out.mkdir(parents=True, exist_ok=True)
    ell, unit, xunit = design.delay_samples, cfg.plant.input_unit, cfg.plant.displacement_unit
    freq = bode_grid(cfg.rate_hz, 600)
    curves = {}
    with stage(progress, "observer variant"):     # a Kalman design for a full-state file
        observer = observer_variant(cfg, design)
    for label, d in steps(progress, "frequency responses (full state, observer)",
                          (("full state", full_state_variant(design)), ("observer", observer))):
        fr = frequency_response(make_loop(cfg, d, quantized=False), freq).response
        curves[f"e/F, {label}"] = fr["mu1"][:, 0]
        if label == "observer":
            curves["(F − F̂)/F, observer"] = 1 - fr["F_hat"][:, 0]
    paths = [out / "fig3_bode.png"]
    bode_plot(freq, curves, paths[0], cfg.analysis.bandwidth_level_db,
              f"Measurement error e/F, {ERROR_DEF} (Fig. 3; the paper's μ1/F)")

    squares = [run_scenario(cfg, design, paper_square(a, unit))
               for a in steps(progress, "square-wave runs (Figs. 4, 5)", PAPER_SQUARES)]
    panels = [(r.scenario.name, r.result.t, r.result.f[:, 0],
               aligned_reading(r.result.u[:, 0], ell)) for r in squares]
    paths.append(out / "fig4_squares.png")
    overlay_plot(panels, paths[-1], unit, ell)
    paths.append(out / "fig5_displacement.png")
    displacement_plot([(r.scenario.name, r.result.t, r.result.x[:, 0]) for r in squares],
                      paths[-1], xunit, "Displacement for rectangular inputs (Fig. 5)")

    sines = [run_scenario(cfg, design, paper_sine(f))
             for f in steps(progress, "sine runs (Fig. 6)", PAPER_SINES)]
    panels = [(r.scenario.name, r.result.t, r.result.f[:, 0],
               aligned_reading(r.result.u[:, 0], ell)) for r in sines]
    paths.append(out / "fig6_sines.png")
    overlay_plot(panels, paths[-1], unit, ell)
    paths.append(out / "fig6d_displacement.png")
    displacement_plot([(r.scenario.name, r.result.t, r.result.x[:, 0]) for r in sines],
                      paths[-1], xunit, "Displacement for 1 g sines (Fig. 6d)")
    return paths
