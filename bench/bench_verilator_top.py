"""Benchmark: the whole pipeline in Verilator at its pins, before and after issue 28's gating.

Both sides run in this one invocation, for the constant-coefficient top
(``examples/hardware.toml``) and the runtime one (``examples/runtime.toml``):
"before" is the fbagen package of a git revision (default ``6dd2aef``, main before
the gating: every edge of the whole DUT evaluated), extracted with ``git archive``
and run in a subprocess; "after" is this working tree. Each side builds (or finds
in the cache) its top-level harness and writes the input of the closed loop (the
2.5 g square lengthened to ``--samples``, 1000 cycles a sample, every cycle through
the AD4003/AD5791/UART models and the per-cycle truth plant). The two executables
then run the same input file alternately, ``--repeat`` times each (median; the
machine is shared, and alternating keeps a load change from favouring one side),
and every run's trace and UART bytes must equal the first "before" run's, byte for
byte (the loop's timing apart).

Rows: the harness's own cycle loop (its ``sim_s``) and the process (files
included) for both sides; on the "after" side also ``VerilatorBackend.run_top``
and the whole ``cosimulate_top`` (Verilog lookup, input file, process, trace, the
bit-true model and the comparison, 0 mismatches asserted). Then the harness builds.

    python bench/bench_verilator_top.py [--repeat 5] [--samples 100000] [--before 6dd2aef]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from revision import extract  # bench/revision.py
from timing import fmt, median_time  # bench/timing.py

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = {"constant": ROOT / "examples" / "hardware.toml",
            "runtime": ROOT / "examples" / "runtime.toml"}
COMMAND = "python bench/bench_verilator_top.py"
SCENARIO = "square_2g5"

#: Runs inside each side's interpreter (``PYTHONPATH`` = that side's package): the
#: harness (built or cached) and the closed loop's input file.
PROBE = r"""
import dataclasses, json, sys
from pathlib import Path
from fbagen.config import load_config
from fbagen.cosim.env import ClosedLoop
from fbagen.cosim.front import scenario_inputs
from fbagen.cosim.backends.verilator_top import analog_cycles, build_top, write_cycle_plant_file
from fbagen.design.synthesis import design_controller
from fbagen.fixed.pipeline import fixed_design
from fbagen.hdl.hardware import build_top as hardware_top
cfg = load_config(sys.argv[1])
n, out = int(sys.argv[2]), Path(sys.argv[3])
fd, _ = fixed_design(cfg, design_controller(cfg))
top, budget = hardware_top(cfg, fd)
clk = cfg.hdl.clock_hz
build = build_top(top, clk)
sc = dataclasses.replace(cfg.scenario(sys.argv[4]), duration_s=n * cfg.t0)
f0, f1, v = scenario_inputs(cfg, sc, None)
env = ClosedLoop.for_hardware(cfg, budget.total_delay_s, f0, f1, v)
analog, _ = analog_cycles(env, top.latency, clk)
write_cycle_plant_file(out, env, period=top.period, analog=analog, clock_hz=clk)
print("JSON" + json.dumps({"exe": str(build.executable), "cached": build.cached,
                           "build_s": build.build_s, "first_build_s": build.first_build_s,
                           "period": top.period, "arch": top.core.architecture.value}))
"""


def probe(tree: Path, config: Path, samples: int, out: Path) -> dict:
    """Build (or look up) the harness of ``config`` with the package under ``tree``."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    p = subprocess.run([sys.executable, "-c", PROBE, str(config), str(samples), str(out),
                        SCENARIO], cwd=tree, env=env, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"probe failed under {tree}: {p.stderr[-3000:]}")
    return json.loads(next(ln for ln in p.stdout.splitlines() if ln.startswith("JSON"))[4:])


def run_exe(exe: str, inp: Path, trace: Path) -> tuple[float, float, tuple, str]:
    """One harness run: (loop s, process s, its output without the loop's timing, stdout)."""
    t = time.perf_counter()
    p = subprocess.run([exe, "plant", str(inp), str(trace)], capture_output=True, text=True)
    wall = time.perf_counter() - t
    if p.returncode != 0:
        raise SystemExit(f"{exe} failed: {p.stderr[-2000:]}")
    text = trace.read_text()
    body, _, tail = text.rstrip("\n").rpartition("\n")
    sim = float(re.search(r"sim_s=(\S+)", tail).group(1))
    uart = Path(f"{trace}.uart").read_bytes()
    stdout = "\n".join(ln for ln in p.stdout.splitlines() if not ln.startswith("gate "))
    return sim, wall, (body, re.sub(r"sim_s=\S+", "", tail), uart, stdout), p.stdout


def after_rows(config: Path, samples: int, repeat: int) -> dict:
    """``VerilatorBackend.run_top`` (median) and ``cosimulate_top`` (once) in this tree."""
    sys.path.insert(0, str(ROOT))
    from fbagen.config import load_config
    from fbagen.cosim.backends.verilator import VerilatorBackend
    from fbagen.cosim.env import ClosedLoop
    from fbagen.cosim.front import Backend, cosimulate_top, scenario_inputs
    from fbagen.design.synthesis import design_controller
    from fbagen.fixed.pipeline import fixed_design
    from fbagen.hdl.hardware import build_top

    cfg = load_config(config)
    fd, _ = fixed_design(cfg, design_controller(cfg))
    sc = dataclasses.replace(cfg.scenario(SCENARIO), duration_s=samples * cfg.t0)
    top, budget = build_top(cfg, fd)
    backend = VerilatorBackend()
    f0, f1, v = scenario_inputs(cfg, sc, None)

    def run():
        env = ClosedLoop.for_hardware(cfg, budget.total_delay_s, f0, f1, v)
        backend.run_top(top, env, cfg.hdl.clock_hz)

    t_run = median_time(run, repeat)
    t = time.perf_counter()
    res = cosimulate_top(cfg, fd, sc, backend=Backend.VERILATOR, top=top)
    t_cosim = time.perf_counter() - t
    assert res.comparison.mismatches == 0, str(res.comparison.first)
    s = res.as_json()
    assert s.get("uart_mismatches", 0) == 0
    return {"run_top": t_run, "cosim": t_cosim, "cycles": backend.last.cycles}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed runs a side (median), >= 3")
    ap.add_argument("--samples", type=int, default=100_000, help="samples of each run")
    ap.add_argument("--before", default="6dd2aef", help="git revision of the 'before' side")
    ap.add_argument("--cores", default="constant,runtime",
                    help="which tops: constant (hardware.toml), runtime (runtime.toml)")
    args = ap.parse_args()
    repeat, n = max(3, args.repeat), args.samples
    load0 = os.getloadavg()[0]
    print(f"# {platform.python_version()}, {os.cpu_count()} cores, load {load0:.1f}; {n} samples "
          f"of {SCENARIO} (1000 cycles each), {repeat} alternating runs a side (median); "
          f"before = {args.before}\n")
    rows, builds = [], []
    with tempfile.TemporaryDirectory(prefix="fbagen-bench-top-") as d:
        tree = Path(d, "tree")
        extract(args.before, tree)
        for name in args.cores.split(","):
            config = EXAMPLES[name]
            sides = {}
            for side, root in (("before", tree), ("after", ROOT)):
                inp = Path(d, f"{name}-{side}.bin")
                sides[side] = (probe(root, config, n, inp), inp)
            (b, inp), (a, inp_a) = sides["before"], sides["after"]
            assert inp.read_bytes() == inp_a.read_bytes(), "the two sides' inputs differ"
            builds.append((name, a["arch"], b, a))
            times = {"before": [], "after": []}
            want, gates = None, ""
            for _ in range(repeat):
                for side in ("before", "after"):
                    exe = sides[side][0]["exe"]
                    sim, wall, out, stdout = run_exe(exe, inp, Path(d, f"{name}-{side}.trace"))
                    if want is None:
                        want = out
                    assert out == want, f"the {side} harness's output differs ({name})"
                    times[side].append((sim, wall))
                    if side == "after":
                        gates = stdout
            med = {s: (statistics.median(t[0] for t in v), statistics.median(t[1] for t in v))
                   for s, v in times.items()}
            extra = after_rows(config, n, max(3, repeat // 2))
            rows.append((name, a["arch"], med, extra, gates))
    print("| command | top | what | median | samples/s | cycles/s | ratio vs before |")
    print("|---|---|---|---|---|---|---|")
    for name, arch, med, extra, _ in rows:
        base = n / med["before"][0]
        cyc = extra["cycles"]
        label = f"{name} ({arch})"
        for what, secs in (
                (f"before ({args.before}): harness cycle loop, every edge", med["before"][0]),
                (f"before ({args.before}): harness process", med["before"][1]),
                ("after: harness cycle loop, idle edges of the gated instances left out",
                 med["after"][0]),
                ("after: harness process", med["after"][1]),
                ("after: `VerilatorBackend.run_top` (files, process, trace)", extra["run_top"]),
                ("after: `cosimulate_top`, 0 mismatches (bit-true model included)",
                 extra["cosim"])):
            print(f"| `{COMMAND}` | {label} | {what} | {fmt(secs)} | {n / secs:,.0f} | "
                  f"{cyc / secs / 1e6:.2f} M | {n / secs / base:.2f} |")
    print("\nEvery run's trace and UART bytes equal the first before run's (byte for byte).")
    for name, _, _, _, gates in rows:
        for m in re.finditer(r"gate (\w+) edges=(\d+) cycles=(\d+)", gates):
            print(f"{name}: {m.group(1)} given {int(m.group(2)) / int(m.group(3)):.1%} of the "
                  f"edges")
    print("\n| top | side | harness build (this call) | its first build |")
    print("|---|---|---|---|")
    for name, arch, b, a in builds:
        for side, r in (("before", b), ("after", a)):
            how = "cached" if r["cached"] else "built"
            print(f"| {name} ({arch}) | {side} | {fmt(r['build_s'])} ({how}) | "
                  f"{fmt(r['first_build_s'])} |")
    print(f"\nload average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
