"""Benchmark: the controller core in Verilator (generated C++ harness, C++ truth plant).

* Build time of the harness: the first build (an empty cache folder) and a
  cached lookup, per architecture.
* Core-level closed-loop throughput (samples/s): the hardware example, a 2.5 g
  square lengthened to ``--samples``, one sample every ``core.interval``
  cycles, the truth plant in C++. Three figures per run: the harness's own
  sample loop (core + plant + trace), the harness process (file I/O
  included), and the whole ``VerilatorBackend.run`` call (input file, process,
  reading the trace in Python). Baseline: the bit-true closed loop in Python
  on ``--check-samples`` samples (the model the core is checked against).
* A bit-exactness check per architecture: ``cosimulate(..., backend=VERILATOR)``
  on ``--check-samples`` samples, zero mismatches.

    python bench/bench_verilator.py [--repeat 5] [--samples 200000] [--check-samples 20000]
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
from fbagen.cosim.front import Backend, cosimulate, scenario_inputs
from fbagen.cosim.backends.verilator import VerilatorBackend
from fbagen.design.synthesis import design_controller
from fbagen.fixed.pipeline import fixed_design, run_fixed_scenario
from fbagen.hdl.pipeline import matched_hdl
from fbagen.hdl.hardware import build_core
from fbagen.config import Architecture

HARDWARE = Path(__file__).resolve().parents[1] / "examples" / "hardware.toml"
COMMAND = "python bench/bench_verilator.py"
ARCHS = [(Architecture.PARALLEL, 1), (Architecture.SERIAL, 1), (Architecture.SERIAL, 3)]


def label(arch: Architecture, lanes: int) -> str:
    return "parallel" if arch is Architecture.PARALLEL else \
        f"serial, {lanes} lane{'s' if lanes > 1 else ''}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed runs (median), >= 5")
    ap.add_argument("--samples", type=int, default=200_000, help="throughput samples")
    ap.add_argument("--check-samples", type=int, default=20_000, help="bit-exact check samples")
    args = ap.parse_args()
    repeat = max(5, args.repeat)
    load0 = os.getloadavg()[0]
    cfg = load_config(HARDWARE)
    fd, _ = fixed_design(cfg, design_controller(cfg))
    long_sc = dataclasses.replace(cfg.scenario("square_2g5"), duration_s=args.samples * cfg.t0)
    check_sc = dataclasses.replace(long_sc, duration_s=args.check_samples * cfg.t0)

    print(f"# {platform.python_version()}, {os.cpu_count()} cores, load {load0:.1f}; "
          f"{args.samples} samples of {long_sc.name} (throughput), {args.check_samples} "
          f"(check), {repeat} runs (median)\n")
    t_bt = median_time(lambda: run_fixed_scenario(cfg, fd, check_sc, record_states=False),
                       repeat)
    print("| command | what | median | samples/s | ratio vs baseline |")
    print("|---|---|---|---|---|")
    print(f"| `{COMMAND}` | bit-true closed loop, Python (baseline) | {fmt(t_bt)} | "
          f"{args.check_samples / t_bt:,.0f} | 1.0 |")
    builds = []
    for arch, lanes in ARCHS:
        c = dataclasses.replace(cfg, hdl=matched_hdl(cfg, fd.datapath, architecture=arch,
                                                     lanes=lanes))
        core, budget = build_core(c, fd)
        with tempfile.TemporaryDirectory(prefix="fbagen-bench-cache-") as d:
            fresh = VerilatorBackend(cache=Path(d))
            first = fresh.build(core, core.interval)
            again = fresh.build(core, core.interval)
        assert not first.cached and again.cached
        builds.append((arch, lanes, first.build_s, again.build_s))
        backend = VerilatorBackend()
        f0, f1, v = scenario_inputs(c, long_sc, None)
        runs = []

        def run():
            env = ClosedLoop.for_hardware(c, budget.total_delay_s, f0, f1, v)
            backend.run(core, env, core.interval, c.hdl.clock_hz)
            runs.append(backend.last)

        t = median_time(run, repeat)
        sim = statistics.median(r.sim_s for r in runs)
        proc = statistics.median(r.wall_s for r in runs)
        n = args.samples
        what = f"Verilator, {label(arch, lanes)}, period {core.interval} cycles"
        print(f"| `{COMMAND}` | {what}: harness loop | {fmt(sim)} | {n / sim:,.0f} "
              f"({n * core.interval / sim / 1e6:.1f} M cycles/s) | "
              f"{(n / sim) / (args.check_samples / t_bt):.0f} (faster) |")
        print(f"| `{COMMAND}` | {what}: harness process | {fmt(proc)} | {n / proc:,.0f} | "
              f"{(n / proc) / (args.check_samples / t_bt):.0f} (faster) |")
        print(f"| `{COMMAND}` | {what}: `VerilatorBackend.run` | {fmt(t)} | {n / t:,.0f} | "
              f"{(n / t) / (args.check_samples / t_bt):.0f} (faster) |")
        t0 = time.perf_counter()
        res = cosimulate(c, fd, check_sc, backend=Backend.VERILATOR, core=core)
        t_check = time.perf_counter() - t0
        assert res.bit_exact, str(res.comparison.first)
        print(f"| `{COMMAND}` | `cosimulate` bit-exact check, {label(arch, lanes)}, "
              f"{res.comparison.samples} samples, 0 mismatches (bit-true model included) | "
              f"{fmt(t_check)} | {res.comparison.samples / t_check:,.0f} | "
              f"{(res.comparison.samples / t_check) / (args.check_samples / t_bt):.1f} |")

    print("\n| core | first build | cached lookup |")
    print("|---|---|---|")
    for arch, lanes, b1, b2 in builds:
        print(f"| {label(arch, lanes)} | {fmt(b1)} | {fmt(b2)} |")
    print(f"\nload average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
