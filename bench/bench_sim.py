"""Benchmark: float closed-loop simulation of 1 s (100k samples) of the paper loop.

Per controller mode (full state, Kalman) and per engine: ``Engine.EVENT``
(sample by sample, the baseline) and ``Engine.LTI`` (lifted blocks). The time
is one :func:`fbagen.design.closed_loop.simulate` call, matrices included; the
design and the stimulus are built outside the timing. Prints markdown rows:
command | what | median | samples/s | ratio vs baseline (speed-up).

    python bench/bench_sim.py [--repeat 5] [--seconds 1.0]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
from pathlib import Path

import numpy as np

from timing import fmt, median_time  # bench/timing.py

from fbagen.config import Scenario, load_config
from fbagen.design.observer import ObserverMode
from fbagen.design.synthesis import design_controller, make_loop
from fbagen.design.closed_loop import Engine, simulate
from fbagen.design.stimuli import stimulus

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper.toml"
COMMAND = "python bench/bench_sim.py"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed runs (median), >= 5")
    ap.add_argument("--seconds", type=float, default=1.0, help="simulated time")
    args = ap.parse_args()
    repeat = max(5, args.repeat)
    load0 = os.getloadavg()[0]

    base = load_config(PAPER)
    sc = Scenario(name="bench", kind="sine", amplitude=1.0, frequency_hz=200.0,
                  duration_s=args.seconds)
    f0, f1 = stimulus(sc, base.t0)
    n = f0.shape[0]
    print(f"<!-- nproc {os.cpu_count()}, Python {platform.python_version()}, "
          f"numpy {np.__version__}, OPENBLAS_NUM_THREADS="
          f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}, load average before "
          f"{load0:.2f}, {repeat} runs, {n} samples, 200 Hz sine, linear loop -->")
    print("| command | what | median | samples/s | ratio vs baseline |")
    print("|---|---|---|---|---|")
    for mode in (ObserverMode.FULL_STATE, ObserverMode.KALMAN):
        cfg = dataclasses.replace(base, observer=dataclasses.replace(base.observer, mode=mode))
        loop = make_loop(cfg, design_controller(cfg), quantized=False)
        ref = simulate(loop, f0, f1, engine=Engine.EVENT)
        lti = simulate(loop, f0, f1, engine=Engine.LTI)
        err = float(np.max(np.abs(lti.u - ref.u)) / np.max(np.abs(ref.u)))
        t_ev = median_time(lambda: simulate(loop, f0, f1, engine=Engine.EVENT), repeat)
        t_lti = median_time(lambda: simulate(loop, f0, f1, engine=Engine.LTI), repeat)
        label = {"full_state": "full state", "kalman": "Kalman observer"}[mode.value]
        print(f"| `{COMMAND}` | {label}, EVENT engine (baseline) | {fmt(t_ev)} "
              f"| {n / t_ev:,.0f} | 1.0 |")
        print(f"| `{COMMAND}` | {label}, LTI engine (max rel. diff of U {err:.0e}) "
              f"| {fmt(t_lti)} | {n / t_lti:,.0f} | {t_ev / t_lti:.0f} |")


if __name__ == "__main__":
    main()
