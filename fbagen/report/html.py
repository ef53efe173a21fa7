"""``report.html`` of ``fbagen build``: the summary for a person, one self-contained page.

:func:`render_report` takes the build's summary dictionary and its figures
(PNG bytes) and renders ``hdl_templates/report.html.j2`` (Jinja2,
``StrictUndefined``, autoescaped). The figures are embedded as base64 data
URIs, so the page needs no other file. Formatting (numbers to text) is done
here; the template only lays out.
"""

from __future__ import annotations

import base64

from ..resources import render
from .names import ERROR, ERROR_DEF, F_HAT_RATIO, RATIO, bandwidth_name, f_hat_bandwidth_name
from .spec import spec_rows
from .text import design_margin_text

__all__ = ["render_report", "data_uri", "SECTIONS"]

#: ``id`` and heading of every section of the page, in order.
SECTIONS: tuple[tuple[str, str], ...] = (
    ("verdict", "Verdict"),
    ("design", "Float design"),
    ("bode", "Measurement error, float and fixed"),
    ("scenarios", "The paper's scenarios"),
    ("fixed", "Fixed point against float"),
    ("spec", "Spec sheet"),
    ("architectures", "Resources and latency per architecture"),
    ("cosim", "Co-simulation verdicts"),
    ("paper", "Paper against fbagen"),
    ("files", "Files"),
)


def data_uri(png: bytes, mime: str = "image/png") -> str:
    """``data:image/png;base64,...``."""
    return f"data:{mime};base64," + base64.b64encode(png).decode("ascii")


def _f(v, fmt: str = ".4g", unit: str = "") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    try:
        s = format(v, fmt)
    except (TypeError, ValueError):
        s = str(v)
    return f"{s} {unit}".strip()


def _yn(v) -> str:
    return "-" if v is None else ("yes" if v else "no")


def _state(v) -> str:
    """CSS class of a verdict: ``ok``, ``bad`` or ``na``."""
    return "na" if v is None else ("ok" if v else "bad")


def _badges(s: dict) -> list[dict]:
    v = s["verdict"]
    refused = {r["stage"] for r in s["refused"]}
    skipped = {k for r in s["refused"] for k in r["skipped"]}
    board = s["board"]

    def na(stage: str) -> str:
        return "refused" if stage in refused or stage in skipped else "not run"
    cos = s["cosim"]
    n_runs = 0 if not cos else len(cos["runs"])
    out = [_reading_badge(s),
        {"label": "Float loop stable", "state": _state(v["float_stable"]),
         "value": _yn(v["float_stable"]),
         "detail": f"spectral radius {s['design']['spectral_radius']:.5f}"},
        {"label": "Overflow proved", "state": _state(v["overflow_proved"]),
         "value": _yn(v["overflow_proved"]) if v["overflow_proved"] is not None
         else na("quantise"),
         "detail": "" if s["quantize"] is None
         else f"|F| <= {s['quantize']['input_full_scale']:g} {s['design']['units']['input']}"},
        {"label": "Bit-exact", "state": _state(v["bit_exact"]),
         "value": _yn(v["bit_exact"]) if v["bit_exact"] is not None else na("cosim"),
         "detail": "" if not n_runs else
         f"{sum(r['passed'] for r in cos['runs'])} of {n_runs} co-simulation runs"
         + (f": {v['bit_exact_basis']}" if v.get("bit_exact_basis") else "")},
        {"label": f"Fits the {board['name']}", "state": _state(v["fits_board"]),
         "value": (_yn(v["fits_board"]) + (" (cost model)" if v.get("fits_board_note") else ""))
         if v["fits_board"] is not None
         else (na("generate") if s["generate"] is None else "not estimated"),
         "detail": v.get("fits_board_note") or _fit_detail(s)},
        _timing_badge(s),
    ]
    return out


def _timing_badge(s: dict) -> dict:
    """Timing at the clock: nextpnr's post-route figure, or the xc7 estimate (labelled)."""
    t = s.get("timing") or {}
    mhz = t.get("target_hz", 0) / 1e6
    detail = t.get("basis", "")
    if t.get("board"):
        detail += "; " + ", ".join(f"{c['clock']} {c['fmax_hz'] / 1e6:.1f} MHz, slack "
                                   f"{c['slack_ns']:+.2f} ns ({c['tool']}, seed {c['seed']})"
                                   for c in t["board"]["clocks"])
    else:
        mine = [r for r in t.get("cores_xc7_estimate", ()) if r["configured"]]
        if mine:
            detail += f"; arrival {mine[0]['arrival_ns']:.2f} ns ({mine[0]['logic_levels']} levels)"
    return {"label": f"Timing at {mhz:g} MHz", "state": _state(t.get("met")),
            "value": _yn(t.get("met")) if t.get("met") is not None else "not measured",
            "detail": detail}


def _reading_badge(s: dict) -> dict:
    """The headline: the reading the instrument gives (F̂ with an observer, else U(k−l))."""
    d = s["design"]
    lvl = d["bandwidth_level_db"]
    obs = d["observer_mode"] != "full_state"
    bw = d["bandwidth_f_hat_hz"] if obs else d["bandwidth_hz"]["full_state"]
    detail = (f"{f_hat_bandwidth_name(lvl) if obs else bandwidth_name(lvl)}"
              + (f"; U(k−l): {_f(d['bandwidth_hz']['observer'], '.0f', 'Hz')}" if obs else ""))
    c = s.get("compare")
    if c is not None:
        nf = c["noise_floor_ug_rthz"]
        floor = nf["measured_f_hat"] if obs else nf["measured"]["fixed"]
        detail += (f"; floor {floor:.3g} µg/√Hz in {nf['band_hz'][0]:.3g}–"
                   f"{nf['band_hz'][1]:.3g} Hz (bit-true, {'accel words' if obs else 'U'})")
    return {"label": "Reading " + ("F̂ (accel words)" if obs else "U(k−l)"),
            "state": _state(bw is not None), "value": _f(bw, ".0f", "Hz"), "detail": detail}


def _fit_detail(s: dict) -> str:
    g = s["generate"]
    if g is None:
        return ""
    fit = g["top"].get("fit")
    if not fit:   # the one line of fbagen.export.synth: why, and how to get the estimate
        return g["top"].get("resources_note") or "resources not estimated"
    r = g["top"]["resources"]
    if "MULT18X18D" in r:           # an ECP5 board: nextpnr's post-route utilisation
        text = (f"{r['MULT18X18D']} MULT18X18D, {r['LUT4']} LUT4, {r['FF']} FF on the "
                f"{fit['device']} (post-route)")
    else:
        text = f"{r['DSP48E1']} DSP48E1, {r['LUT']} LUT, {r['FF']} FF on the {fit['device']}"
    if fit["over"]:
        text += "; over: " + "; ".join(fit["over"])
        if all("DSP48E1" in o for o in fit["over"]):
            text += (" (Vivado maps the extra multipliers to LUTs, synth_design -max_dsp; or "
                     "set hdl.architecture = \"serial\", see the architecture table)")
    return text


def _delay_split(s: dict) -> list[tuple[str, str]]:
    """The loop delay split into analog and digital (the generated pipeline's), if built."""
    top = (s.get("generate") or {}).get("top") or {}
    b, lat = top.get("delay"), top.get("latency")
    if not b or not lat:
        return []
    p = lat["parts"]
    how = ("derived: plant.delay_s less the pipeline" if b.get("analog_derived")
           else "hdl.analog_delay_s, checked")
    return [("loop delay, split", f"analog {b['analog_delay_s'] * 1e6:.6g} us ({how}) + "
             f"digital {lat['cycles']} cycles = {b['digital_delay_s'] * 1e9:.0f} ns (ADC "
             f"{p['adc']['cnv_to_data_cycles']} + core {p['core']['latency_cycles']} + DAC "
             f"{p['dac']['data_to_ldac_cycles']})")]


def _design_rows(s: dict) -> list[tuple[str, str]]:
    d = s["design"]
    iu, du = d["units"]["input"], d["units"]["displacement"]
    bw = d["bandwidth_hz"]
    rows = [("design file", s["config"]),
            ("model hold / observer", f"{d['hold']} / {d['observer_mode']}"),
            ("loop delay", f"{d['delay']['seconds'] * 1e6:.4g} us = {d['delay']['samples_l']} "
                           f"samples (case {d['delay']['case']})"),
            *_delay_split(s),
            ("closed-loop spectral radius", _f(d["spectral_radius"], ".6f")),
            (f"{bandwidth_name(d['bandwidth_level_db'])}, full state",
             _f(bw["full_state"], ".1f", "Hz")),
            (f"{bandwidth_name(d['bandwidth_level_db'])}, observer",
             _f(bw["observer"], ".1f", "Hz")),
            (f"{f_hat_bandwidth_name(d['bandwidth_level_db'])} (observer reading F̂)",
             _f(d["bandwidth_f_hat_hz"], ".0f", "Hz"))]
    st = d["step"]
    if st:
        rows += [(f"{st['amplitude']:g} {iu} step: max displacement",
                  _f(st["max_displacement"], ".3f", du)),
                 (f"{st['amplitude']:g} {iu} step: U peak",
                  f"{st['max_u']:.3f} {iu} ({st['u_overshoot_ratio']:.2f}x)"),
                 (f"{st['amplitude']:g} {iu} step: settles in",
                  _f(st["settling_time_s"] * 1e3, ".2f", "ms"))]
    rob = ", ".join(f"{r['offset_samples']:+g}: {'ok' if r['stable'] else 'UNSTABLE'}"
                    for r in d["delay_robustness"])
    rows.append(("true delay off by (samples)", rob))
    rows.append(("stability margins", design_margin_text(d).replace("\n", "; ")))
    return rows


def _fixed_rows(s: dict) -> list[tuple[str, str]]:
    q, c = s["quantize"], s["compare"]
    if q is None:
        return []
    iu = s["design"]["units"]["input"]
    wl = q["word_lengths"]
    fmts = ", ".join(f"{k} {v['format']}" for k, v in q["formats"].items())
    fit = q["dsp_fit"]
    rows = [("overflow proved", f"{_yn(q['overflow_proved'])} for |F| <= "
                                f"{q['input_full_scale']:g} {iu}"),
            ("coefficients", f"{wl['coef_bits']}-bit mantissas, rounding {wl['rounding']}"),
            ("formats", fmts),
            ("multiplies fitting one DSP48E1", f"{fit['fit']} of {fit['multiplies']}"),
            ("rounding noise vs ADC quantisation noise at U",
             f"{q['noise_ratio_db']:.1f} dB whole band, {q['noise_ratio_in_band_db']:.1f} dB "
             f"in band"),
            ("dominant pole shift", _f(q["pole_shift"] * 100, ".3f", "%"))]
    rows += _decimation_rows(q.get("decimation"))
    if c is not None:
        nf = c["noise_floor_ug_rthz"]
        meas = ", ".join(f"{k} {v:.4g}" for k, v in nf["measured"].items())
        rows += [(f"one-step error of U ({c['scenario']} run)",
                  f"{c['rms_error_dac_lsb']:.4f} DAC LSB RMS, {c['max_error_dac_lsb']:.3f} max "
                  f"({c['rms_error_g'] * 1e6:.3g} u{iu} RMS)"),
                 (f"{bandwidth_name(s['design']['bandwidth_level_db'])}, float / fixed",
                  f"{c['bandwidth_hz']['float']:.3f} / {c['bandwidth_hz']['fixed']:.3f} Hz "
                  f"(change {c['bandwidth_change_pct']:.4f} %)"),
                 ("in-band rounding noise / ADC floor",
                  f"{c['rounding_noise_asd_ug_rthz_in_band']:.3g} / "
                  f"{c['adc_floor_ug_rthz_in_band']:.3g} ug/rtHz"),
                 (f"noise floor of U at zero input, {nf['band_hz'][0]:.3g}-"
                  f"{nf['band_hz'][1]:.3g} Hz (ug/rtHz)",
                  f"measured: {meas}; F̂ (accel words, fixed) {nf['measured_f_hat']:.4g}; "
                  f"analytic {nf['analytic_adc']:.4g} (ADC), "
                  f"{nf['analytic_adc_and_rounding']:.4g} (ADC + rounding)"),
                 (f"measurement error {ERROR}, RMS, {c['scenario']} run",
                  ", ".join(f"{k} {v:.5g} {iu}" for k, v in c["measurement_error_rms"].items())),
                 ("zero-input limit cycle", _f(c["limit_cycle_p2p_dac_lsb"], ".0f",
                                               "DAC LSB p-p")),
                 (f"{c['shock']['amplitude']:g} {iu} shock, "
                  f"{c['shock']['duration_s'] * 1e3:g} ms",
                  f"{c['shock']['saturation_events']} saturation events, recovers in "
                  f"{_f(None if c['shock']['recovery_time_s'] is None else c['shock']['recovery_time_s'] * 1e3, '.1f', 'ms')}")]
    return rows


def _decimation_rows(d: dict | None) -> list[tuple[str, str]]:
    """The ``[output]`` table's decimation chain: its stages, then each output's figures."""
    if not d:
        return []
    stages = ", ".join(f"/{st['factor']} ({st['taps']} taps, {st['coef_bits']}-bit)"
                       for st in d["stages"])
    rows = [("output decimation chain",
             f"{d['phase']} phase: {stages}; {d['multiplies_per_input_sample']:.2f} multiplies "
             f"per loop sample")]
    rows += [(f"output at {o['rate_hz']} samples/s",
              f"group delay {o['group_delay_s'] * 1e3:.1f} ms, passband ripple "
              f"{o['passband_ripple_db']:.4f} dB p-p, stopband attenuation "
              f"{o['stopband_attenuation_db']:.1f} dB, words {o['output_format']}")
             for o in d["outputs"]]
    return rows


def _arch_rows(s: dict) -> list[dict]:
    a = s["architectures"]
    if not a:
        return []
    out = []
    for r in a["rows"]:
        out.append({"cells": [r["label"] + (" (configured)" if r["configured"] else ""),
                              f"{r['latency_cycles']} ({r['latency_ns']:.0f} ns)",
                              str(r["accel_latency_cycles"]), str(r["interval_cycles"]),
                              f"{r['pipeline_latency_cycles']} ({r['pipeline_latency_ns']:.0f} ns)",
                              f"{r['analog_delay_s']:.6g}", str(r["multipliers"]),
                              _f(r["DSP48E1"], "d"), _f(r["LUT"], "d"), _f(r["FF"], "d"),
                              _arrival(r.get("timing")), _yn(r["fits_device"])],
                    "state": _state(r["fits_device"]), "configured": r["configured"]})
    return out


def _arrival(t: dict | None) -> str:
    """A core's xc7 logic-only arrival (an estimate), or a dash."""
    if not t:
        return "-"
    return f"{1e9 / t['fmax_hz']:.2f} ns ({t['logic_levels']} levels)"


def _supervisor_rows(s: dict) -> list[list[str]]:
    """The configured core with the lock supervisor on and off."""
    return [[f"{_label(r)}, supervisor {'on' if r['supervisor'] else 'off'}",
             str(r["latency_cycles"]), str(r["interval_cycles"]), _f(r["DSP48E1"], "d"),
             _f(r["LUT"], "d"), _f(r["FF"], "d")]
            for r in (s["architectures"] or {}).get("supervisor", [])]


def _coefficient_rows(s: dict) -> list[list[str]]:
    """The configured core with constant and runtime coefficients (runtime designs only)."""
    rows = (s["architectures"] or {}).get("coefficients", [])
    if not any(r["configured"] and r["coefficients"] == "runtime" for r in rows):
        return []
    return [[f"{_label(r)}, {r['coefficients']} coefficients", str(r["latency_cycles"]),
             str(r["interval_cycles"]), str(r["multipliers"]), _f(r["DSP48E1"], "d"),
             _f(r["LUT"], "d"), _f(r["FF"], "d")] for r in rows]


def _label(r: dict) -> str:
    return "parallel" if r["architecture"] == "parallel" else f"serial, {r['lanes']} lanes"


def _cosim_rows(s: dict) -> list[dict]:
    c = s["cosim"]
    if not c:
        return []
    out = []
    for r in c["runs"]:
        fm = r["first_mismatch"]
        first = "-" if fm is None else (f"sample {fm['sample']}, {fm['node']}: expected "
                                        f"{fm['expected']}, got {fm['got']}")
        uart = "-" if "uart_frames" not in r else \
            f"{r['uart_frames']} frames, {r['uart_mismatches']} mismatches"
        out.append({"cells": [r["level"], r["backend"], str(r["samples"]),
                              f"{r['latency_cycles']} ({r['latency_ns']:.0f} ns)",
                              str(r["period_cycles"]), str(r["mismatches"]), uart,
                              str(r["saturation_events"]), first,
                              "bit-exact" if r["passed"] else "MISMATCH"],
                    "state": _state(r["passed"])})
    return out


def _paper_rows(s: dict) -> list[dict]:
    return [{"cells": [r["figure"], r["paper"], r["fbagen"] or "-",
                       {True: "yes", False: "no", None: "-"}[r["agrees"]], r["rule"]],
             "state": _state(r["agrees"])} for r in s["paper_vs_fbagen"]]


def _scenario_rows(s: dict) -> list[list[str]]:
    iu, du = s["design"]["units"]["input"], s["design"]["units"]["displacement"]
    rows = []
    for r in s["paper_scenarios"]:
        err = (f"{r['steady_state_error_db']:.1f} dB (steady state)"
               if "steady_state_error_db" in r else f"{r['rms_error']:.4g} {iu} RMS")
        rows.append([r["scenario"], _f(r["max_displacement"], ".3f", du),
                     _f(r["max_u"], ".3f", iu), err])
    return rows


def render_report(summary: dict, plots: dict[str, bytes]) -> str:
    """The HTML page of a build.

    Parameters
    ----------
    summary : dict
        :func:`fbagen.flow.summary_of`'s dictionary (``summary.json``).
    plots : dict
        ``bode``, ``squares``, ``sines`` and (when the design was quantised)
        ``error``: PNG bytes.
    """

    s = summary
    images = {k: data_uri(v) for k, v in sorted(plots.items())}
    return render("report.html.j2",
        s=s,
        sections=SECTIONS,
        badges=_badges(s),
        complete=s["verdict"]["complete"],
        refused=s["refused"],
        design_rows=_design_rows(s),
        fixed_rows=_fixed_rows(s),
        spec_rows=spec_rows(s.get("spec_sheet")),
        arch_rows=_arch_rows(s),
        arch_note=(s["architectures"] or {}).get("note", ""),
        supervisor_rows=_supervisor_rows(s),
        coefficient_rows=_coefficient_rows(s),
        cosim_rows=_cosim_rows(s),
        cosim_note=(s["cosim"] or {}).get("note") or "",
        cosim_waves=[{"level": r["level"], "file": r["wave"]}
                     for r in (s["cosim"] or {}).get("runs", []) if r.get("wave")],
        paper_rows=_paper_rows(s),
        scenario_rows=_scenario_rows(s),
        images=images,
        names={"error": ERROR, "error_def": ERROR_DEF, "ratio": RATIO,
               "f_hat_ratio": F_HAT_RATIO},
        files=[] if s["generate"] is None else s["generate"]["files"],
        top=None if s["generate"] is None else s["generate"]["top"],
    )
