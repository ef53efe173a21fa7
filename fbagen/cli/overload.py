"""``fbagen overload``: the recovery table of the bit-true loop (:mod:`fbagen.cosim.overload`)."""

from __future__ import annotations

import sys
from pathlib import Path

from ..config import load_config
from ..cosim.front import Backend, get_backend
from ..cosim.overload import default_grid, overload_table
from ..design.synthesis import design_controller
from ..errors import ConfigError
from ..fixed.pipeline import fixed_design
from ..model.truth import truth_plant
from ..report.overload import overload_plot, overload_text
from .printing import emit

__all__ = ["cmd_overload"]


def cmd_overload(args) -> int:
    """Run the grid, print the table (or JSON), optionally write the PNG; exit 0."""
    if args.plot and not args.plot.lower().endswith(".png"):
        raise ConfigError(f"--plot must be a path ending in .png, not {args.plot!r}")
    spot = None if args.cosim == "none" else Backend(args.cosim)
    if spot is not None:
        get_backend(spot)                 # refuse an unavailable backend before the grid
    cfg = load_config(args.config)
    fd, _ = fixed_design(cfg, design_controller(cfg))
    cases = default_grid(cfg)

    def progress(i: int, n: int) -> None:
        print(f"fbagen: overload: {i}/{n} cases run", file=sys.stderr)

    def spot_progress(chosen) -> None:
        print(f"fbagen: overload: co-simulating {len(chosen)} rows on {spot.value}",
              file=sys.stderr)

    table, _ = overload_table(cfg, fd, cases, progress=progress, spot=spot,
                              spot_progress=spot_progress)
    out = table.summary()
    if args.plot:
        overload_plot(table, Path(args.plot), f"{cfg.name}: overload recovery (bit-true loop)")
        out["plot"] = args.plot
    if args.json:
        emit(out)
        return 0
    ell = truth_plant(cfg.plant, cfg.delay_s, cfg.t0).delay.samples
    print(overload_text(table, unit=cfg.plant.input_unit, x_unit=cfg.plant.displacement_unit,
                        ell=ell))
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0
