"""Search for a robust tuning of examples/hardware.toml (issue 12, part 3).

The grid scales ``mpc.q_state`` (and ``QF``, which is ``Q``) by ``s``, and
varies ``observer.mu_step_std`` and ``adc.full_scale``. Each point is judged
on the float loop against the ZOH truth plant (quantisers as configured):

* stable for a true delay off by -2 .. +2 samples (half-sample steps, as
  ``fbagen design`` reports ``delay_robustness``), and at every point of the
  grid -10 / 0 / +10 % in the plant's natural frequency, damping and gain at
  delay offsets -2, -1, 0, +1, +2 samples (27 x 5 loops), with spectral
  radius <= ``RHO_MARGIN``;
* F_hat's -10 dB bandwidth >= 2000 Hz; U's bandwidth as high as that allows;
* the in-band noise floor (1-100 Hz, of U and of F_hat, analytic) no worse
  than 1.5x the old tuning's 0.0108 ug/rtHz;
* the overflow proof (``fbagen quantize``) holding, checked last (it costs
  a fixed-point design) on the points that pass everything else.

Prints a markdown table (every point, its figures and verdicts) and the
chosen point: the highest U bandwidth among the points that pass.

    python bench/retune_hardware.py [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path


from fbagen.config import load_config
from fbagen.design.analysis import delay_robustness
from fbagen.design.margins import plant_corners_stable
from fbagen.design.noise import evaluate_point
from fbagen.design.synthesis import design_controller, make_loop
from fbagen.errors import FbagenError
from fbagen.fixed.datapath import NodeRole
from fbagen.fixed.pipeline import fixed_design

HARDWARE = Path(__file__).resolve().parents[1] / "examples" / "hardware.toml"
OLD_FLOOR_UG = 0.0108
FLOOR_LIMIT_UG = 1.5 * OLD_FLOOR_UG
F_HAT_BW_MIN_HZ = 2000.0
DELAY_SAMPLES = 2
PLANT_PCT = 10.0
#: The largest spectral radius accepted at the corners: a margin for the fixed-point
#: coefficients (they may move a dominant pole by fixed.pole_tol) and the model.
RHO_MARGIN = 0.998


def variant(cfg, scale: float, mu_step_std: float, adc_full_scale: float):
    """``cfg`` with ``q_state`` (and QF) scaled, an observer tuning and an ADC range."""
    mpc = dataclasses.replace(cfg.mpc, q_state=cfg.mpc.q_state * scale,
                              qf_state=cfg.mpc.qf_state * scale)
    obs = dataclasses.replace(cfg.observer, mu_step_std=mu_step_std)
    adc = dataclasses.replace(cfg.adc, full_scale=adc_full_scale)
    return dataclasses.replace(cfg, mpc=mpc, observer=obs, adc=adc)


def evaluate(cfg, scale, mu, fs, prove: bool) -> dict:
    """The figures and verdicts of one grid point."""
    c = variant(cfg, scale, mu, fs)
    d = design_controller(c)
    p = evaluate_point(c, d)
    row = {"q_scale": scale, "mu_step_std": mu, "adc_fs_um": fs, "rho": p.spectral_radius,
           "bw_u_hz": p.bandwidth_hz, "bw_f_hat_hz": p.bandwidth_f_hat_hz,
           "floor_u": p.noise_floor_u_ug, "floor_f_hat": p.noise_floor_f_hat_ug,
           "x_peak_um": p.step_max_displacement, "u_peak": p.step_max_u}
    if not p.stable:
        row["verdict"] = "unstable"
        return row
    rob = delay_robustness(lambda tau: make_loop(c, d, quantized=False, truth_delay_s=tau),
                           c.delay_s, c.t0, DELAY_SAMPLES)
    row["delay_worst_rho"] = max(r["spectral_radius"] for r in rob)
    row["delay_ok"] = all(r["stable"] for r in rob)
    row["bw_ok"] = p.bandwidth_f_hat_hz >= F_HAT_BW_MIN_HZ
    row["floor_ok"] = max(p.noise_floor_u_ug, p.noise_floor_f_hat_ug) <= FLOOR_LIMIT_UG
    if row["delay_ok"] and row["bw_ok"] and row["floor_ok"]:
        _, worst = plant_corners_stable(c, d, pct=PLANT_PCT,
                                         delay_offsets=tuple(range(-DELAY_SAMPLES,
                                                                   DELAY_SAMPLES + 1)))
        row["corners_ok"], row["corners_worst_rho"] = worst <= RHO_MARGIN, worst
    else:
        row["corners_ok"] = None
    if prove and row.get("corners_ok"):
        try:
            fd, _ = fixed_design(c, d)
            row["proved"] = fd.overflow_proved
            x_node = fd.datapath.with_role(NodeRole.ESTIMATE)[0]
            u_node = fd.datapath.the(NodeRole.INTEGRATOR)
            row["proof_error"] = (f"X bound {fd.bounds[x_node] * fd.adc_lsb:.1f} um, U bound "
                                  f"{fd.bounds[u_node] * fd.dac_lsb:.1f} g")
        except FbagenError as exc:
            row["proved"] = False
            row["proof_error"] = str(exc).splitlines()[0][:90]
    checks = [row["delay_ok"], row["bw_ok"], row["floor_ok"], row.get("corners_ok"),
              row.get("proved") if prove else True]
    row["verdict"] = "PASS" if all(checks) else "fail"
    return row


def _f(v, spec):
    return "-" if v is None else (("yes" if v else "no") if isinstance(v, bool)
                                  else format(v, spec))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a small grid (for a smoke run)")
    args = ap.parse_args()
    cfg = load_config(HARDWARE)
    if args.quick:
        grid = [(s, 0.1, 50.0) for s in (1.0, 0.01)]
    else:
        # Explored first (float loop, the 8 extreme +-10 % corners at +-2 samples):
        # q_state / 10 and / 30 miss +-2 samples at the nominal plant (worst rho
        # 1.033, 0.999); at the worst corner (w_n +10 %, zeta -10 %, gain +10 %,
        # delay +2) the worst rho is 1.013 at 0.02, 1.006 at 0.01, 0.9989 at 0.005,
        # 0.9966 at 0.004, 0.9936 at 0.003; mu_step_std (0.03 .. 0.3) moves it by
        # < 0.001. The X peak grows as q_state falls, and with it the ADC range the
        # overflow proof needs (and the floor, which is proportional to the LSB).
        grid = [(s, 1e-1, fs) for s in (0.005, 0.004, 0.003) for fs in (70.0,)] \
            + [(0.004, 1e-1, 60.0), (0.004, 1e-1, 75.0)]
    print("| q_state scale | mu_step_std | ADC FS (um) | rho | BW U (Hz) | BW F_hat (Hz) | "
          "floor U / F_hat (ug/rtHz) | X peak 2.5 g (um) | U peak (g) | worst rho, delay "
          "+-2 | worst rho, +-10 % corners x delay | overflow proved | verdict |")
    print("|" + "---|" * 13)
    rows = []
    t = time.time()
    for scale, mu, fs in grid:
        r = evaluate(cfg, scale, mu, fs, prove=True)
        rows.append(r)
        print(f"| {scale:g} | {mu:g} | {fs:g} | {_f(r['rho'], '.4f')} | {_f(r['bw_u_hz'], '.1f')} "
              f"| {_f(r['bw_f_hat_hz'], '.0f')} | {_f(r['floor_u'], '.4f')} / "
              f"{_f(r['floor_f_hat'], '.4f')} | {_f(r['x_peak_um'], '.2f')} | "
              f"{_f(r['u_peak'], '.2f')} | {_f(r.get('delay_worst_rho'), '.4f')} | "
              f"{_f(r.get('corners_worst_rho'), '.4f')} | {_f(r.get('proved'), '')}"
              f"{' (' + r['proof_error'] + ')' if r.get('proof_error') else ''} | "
              f"{r['verdict']} |", flush=True)
    ok = [r for r in rows if r["verdict"] == "PASS"]
    print(f"\n{len(ok)} of {len(rows)} points pass ({time.time() - t:.0f} s)")
    if ok:
        best = max(ok, key=lambda r: (r["bw_u_hz"], -r["floor_u"]))
        print(f"chosen: q_state scale {best['q_scale']:g}, mu_step_std {best['mu_step_std']:g}, "
              f"adc.full_scale {best['adc_fs_um']:g} um: U {best['bw_u_hz']:.1f} Hz, F_hat "
              f"{best['bw_f_hat_hz']:.0f} Hz, floor {best['floor_u']:.4f} ug/rtHz")
    else:
        sys.exit(1)


if __name__ == "__main__":
    main()
