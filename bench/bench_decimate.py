"""Benchmark: the output decimation chain (issue 25) on the hardware example's F_hat words.

* The chain of ``[output] rates_hz = [1000, 100]`` (linear and minimum phase):
  its stages, taps, widths, MACs per input sample and delays; its design time.
* Throughput of the bit-true chain (samples/s, median of the timed runs) on the
  accel words of a bit-true closed-loop run.
* Passband ripple and stopband attenuation: of the float taps and of the
  quantised taps (the composite response on a dense grid), and measured on the
  bit-true chain with full-scale sines (the worst stopband peaks and the band's
  ends, and 12 passband frequencies).
* Aliasing: the in-band ASD of F_hat decimated to 1000 and 100 samples/s against
  the full-rate F_hat over the same band, on the noise scenario (100 ug/rtHz
  white input) lengthened to ``--seconds``; the baseline is every 3rd sample
  (what the UART sends today), against the full rate.

    python bench/bench_decimate.py [--repeat 5] [--seconds 10]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import time
from pathlib import Path

import numpy as np
from timing import fmt, median_time  # bench/timing.py

from fbagen.config import OutputSpec, Phase, load_config
from fbagen.design.synthesis import design_controller
from fbagen.fixed.decimate import chain_figures, chain_response, output_chain
from fbagen.fixed.decimate_measure import band_rms_asd, decimated_noise, sine_gain
from fbagen.fixed.decimate_run import run_chain
from fbagen.fixed.pipeline import fixed_design, run_fixed_scenario

HARDWARE = Path(__file__).resolve().parents[1] / "examples" / "hardware.toml"
COMMAND = "python bench/bench_decimate.py"
RATES = (1000, 100)


def _stage_table(ch) -> None:
    print("| stage | factor | rate in (Hz) | pass / stop (Hz) | taps (non-zero) | coef bits "
          "(frac) | input | accumulator | output |")
    print("|---|---|---|---|---|---|---|---|---|")
    for i, s in enumerate(ch.stages):
        p = s.plan
        kind = " half-band" if p.halfband else ""
        print(f"| {i} | {p.factor}{kind} | {p.input_rate_hz:g} | {p.passband_hz:g} / "
              f"{p.stopband_hz:g} | {len(s.coefs.codes)} ({s.macs_per_output}) | "
              f"{s.coefs.bits} ({s.coefs.frac}) | {s.input_fmt} | {s.acc_fmt} | {s.output_fmt} |")
    print(f"MACs per input sample: {ch.macs_per_input_sample:.2f}; group delay at DC: "
          + ", ".join(f"{o.rate_hz} Hz {o.group_delay_s * 1e3:.1f} ms" for o in ch.outputs))


def _bit_true_figures(ch, rate: int) -> tuple[float, float, float]:
    """(passband ripple p-p dB, least stopband attenuation dB, its frequency) on sines."""
    pb = [20 * np.log10(sine_gain(ch, rate, f, amplitude=2 ** 27))
          for f in np.linspace(0.01, 0.4, 12) * rate]
    lo, hi = ch.spec.stopband_edge * rate, ch.input_rate_hz / 2
    f = np.linspace(lo, hi, 400_001)
    h = chain_response(ch, rate, f)
    peaks = np.flatnonzero((h[1:-1] > h[:-2]) & (h[1:-1] >= h[2:])) + 1
    test = list(f[peaks[np.argsort(h[peaks])[::-1][:8]]]) + [lo, hi - 1.0]
    worst = (np.inf, 0.0)
    for v in test:
        alias = abs(v - rate * round(v / rate))
        if alias < 0.02 * rate or alias > 0.48 * rate:
            v = v + 0.05 * rate if v + 0.05 * rate < hi else v - 0.05 * rate
        a = -20 * np.log10(sine_gain(ch, rate, v, amplitude=2 ** 27, fit_outputs=100))
        worst = min(worst, (a, v))
    return max(pb) - min(pb), worst[0], worst[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed runs (median), >= 5")
    ap.add_argument("--seconds", type=float, default=10.0, help="closed-loop noise run, s")
    args = ap.parse_args()
    repeat = max(5, args.repeat)
    load0 = os.getloadavg()[0]
    cfg = load_config(HARDWARE)
    fd, _ = fixed_design(cfg, design_controller(cfg))
    cfgs = {ph: dataclasses.replace(cfg, output=OutputSpec(rates_hz=RATES, phase=ph))
            for ph in Phase}
    chains = {ph: output_chain(c, fd) for ph, c in cfgs.items()}
    t0 = time.perf_counter()
    sc = dataclasses.replace(cfg.scenario("noise"), duration_s=args.seconds)
    accel = np.asarray(run_fixed_scenario(cfg, fd, sc, record_states=False).accel,
                       dtype=np.int64)
    t_loop = time.perf_counter() - t0
    print(f"machine: {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"numpy {np.__version__}, load {load0:.1f}; closed loop {len(accel)} samples in "
          f"{t_loop:.1f} s")
    print("| command | what | median | samples/s |")
    print("|---|---|---|---|")
    for ph, ch in chains.items():
        t_d = median_time(lambda: output_chain(cfgs[ph], fd), repeat)
        t_r = median_time(lambda: run_chain(ch, accel), repeat)
        print(f"| `{COMMAND}` | chain design, {ph.value} phase | {fmt(t_d)} | - |")
        print(f"| `{COMMAND}` | bit-true chain, {ph.value} phase, {len(accel)} samples | "
              f"{fmt(t_r)} | {len(accel) / t_r:,.0f} |")
    for ph, ch in chains.items():
        print(f"\n{ph.value} phase, rates {list(RATES)}:")
        _stage_table(ch)
        runs = run_chain(ch, accel)
        print("| output | float ripple / atten. | quantised ripple / atten. (worst at) | "
              "bit-true sines ripple / atten. (worst at) | in-band ASD decimated / full "
              "rate (band) |")
        print("|---|---|---|---|---|")
        for r in RATES:
            fl, q = chain_figures(ch, r, quantised=False), chain_figures(ch, r)
            bt = _bit_true_figures(ch, r)
            n = decimated_noise(ch, accel, runs, r, band_hz=cfg.analysis.noise_band_hz,
                                to_ug=1e6)
            print(f"| {r} Hz | {fl.passband_ripple_db:.4f} dB / {fl.stopband_attenuation_db:.1f}"
                  f" dB | {q.passband_ripple_db:.4f} dB / {q.stopband_attenuation_db:.1f} dB "
                  f"({q.worst_stopband_hz:.0f} Hz) | {bt[0]:.4f} dB / {bt[1]:.1f} dB "
                  f"({bt[2]:.0f} Hz) | {n.decimated_ug:.2f} / {n.full_rate_ug:.2f} ug/rtHz, "
                  f"ratio {n.ratio:.3f} ({n.band_hz[0]:.2f}-{n.band_hz[1]:.0f} Hz) |")
    x = fd.datapath.fmt(fd.datapath.output("accel")).to_float(accel) * fd.dac_lsb * 1e6
    nper = 16384
    band = (max(cfg.analysis.noise_band_hz[0], 3 * cfg.rate_hz / nper),
            cfg.analysis.noise_band_hz[1])
    third = band_rms_asd(x[::3], cfg.rate_hz / 3, nper // 3, band)
    full = band_rms_asd(x, cfg.rate_hz, nper, band)
    print(f"\nbaseline, every 3rd sample (33.3 kHz, no filter): {third:.1f} against the full "
          f"rate {full:.1f} ug/rtHz ({band[0]:.1f}-{band[1]:.0f} Hz), ratio {third / full:.2f}")


if __name__ == "__main__":
    main()
