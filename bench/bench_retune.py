"""Benchmark: the issue-14 acceptance run, a retune at the pins on every backend.

examples/runtime.toml (hdl.coefficients = "runtime") is retuned from
observer.mu_step_std = 0.1 to 0.01 (``fbagen.fixed.retune.retune``) at sample
``--at`` of a ``--samples``-sample run of the sine_200hz scenario, through the
UART command channel (the `fbagen send` bytes into uart_rx) and through
AXI4-Lite (the master model), on each backend asked for. Every run must be
bit-exact against the bit-true model with the set from sample ``--at``, with
the COMMIT_SAMPLE read back over the same bus equal to ``--at``. The table
gives the wall time of the simulator run and the samples per second.

The tests (tests/cosim/test_cosim_retune.py) run the Verilator ones at sample
1000; Icarus at 4 Mbaud needs 76-166 s of vvp for 1200 samples, so its test uses a
25 Mbaud line and sample 20, and this script runs the real one.

    python bench/bench_retune.py [--json] [--at 1000] [--samples 1200]
        [--runs verilator:uart,verilator:axi,icarus:uart,amaranth:axi]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from fbagen.config import load_config
from fbagen.cosim.front import Backend, cosimulate_top
from fbagen.cosim.retune import RetuneBus, RetuneRequest
from fbagen.design.synthesis import design_controller
from fbagen.fixed.pipeline import fixed_design
from fbagen.fixed.retune import hardware_values, retune

ROOT = Path(__file__).resolve().parents[1]
RUNTIME = ROOT / "examples" / "runtime.toml"
MU_LINE = "mu_step_std = 1.0e-1"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--at", type=int, default=1000)
    ap.add_argument("--samples", type=int, default=1200)
    ap.add_argument("--runs", default="verilator:uart,verilator:axi,icarus:uart")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    cfg = load_config(RUNTIME)
    fd, _ = fixed_design(cfg, design_controller(cfg))
    tuned = Path("/tmp") / "fbagen_bench_retune.toml"
    text = RUNTIME.read_text()
    assert text.count(MU_LINE) == 1
    tuned.write_text(text.replace(MU_LINE, "mu_step_std = 1.0e-2"))
    rt = retune(load_config(tuned), fd, hardware=hardware_values(cfg))
    sc = cfg.scenario("sine_200hz")
    rows = []
    for run in args.runs.split(","):
        backend, bus = run.split(":")
        t = time.perf_counter()
        res = cosimulate_top(cfg, fd, sc, samples=args.samples, backend=Backend(backend),
                             retune=RetuneRequest(rt.values, rt.set_id, args.at, RetuneBus(bus)))
        s = res.as_json()
        rows.append({"backend": backend, "bus": bus, "samples": s["samples"],
                     "bit_exact": s["bit_exact"], "commit_sample": s["commit_sample"],
                     "bus_errors": s["bus_errors"], "uart_mismatches": s["uart_mismatches"],
                     "uart_skipped": s.get("uart_skipped"), "sim_s": s["wall_s"],
                     "samples_per_s": s["samples_per_s"],
                     "total_s": time.perf_counter() - t})
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    print(f"retune mu_step_std 0.1 -> 0.01 at sample {args.at} of {args.samples} "
          f"(set id {rt.set_id:#010x}, {rt.changed} of {len(rt.values)} slots changed)\n")
    print("| backend | bus | bit-exact | COMMIT_SAMPLE | bus errors | telemetry frames skipped "
          "| simulator s | samples/s | total s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['backend']} | {r['bus']} | {r['bit_exact']} | {r['commit_sample']} | "
              f"{r['bus_errors']} | {r['uart_skipped']} | {r['sim_s']:.2f} | "
              f"{r['samples_per_s']:.0f} | {r['total_s']:.1f} |")


if __name__ == "__main__":
    main()
