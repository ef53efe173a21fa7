"""Benchmark: the whole pipeline in Verilator at its pins (C++ BFMs, per-cycle plant).

* Build time of the top-level harness: the first build (an empty cache
  folder) and a cached lookup.
* Closed-loop throughput (samples/s and clock cycles/s): the hardware example,
  a 2.5 g square lengthened to ``--samples``, 1000 cycles per sample, every
  cycle through the AD4003/AD5791/UART models and the per-cycle truth plant.
  Two figures per run: the harness's own cycle loop, and the whole
  ``cosimulate_top`` call (Verilog lookup, input file, process, trace, the
  bit-true model and the comparison).

    python bench/bench_verilator_top.py [--repeat 5] [--samples 100000]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

from timing import fmt, median_time  # bench/timing.py

from fbagen.config import load_config
from fbagen.cosim.env import ClosedLoop
from fbagen.cosim.front import Backend, cosimulate_top, scenario_inputs
from fbagen.cosim.backends.verilator import VerilatorBackend
from fbagen.cosim.backends.verilator_top import build_top as build_harness_top
from fbagen.design.synthesis import design_controller
from fbagen.fixed.pipeline import fixed_design
from fbagen.hdl.hardware import build_top

HARDWARE = Path(__file__).resolve().parents[1] / "examples" / "hardware.toml"
COMMAND = "python bench/bench_verilator_top.py"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed runs (median), >= 5")
    ap.add_argument("--samples", type=int, default=100_000, help="throughput samples")
    ap.add_argument("--baseline-samples", type=int, default=10,
                    help="samples of the Amaranth baseline (about 5 samples/s)")
    args = ap.parse_args()
    repeat = max(5, args.repeat)
    load0 = os.getloadavg()[0]
    cfg = load_config(HARDWARE)
    fd, _ = fixed_design(cfg, design_controller(cfg))
    sc = dataclasses.replace(cfg.scenario("square_2g5"), duration_s=args.samples * cfg.t0)
    top, budget = build_top(cfg, fd)
    clk = cfg.hdl.clock_hz
    print(f"# {platform.python_version()}, {os.cpu_count()} cores, load {load0:.1f}; "
          f"{args.samples} samples of {sc.name} ({top.period} cycles each), {repeat} runs "
          f"(median)\n")

    with tempfile.TemporaryDirectory(prefix="fbagen-bench-top-cache-") as d:
        first = build_harness_top(top, clk, cache=Path(d))
        again = build_harness_top(top, clk, cache=Path(d))
    assert not first.cached and again.cached

    backend = VerilatorBackend()
    f0, f1, v = scenario_inputs(cfg, sc, None)
    runs = []

    def run():
        env = ClosedLoop.for_hardware(cfg, budget.total_delay_s, f0, f1, v)
        backend.run_top(top, env, clk)
        runs.append(backend.last)

    t_run = median_time(run, repeat)
    sim = statistics.median(r.sim_s for r in runs)
    cyc = runs[-1].cycles
    n = args.samples
    t0 = time.perf_counter()
    res = cosimulate_top(cfg, fd, sc, backend=Backend.VERILATOR, top=top)
    t_cosim = time.perf_counter() - t0
    assert res.comparison.mismatches == 0, str(res.comparison.first)
    assert res.summary()["uart_mismatches"] == 0

    # Baseline: the same top level at its pins in Amaranth's simulator (the embedded default).
    nb = args.baseline_samples
    bsc = dataclasses.replace(sc, duration_s=nb * cfg.t0)
    t_base = median_time(lambda: cosimulate_top(cfg, fd, bsc, backend=Backend.AMARANTH),
                         max(3, repeat // 2))
    base = nb / t_base
    print("| command | what | median | samples/s | cycles/s | ratio vs baseline |")
    print("|---|---|---|---|---|---|")
    print(f"| `{COMMAND}` | Amaranth simulator, top level at the pins, {nb} samples, bit-exact "
          f"(baseline) | {fmt(t_base)} | {base:,.1f} | {base * top.period / 1e3:.1f} k | 1.0 |")
    print(f"| `{COMMAND}` | Verilator top level, harness cycle loop (DUT + BFMs + plant) | "
          f"{fmt(sim)} | {n / sim:,.0f} | {cyc / sim / 1e6:.2f} M | {n / sim / base:,.0f} |")
    print(f"| `{COMMAND}` | `VerilatorBackend.run_top` (files, process, trace) | {fmt(t_run)} | "
          f"{n / t_run:,.0f} | {cyc / t_run / 1e6:.2f} M | {n / t_run / base:,.0f} |")
    print(f"| `{COMMAND}` | `cosimulate_top`, 0 mismatches, 0 UART mismatches (bit-true model "
          f"included) | {fmt(t_cosim)} | {n / t_cosim:,.0f} | {cyc / t_cosim / 1e6:.2f} M | "
          f"{n / t_cosim / base:,.0f} |")
    print("\n| harness | first build | cached lookup |")
    print("|---|---|---|")
    print(f"| top level, {top.core.architecture.value} core | {fmt(first.build_s)} | "
          f"{fmt(again.build_s)} |")
    print(f"\nload average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
