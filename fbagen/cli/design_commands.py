"""The float design's commands: ``design``, ``simulate``, ``figures`` and ``noise``."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..config import load_config
from ..design.error import aligned_reading
from ..design.noise import (ChoiceRule, choose_point, default_grid, evaluate_point,
                            measured_bandwidth_hz, sweep)
from ..design.run import run_scenario, scenario_summary
from ..design.summary import design_summary
from ..design.synthesis import make_loop
from ..errors import ConfigError
from ..export.atomic import check_output_dir
from ..progress import ProgressPrinter, stage
from ..report.figures import paper_figures
from ..report.names import ERROR_DEF_ASCII, bandwidth_name
from ..report.plots import scenario_plot
from ..report.sweep import point_lines, sweep_table, tradeoff_plot
from ..report.text import design_margin_text, simulate_text
from . import common
from .cached import stage_cache as _cache
from .common import plot_path
from .printing import document, emit

__all__ = ["cmd_design", "cmd_simulate", "cmd_figures", "cmd_noise"]


def _delay_source(cfg) -> str:
    """Where the loop delay's analog and digital parts come from (one line)."""
    total = f"loop delay: plant.delay_s = {cfg.delay_s * 1e6:.6g} us, the identified total"
    if cfg.hdl.analog_delay_s is None:
        return (f"{total}; hdl.analog_delay_s is derived from it less the exact latency of the "
                f"core that generate and build make (their output shows the split)")
    return (f"{total}; hdl.analog_delay_s = {cfg.hdl.analog_delay_s * 1e6:.6g} us is given: "
            f"generate and build check that it and the latency add up within a clock cycle")


def cmd_design(args) -> int:
    p = ProgressPrinter("design")
    cfg, design = common.load_designed(args.config, p, _cache(args))
    with stage(p, "analysis"):
        s = design_summary(cfg, design)
    for w in s.warnings:
        print(f"fbagen: warning: {w}", file=sys.stderr)
    if args.json:
        emit(s)
        return 0
    bw, units = s.bandwidth_hz, s.units
    fmt = lambda v: "unstable" if v is None else f"{v:.1f} Hz"  # noqa: E731
    print(f"design {s.name}: hold={s.hold.value}, observer={s.observer_mode.value}, "
          f"delay l={s.delay.samples_l} (case {s.delay.case})")
    print(_delay_source(cfg))
    print("gain over Z:")
    for lab, g in zip(s.state_labels, s.gain[0]):
        print(f"  {lab:>14s}  {g: .6e}")
    if s.observer_gain is None:
        print("observer gain: none (observer.mode = \"full_state\": every state is measured; "
              "the observer figures below use a default Kalman filter's)")
    else:
        print(f"observer gain ({s.observer_mode.value}, on the innovation of the measured X):")
        for lab, row in zip(s.observer_state_labels, s.observer_gain):
            print(f"  {lab:>14s}  " + "  ".join(f"{g: .6e}" for g in row))
    print(f"spectral radius: {s.spectral_radius:.6f} "
          f"({'stable' if s.stable else 'UNSTABLE'})")
    print(f"{bandwidth_name(s.bandwidth_level_db, ascii=True)}, {ERROR_DEF_ASCII}: full state "
          f"{fmt(bw.full_state)}, observer {fmt(bw.observer)}; F_hat "
          f"{fmt(s.bandwidth_f_hat_hz)}")
    if s.step:
        st = s.step
        print(f"{st.amplitude:g} {units.input} step: max displacement "
              f"{st.max_displacement:.3f} {units.displacement}, U peak "
              f"{st.max_u:.3f} {units.input} ({st.u_overshoot_ratio:.2f}x), "
              f"settles in "
              f"{st.settling_time_s * 1e3:.2f} ms")
    rob = ", ".join(f"{r.offset_samples:+g}:{'ok' if r.stable else 'UNSTABLE'}"
                    for r in s.delay_robustness)
    print(f"delay mismatch (samples): {rob}")
    print(design_margin_text(document(s)))
    return 0
    bw = s["bandwidth_hz"]
    fmt = lambda v: "unstable" if v is None else f"{v:.1f} Hz"  # noqa: E731
    print(f"design {s['name']}: hold={s['hold']}, observer={s['observer_mode']}, "
          f"delay l={s['delay']['samples_l']} (case {s['delay']['case']})")
    print(_delay_source(cfg))
    print("gain over Z:")
    for lab, g in zip(s["state_labels"], s["gain"][0]):
        print(f"  {lab:>14s}  {g: .6e}")
    if s["observer_gain"] is None:
        print("observer gain: none (observer.mode = \"full_state\": every state is measured; "
              "the observer figures below use a default Kalman filter's)")
    else:
        print(f"observer gain ({s['observer_mode']}, on the innovation of the measured X):")
        for lab, row in zip(s["observer_state_labels"], s["observer_gain"]):
            print(f"  {lab:>14s}  " + "  ".join(f"{g: .6e}" for g in row))
    print(f"spectral radius: {s['spectral_radius']:.6f} "
          f"({'stable' if s['stable'] else 'UNSTABLE'})")
    print(f"{bandwidth_name(s['bandwidth_level_db'], ascii=True)}, {ERROR_DEF_ASCII}: full state "
          f"{fmt(bw['full_state'])}, observer {fmt(bw['observer'])}; F_hat "
          f"{fmt(s['bandwidth_f_hat_hz'])}")
    if s["step"]:
        st = s["step"]
        print(f"{st['amplitude']:g} {s['units']['input']} step: max displacement "
              f"{st['max_displacement']:.3f} {s['units']['displacement']}, U peak "
              f"{st['max_u']:.3f} {s['units']['input']} ({st['u_overshoot_ratio']:.2f}x), "
              f"settles in "
              f"{st['settling_time_s'] * 1e3:.2f} ms")
    rob = ", ".join(f"{r['offset_samples']:+g}:{'ok' if r['stable'] else 'UNSTABLE'}"
                    for r in s["delay_robustness"])
    print(f"delay mismatch (samples): {rob}")
    print(design_margin_text(s))
    return 0


def cmd_simulate(args) -> int:
    cfg = load_config(args.config)
    sc = cfg.scenario(args.scenario)          # the inputs' checks first: design takes seconds
    plot = plot_path(args.plot, "simulate")
    p = ProgressPrinter("simulate")
    design = common.design_of(cfg, p, _cache(args))
    with stage(p, f"scenario {sc.name!r}"):
        run = run_scenario(cfg, design, sc, quantized=not args.ideal)
    summary = document(scenario_summary(cfg, run))
    if args.plot:
        r = run.result
        scenario_plot(r.t, r.f[:, 0], aligned_reading(r.u[:, 0], r.delay_samples), r.x[:, 0],
                      plot, f"{cfg.name}: {args.scenario}",
                      cfg.plant.input_unit, cfg.plant.displacement_unit, ell=r.delay_samples)
        summary["plot"] = args.plot
    if args.json:
        emit(summary)
    else:
        print(simulate_text(summary, sc))
        if args.plot:
            print(f"plot written to {args.plot}")
    return 0


def cmd_figures(args) -> int:
    cfg = load_config(args.config)
    out = Path(args.output)
    check_output_dir(out, replaced=False)     # before the design and the runs
    prog = ProgressPrinter("figures")
    design = common.design_of(cfg, prog, _cache(args))
    paths = paper_figures(cfg, design, out, progress=prog)
    for p in paths:
        print(p)
    return 0


def cmd_noise(args) -> int:

    def positive_list(text: str, flag: str) -> tuple[float, ...]:
        try:
            vals = tuple(float(t) for t in text.split(","))
        except ValueError:
            vals = ()
        if not vals or not all(np.isfinite(v) and v > 0 for v in vals):
            raise ConfigError(f"{flag} must be a comma-separated list of finite positive "
                              f"numbers, not {text!r}")
        return vals

    mus = positive_list(args.mu_steps, "--mu-steps") if args.mu_steps is not None else None
    fss = positive_list(args.adc_full_scales, "--adc-full-scales") \
        if args.adc_full_scales is not None else None
    cfg = load_config(args.config)
    plot = plot_path(args.plot, "noise")
    p = ProgressPrinter("noise")
    design = common.design_of(cfg, p, _cache(args))
    mu_def, fs_def = default_grid(cfg)
    mus, fss = mus or mu_def, fss or fs_def
    grid = f"noise sweep ({len(mus)} mu_step_std x {len(fss)} ADC full scales)"

    def progress(i: int, total: int, row) -> None:
        p(grid, i, total, f"last mu_step_std={row.mu_step_std:g}, ADC "
                          f"+-{row.adc_full_scale:g} {cfg.plant.displacement_unit}")

    p(grid, 0, len(mus) * len(fss))
    sw = sweep(cfg, mus, fss, base=design, progress=progress)
    rule = ChoiceRule()
    chosen = choose_point(sw, rule)
    with stage(p, "the design file's point"):
        own = evaluate_point(cfg, design)
    lvl = cfg.analysis.bandwidth_level_db
    meas_bw = meas_bwf = None
    if own.stable:   # measured with the quantisers on (a full-state F_hat is exactly F)
        loop = make_loop(cfg, design, quantized=True)
        below_nyquist = 0.45 * cfg.rate_hz
        with stage(p, "measured bandwidths (sine runs)"):
            if own.bandwidth_hz < below_nyquist:
                meas_bw = measured_bandwidth_hz(loop, own.bandwidth_hz, lvl)
            if design.mode.value != "full_state" and own.bandwidth_f_hat_hz < below_nyquist:
                meas_bwf = measured_bandwidth_hz(loop, own.bandwidth_f_hat_hz, lvl,
                                                 output="F_hat")
    if args.plot:
        with stage(p, f"plot {args.plot}"):
            tradeoff_plot(sw, plot, chosen, adc_margin=rule.adc_margin, title="")
    if args.json:
        emit({"sweep": sw.as_json(), "chosen": None if chosen is None else chosen.as_json(),
               "design": {**own.as_json(), "measured_bandwidth_hz": meas_bw,
                          "measured_bandwidth_f_hat_hz": meas_bwf,
                          "adc_bits": cfg.adc.bits, "adc_quantize": cfg.adc.quantize,
                          "observer_mode": design.mode.value},
               "plot": args.plot})
        return 0
    print(sweep_table(sw, chosen, rule.adc_margin))
    print()
    ref = "-" if sw.full_state_bandwidth_hz is None else f"{sw.full_state_bandwidth_hz:.1f} Hz"
    if chosen is None:
        print(f"chosen: none (no point has spectral radius <= {rule.max_spectral_radius:g} "
              f"and ADC/DAC headroom >= {rule.adc_margin:g}x/{rule.dac_margin:g}x)")
    else:
        print(f"chosen: mu_step_std={chosen.mu_step_std:g}, ADC +-{chosen.adc_full_scale:g} "
              f"{cfg.plant.displacement_unit} (lowest in-band floor with ADC/DAC headroom "
              f">= {rule.adc_margin:g}x/{rule.dac_margin:g}x, then the least broadband noise "
              f"at >= {rule.bandwidth_fraction:.0%} of the full-state bandwidth {ref})")
    print(f"design file {cfg.name} (observer {design.mode.value}, {cfg.adc.bits}-bit ADC, "
          f"quantize={'on' if cfg.adc.quantize else 'off'}):")
    for line in point_lines(own, cfg.plant.input_unit, cfg.plant.displacement_unit,
                            cfg.analysis.noise_band_hz, lvl, meas_bw, meas_bwf):
        print(f"  {line}")
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0
