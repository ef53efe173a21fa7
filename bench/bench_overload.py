"""Benchmark: ``fbagen overload``'s grid on examples/hardware.toml, batch engine against the interpreter.

Runs the default grid (:func:`fbagen.fixed.overload.default_grid`) twice in one
process: with ``Engine.AUTO`` (the batch engine: what ``fbagen overload`` runs)
and with ``Engine.INTERPRETER`` (one ``run_fixed_loop`` per case), prints the wall
time, samples/s and CPU of each, checks that the two tables' rows are equal, and prints
the batch table.

    python bench/bench_overload.py [--no-interpreter] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from fbagen.config import load_config
from fbagen.fixed.loops import Engine
from fbagen.fixed.overload import overload_table
from fbagen.design.synthesis import design_controller
from fbagen.fixed.pipeline import fixed_design
from fbagen.model.truth import truth_plant
from fbagen.report.overload import overload_text

HARDWARE = Path(__file__).resolve().parents[1] / "examples" / "hardware.toml"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--no-interpreter", action="store_true")
    ap.add_argument("--json")
    a = ap.parse_args()
    cfg = load_config(HARDWARE)
    fd, _ = fixed_design(cfg, design_controller(cfg))
    print(f"supervisor enabled: {cfg.supervisor.enable}")
    engines = [("batch", Engine.AUTO)] + ([] if a.no_interpreter else
                                          [("interpreter", Engine.INTERPRETER)])
    tables = {}
    for name, eng in engines:
        c = time.process_time()
        table, _ = overload_table(cfg, fd, engine=eng)
        cpu = time.process_time() - c
        tables[name] = table
        print(f"{name}: {len(table.rows)} cases, {table.samples} samples, wall {table.wall_s:.1f} s, "
              f"{table.samples_per_s:.0f} samples/s, CPU {cpu:.1f} s "
              f"({table.samples / cpu:.0f} samples/s of CPU)", flush=True)
    if "interpreter" in tables:
        b, i = tables["batch"], tables["interpreter"]
        print(f"rows equal: {b.rows == i.rows}; wall ratio interpreter/batch "
              f"{i.wall_s / b.wall_s:.2f}")
    ell = truth_plant(cfg.plant, cfg.delay_s, cfg.t0).delay.samples
    print(overload_text(tables["batch"], unit=cfg.plant.input_unit,
                        x_unit=cfg.plant.displacement_unit, ell=ell))
    if a.json:
        Path(a.json).write_text(json.dumps(tables["batch"].as_json(), indent=1, default=str))


if __name__ == "__main__":
    main()
