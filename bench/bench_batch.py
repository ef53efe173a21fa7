"""Benchmark: the batch bit-true closed loop against the interpreter, in one run.

The hardware example's controller, ``--batch`` closed-loop runs of
``--samples`` samples each, every run with its own stimulus (random steps
within the input full scale, one run in eight with a 25 g shock), ADC noise
seed and plant (delay -2..+2 samples, natural frequency, damping and gain
within +-10 %): the Monte Carlo sweep's workload. Baseline: the interpreter
(:func:`fbagen.fixed.loop.run_fixed_loop`, Python integers) on the first
``--check`` of the same runs, whose every word (ADC, DAC, accel, flags,
counter, X) is compared with the batch's rows: ``bit_identical``. Rates are
wall-clock medians; ``batch_cpu_samples_per_s`` divides by the process's CPU
time instead (what one core gives when the machine is shared).

    python bench/bench_batch.py [--json] [--repeat 5] [--batch 1024] [--samples 4000]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
from timing import median_time  # bench/timing.py

from fbagen.config import load_config
from fbagen.design.synthesis import design_controller
from fbagen.fixed.batch_engine import run_batch_loop
from fbagen.fixed.loop import run_fixed_loop
from fbagen.fixed.pipeline import fixed_design
from fbagen.model.plant import Plant
from fbagen.model.truth import truth_plant

HARDWARE = Path(__file__).resolve().parents[1] / "examples" / "hardware.toml"
COMMAND = "python bench/bench_batch.py"
WORDS = ("adc", "dac", "accel", "flags", "count", "x")


def workload(cfg, fd, batch: int, samples: int, seed: int = 1):
    """Per-run plants, stimuli and noise (see the module docstring)."""
    rng = np.random.default_rng(seed)
    fs = fd.spec.input_full_scale
    hold = 200
    steps = rng.uniform(-fs, fs, (batch, -(-samples // hold)))
    f = np.repeat(steps, hold, axis=1)[:, :samples]
    f[::8, 500:600] = 10 * fs                        # a shock in one run of eight
    noise = rng.standard_normal((batch, samples)) * cfg.adc.noise_rms_lsb * cfg.adc.lsb
    p = cfg.plant
    plants = []
    for b in range(batch):
        wn, zeta, gain = rng.uniform(0.9, 1.1, 3)
        pb = Plant(p.mass / gain, p.damping * wn * zeta / gain, p.stiffness * wn ** 2 / gain,
                   p.input_unit, p.displacement_unit)
        plants.append(truth_plant(pb, cfg.delay_s + int(rng.integers(-2, 3)) * cfg.t0, cfg.t0))
    return plants, f, noise


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--repeat", type=int, default=5, help="timed runs (median), >= 3")
    ap.add_argument("--batch", type=int, default=1024, help="closed-loop runs at once")
    ap.add_argument("--samples", type=int, default=4000, help="samples per run")
    ap.add_argument("--check", type=int, default=3, help="runs the interpreter repeats")
    args = ap.parse_args()
    repeat = max(3, args.repeat)
    load0 = os.getloadavg()[0]
    cfg = load_config(HARDWARE)
    fd, _ = fixed_design(cfg, design_controller(cfg))
    dp = fd.datapath
    plants, f, noise = workload(cfg, fd, args.batch, args.samples)
    conv = (cfg.adc.lsb, cfg.adc.bits, cfg.dac.lsb)
    result = {}

    def batch_run():
        result["batch"] = run_batch_loop(dp, plants, *conv, f, f, noise)

    def interpreter_runs():
        result["runs"] = [run_fixed_loop(dp, plants[b], *conv, f[b][:, None], f[b][:, None],
                                         noise[b][:, None], record_states=False)
                          for b in range(args.check)]

    cpu = time.process_time()
    t_batch = median_time(batch_run, repeat)
    cpu_batch = (time.process_time() - cpu) / (repeat + 1)     # mean CPU time per call
    t_interp = median_time(interpreter_runs, repeat)
    br, runs = result["batch"], result["runs"]
    identical = all(np.array_equal(getattr(br, w)[b], getattr(run, w))
                    for b, run in enumerate(runs) for w in WORDS) \
        and all(br.events_of(b) == run.events for b, run in enumerate(runs))
    batch_rate = args.batch * args.samples / t_batch
    interp_rate = args.check * args.samples / t_interp
    load1 = os.getloadavg()[0]
    if args.json:
        print(json.dumps({"batch_samples_per_s": round(batch_rate),
                          "interpreter_samples_per_s": round(interp_rate),
                          "bit_identical": bool(identical),
                          "ratio": round(batch_rate / interp_rate, 1),
                          "batch_cpu_samples_per_s": round(args.batch * args.samples / cpu_batch),
                          "batch": args.batch, "samples": args.samples, "checked_runs": args.check,
                          "saturated_runs": int((br.count[:, -1] > 0).sum()),
                          "repeat": repeat, "load_1min": [round(load0, 1), round(load1, 1)]}))
        return
    print(f"machine: {os.cpu_count()} cores, Python {platform.python_version()}, numpy "
          f"{np.__version__}, load {load0:.1f} -> {load1:.1f}; batch per CPU second "
          f"{args.batch * args.samples / cpu_batch:,.0f} samples")
    print("| command | what | median | samples/s | ratio vs baseline |")
    print("|---|---|---|---|---|")
    print(f"| `{COMMAND}` | interpreter, {args.check} x {args.samples} samples (baseline) | "
          f"{t_interp:.2f} s | {interp_rate:,.0f} | 1 |")
    print(f"| `{COMMAND}` | batch engine, {args.batch} x {args.samples} samples | "
          f"{t_batch:.2f} s | {batch_rate:,.0f} | {batch_rate / interp_rate:.0f} |")
    print(f"bit-identical on the {args.check} runs checked: {identical}")


if __name__ == "__main__":
    main()
