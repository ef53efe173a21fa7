"""``fbagen overload``: the recovery table of the bit-true loop (:mod:`fbagen.cosim.overload`)."""

from __future__ import annotations

from pathlib import Path

from ..config import load_config
from ..cosim.front import Backend, get_backend
from ..cosim.overload import overload_table
from ..errors import ConfigError
from ..export.atomic import check_output_file
from ..fixed.overload import default_grid
from ..progress import ProgressPrinter, stage
from ..report.overload import overload_plot, overload_text
from .cached import designed, quantised, stage_cache
from .printing import emit

__all__ = ["cmd_overload"]


def cmd_overload(args) -> int:
    """Run the grid, print the table (or JSON), optionally write the PNG; exit 0."""
    if args.plot and not args.plot.lower().endswith(".png"):
        raise ConfigError(f"--plot must be a path ending in .png, not {args.plot!r}")
    if args.plot:
        check_output_file(args.plot, "overload: --plot")
    spot = None if args.cosim == "none" else Backend(args.cosim)
    if spot is not None:
        get_backend(spot)                 # refuse an unavailable backend before the grid
    cfg = load_config(args.config)
    p = ProgressPrinter("overload")
    cache = stage_cache(args)
    fd, _ = quantised(cfg, designed(cfg, p, cache), p, cache)
    cases = default_grid(cfg)
    grid = f"{len(cases)} cases (bit-true loop)"
    p(grid, 0, len(cases))
    table, _ = overload_table(cfg, fd, cases, progress=lambda i, n: p(grid, i, n), spot=spot,
                              spot_progress=p)
    out = table.as_json()
    if args.plot:
        with stage(p, f"plot {args.plot}"):
            overload_plot(table, Path(args.plot),
                          f"{cfg.name}: overload recovery (bit-true loop)")
        out["plot"] = args.plot
    if args.json:
        emit(out)
        return 0
    ell = fd.truth.delay.samples
    print(overload_text(table, unit=cfg.plant.input_unit, x_unit=cfg.plant.displacement_unit,
                        ell=ell))
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0
