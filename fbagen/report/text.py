"""Plain-text tables of ``fbagen simulate`` and ``fbagen compare``: every figure with its unit.

Each function takes the command's summary dictionary (the one ``--json``
prints) and returns text; it computes nothing. ASCII only, like the rest of
the CLI's text.
"""

from __future__ import annotations

from ..config import Scenario, ScenarioKind
from .names import ERROR_ASCII, ERROR_DEF_ASCII, bandwidth_name

__all__ = ["table", "scenario_text", "simulate_text", "compare_text", "design_margin_text"]


def scenario_text(sc: Scenario | None, unit: str, ascii: bool = False) -> str:
    """A scenario in words: ``budget: 2.5 g square at 100 Hz, 30 ms``."""
    if sc is None:
        return "scenario not recorded"
    kind = ScenarioKind(sc.kind)
    if kind in (ScenarioKind.SQUARE, ScenarioKind.SINE):
        what = f"{sc.amplitude:g} {unit} {kind.value} at {sc.frequency_hz:g} Hz"
    elif kind is ScenarioKind.STEP:
        what = f"{sc.amplitude:g} {unit} step at {sc.start_s * 1e3:g} ms"
    elif kind is ScenarioKind.CHIRP:
        what = f"{sc.amplitude:g} {unit} chirp {sc.f0_hz:g}-{sc.f1_hz:g} Hz"
    elif kind is ScenarioKind.NOISE:
        what = f"noise at {sc.asd:g} {unit}/{'rtHz' if ascii else '√Hz'}"
    else:
        what = f"samples of {sc.path}"
    return f"{sc.name}: {what}, {sc.duration_s * 1e3:g} ms"


def table(rows: list[tuple[str, str, str]], head: tuple[str, str, str] = ("quantity", "value",
                                                                          "unit")) -> str:
    """``rows`` of (quantity, value, unit) as aligned columns, values right-aligned."""
    rows = [head, *rows]
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    lines = [f"{q:<{w0}s}  {v:>{w1}s}  {u}".rstrip() for q, v, u in rows]
    lines.insert(1, "-" * max(len(line) for line in lines))
    return "\n".join(lines)


def _yn(v: bool) -> str:
    return "yes" if v else "NO"


def simulate_text(s: dict, sc: Scenario | None = None) -> str:
    """``fbagen simulate``'s summary: a header line and a table with units."""
    iu, du = s["units"]["input"], s["units"]["displacement"]
    conv = ", ".join(f"{name} {'quantised' if s[key] else 'ideal'}"
                     for name, key in (("ADC", "adc_quantized"), ("DAC", "dac_quantized")))
    what = s["scenario"] if sc is None else scenario_text(sc, iu, ascii=True)
    head = f"scenario {what}; {s['samples']} samples, {s['engine']} engine, {conv}"
    rows = [("max |X|, displacement", f"{s['max_displacement']:.4f}", du),
            ("max |U|, feedback", f"{s['max_u']:.4f}", iu),
            (f"measurement error {ERROR_ASCII}, RMS", f"{s['rms_error']:.5g}", iu),
            ("measurement error, max |e|", f"{s['max_error']:.5g}", iu),
            ("DAC saturated", str(s["dac_saturated_samples"]), "samples")]
    return head + "\n" + table(rows) + f"\n({ERROR_DEF_ASCII}, once the pipeline is full)"


def compare_text(s: dict, input_unit: str, band_hz: tuple[float, float],
                 level_db: float = -10.0, sc: Scenario | None = None) -> str:
    """``fbagen compare``'s summary: a header line and a table with units.

    ``band_hz`` is ``analysis.noise_band_hz``, the band of the in-band figures.
    """
    iu = input_unit
    lo, hi = band_hz
    what = s["scenario"] if sc is None else scenario_text(sc, iu, ascii=True)
    head = f"fixed against float, scenario {what}; {s['samples']} samples"
    bw = s["bandwidth_hz"]
    nf = s["noise_floor_ug_rthz"]
    nlo, nhi = nf["band_hz"]
    rows = [("one-step error of U, RMS", f"{s['rms_error_dac_lsb']:.4f}", "DAC LSB"),
            ("one-step error of U, RMS", f"{s['rms_error_g']:.4g}", iu),
            ("one-step error of U, max", f"{s['max_error_dac_lsb']:.4f}", "DAC LSB"),
            ("one-step error of U, max", f"{s['max_error_g']:.4g}", iu),
            ("one-step error ASD, per sample (open loop), 0-Nyquist",
             f"{s['one_step_error_asd_ug_rthz']:.4g}", "ug/rtHz"),
            (f"datapath rounding noise at U, closed loop, {lo:g}-{hi:g} Hz",
             f"{s['rounding_noise_asd_ug_rthz_in_band']:.4g}", "ug/rtHz"),
            (f"ADC quantisation floor at U, closed loop, {lo:g}-{hi:g} Hz",
             f"{s['adc_floor_ug_rthz_in_band']:.4g}", "ug/rtHz"),
            ("rounding noise vs ADC quantisation noise at U", f"{s['noise_ratio_db']:.1f}", "dB"),
            (f"{bandwidth_name(level_db, ascii=True)}, float", f"{bw['float']:.3f}", "Hz"),
            (f"{bandwidth_name(level_db, ascii=True)}, fixed", f"{bw['fixed']:.3f}", "Hz"),
            ("bandwidth change", f"{s['bandwidth_change_pct']:.4f}", "%"),
            ("overflow proved", _yn(s["overflow_proved"]), "")]
    rows += [(f"measurement error {ERROR_ASCII}, RMS, {k}", f"{v:.5g}", iu)
             for k, v in s["measurement_error_rms"].items()]
    rows += [(f"noise floor of U at zero input, {nlo:.3g}-{nhi:.3g} Hz, {k}", f"{v:.4g}",
              "ug/rtHz") for k, v in nf["measured"].items()]
    rows += [(f"noise floor of F_hat (accel words) at zero input, {nlo:.3g}-{nhi:.3g} Hz, "
              "fixed", f"{nf['measured_f_hat']:.4g}", "ug/rtHz")]
    rows += [(f"noise floor of U at zero input, {nlo:.3g}-{nhi:.3g} Hz, analytic (ADC)",
              f"{nf['analytic_adc']:.4g}", "ug/rtHz"),
             (f"noise floor of U at zero input, {nlo:.3g}-{nhi:.3g} Hz, analytic (ADC + "
              "rounding)", f"{nf['analytic_adc_and_rounding']:.4g}", "ug/rtHz"),
             ("zero-input limit cycle", str(s["limit_cycle_p2p_dac_lsb"]), "DAC LSB p-p")]
    sh = s["shock"]
    rec = sh["recovery_time_s"]
    rows += [(f"{sh['amplitude']:g} {iu} shock for {sh['duration_s'] * 1e3:g} ms: saturation "
              "events", str(sh["saturation_events"]), "events"),
             (f"{sh['amplitude']:g} {iu} shock: recovery", "never" if rec is None
              else f"{rec * 1e3:.2f}", "" if rec is None else "ms")]
    ev = s["saturation_events"]
    rows.append(("saturation events in the scenario", str(sum(ev.values())), "events"))
    rows += [(f"  of which at {k}", str(v), "events") for k, v in ev.items() if v]
    return head + "\n" + table(rows) + f"\n({ERROR_DEF_ASCII}; one-step error: the float " \
        "controller evaluated from the fixed controller's state on the same ADC code)"


def design_margin_text(s: dict) -> str:
    """The stability margins of ``fbagen design`` (its summary ``s``), one line each."""
    dm, pm = s.get("delay_margin_samples"), s.get("plant_margin_pct")
    if dm is None or pm is None:
        return "stability margins: none (the nominal loop is unstable)"

    def side(v, limit, unit):
        return f"{v:.2f}{unit}" + (" (search limit)" if v >= limit else "")

    lines = [f"delay margin (stable for a true delay off by): -{side(dm['minus'], dm['limit'], '')}"
             f" / +{side(dm['plus'], dm['limit'], '')} samples"]
    lines += ["plant margin (stable for a change of, one at a time): " + ", ".join(
        f"{k.replace('_', ' ')} -{side(m['minus'], m['limit'], '%')} / "
        f"+{side(m['plus'], m['limit'], '%')}" for k, m in pm.items())]
    return "\n".join(lines)
