"""Benchmark: the bit-true controller in closed loop, and the word-length search.

* Bit-true closed-loop throughput (samples/s) on the hardware example, a
  2.5 g square, against the float EVENT engine on the same loop and stimulus
  (the same-run baseline; both are sample-by-sample Python loops).
* Word-length search (``fixed_design``: realisation, noise budget, range proof,
  coefficient width, one-step budget run) against the float design synthesis
  (``design_controller``) of the same file.

    python bench/bench_fixed.py [--repeat 5] [--samples 20000]
"""

from __future__ import annotations

import argparse
import os
import platform
from pathlib import Path

from timing import median_time  # bench/timing.py

from fbagen.config import load_config
from fbagen.design.synthesis import design_controller, make_loop
from fbagen.fixed.pipeline import fixed_design
from fbagen.fixed.loop import run_fixed_loop
from fbagen.design.closed_loop import Engine, simulate
from fbagen.design.stimuli import stimulus
from fbagen.model.truth import truth_plant

HARDWARE = Path(__file__).resolve().parents[1] / "examples" / "hardware.toml"
COMMAND = "python bench/bench_fixed.py"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed runs (median), >= 5")
    ap.add_argument("--samples", type=int, default=20000, help="closed-loop samples")
    args = ap.parse_args()
    repeat = max(5, args.repeat)
    load0 = os.getloadavg()[0]
    cfg = load_config(HARDWARE)
    design = design_controller(cfg)
    fd, _ = fixed_design(cfg, design)
    f0, f1 = stimulus(cfg.scenario("square_2g5"), cfg.t0)
    f0, f1 = f0[:args.samples], f1[:args.samples]
    n = f0.shape[0]
    loop = make_loop(cfg, design, quantized=True)
    truth = truth_plant(cfg.plant, cfg.delay_s, cfg.t0)
    t_float = median_time(lambda: simulate(loop, f0, f1, engine=Engine.EVENT), repeat)
    t_bt = median_time(lambda: run_fixed_loop(fd.datapath, truth, cfg.adc.lsb, cfg.adc.bits,
                                              cfg.dac.lsb, f0, f1, record_states=False), repeat)
    t_des = median_time(lambda: design_controller(cfg), repeat)
    t_wl = median_time(lambda: fixed_design(cfg, design), repeat)
    print(f"machine: {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"load {load0:.1f}, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', '-')}")
    print("| command | what | median | samples/s | ratio vs baseline |")
    print("|---|---|---|---|---|")
    print(f"| `{COMMAND}` | float EVENT loop, {n} samples (baseline) | {t_float:.2f} s | "
          f"{n / t_float:,.0f} | 1.0 |")
    print(f"| `{COMMAND}` | bit-true closed loop, {n} samples | {t_bt:.2f} s | "
          f"{n / t_bt:,.0f} | {t_float / t_bt:.2f} |")
    print(f"| `{COMMAND}` | float design synthesis (baseline) | {t_des:.2f} s | - | 1.0 |")
    print(f"| `{COMMAND}` | word-length search + proof (`fixed_design`) | {t_wl:.2f} s | - | "
          f"{t_wl / t_des:.2f} |")


if __name__ == "__main__":
    main()
