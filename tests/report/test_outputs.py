"""What the outputs say: one name for the measurement error, readable figures, tables with units.

The fixed-point tests share one comparison of the hardware example on its
budget run (``compare_summary``, ~30 s).
"""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from fbagen import cli  # noqa: E402
from fbagen.cli import cached, fixed_commands  # noqa: E402
from fbagen.config import Scenario, load_config  # noqa: E402
from fbagen.design.synthesis import design_controller  # noqa: E402
from fbagen.fixed import pipeline  # noqa: E402
from fbagen.fixed import comparison as fixed_summary  # noqa: E402
from fbagen.fixed.compare import one_step_error, one_step_terms  # noqa: E402
from fbagen.fixed.linear import LinearLoop, LoopInput  # noqa: E402
from fbagen.report import names  # noqa: E402
from fbagen.report.build_plots import error_figure, scenarios_figure  # noqa: E402
from fbagen.report.panels import ASD_LABEL, band_rms  # noqa: E402
from fbagen.report.text import compare_text, scenario_text, simulate_text  # noqa: E402
from fbagen.model.truth import truth_plant  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "examples" / "paper.toml"
HARDWARE = ROOT / "examples" / "hardware.toml"

#: Other names the measurement error or its bandwidth went by (in user-facing text).
OLD_NAMES = ("|mu1/F|", "mu1/F", "(F - U(k-l))/F", "(F − U(k−l))/F",
             "(F &minus; U(k&minus;l))/F", "|1 - F_hat/F|", "(F - F_hat)/F")


# ------------------------------------------------------------------ 1. one name

def _user_facing_files() -> list[Path]:
    rep = ROOT / "fbagen" / "report"
    return [*sorted(rep.glob("*.py")), *sorted((ROOT / "fbagen" / "cli").glob("*.py")),
            *sorted((ROOT / "fbagen" / "build").glob("*.py")),
            ROOT / "hdl_templates" / "report.html.j2"]


@pytest.mark.parametrize("path", _user_facing_files(), ids=lambda p: p.name)
def test_no_other_name_for_the_measurement_error(path):
    text = path.read_text()
    if path.name == "names.py":        # the one definition explains the paper's name
        return
    for old in OLD_NAMES:
        assert old not in text, f"{path.name} still calls it {old!r}"


def test_readme_names_the_bandwidth_once():
    text = (ROOT / "README.md").read_text()
    assert names.ERROR_DEF in text and "|e/F|" in text
    # The paper's name appears only next to ours, never as a bandwidth of its own.
    for line in text.splitlines():
        if "μ1/F" in line:
            assert "e/F" in line or "paper" in line, line


def test_design_text_names_the_bandwidth(capsys):
    assert cli.main(["design", str(PAPER)]) == 0
    out = capsys.readouterr().out
    assert "-10 dB bandwidth of |e/F|, e(k) = F(k) - U(k-l): full state 1041.0 Hz" in out
    assert "mu1/F" not in out
    assert re.search(r"U peak \d+\.\d+ g \(", out)


def test_bandwidth_names():
    assert names.bandwidth_name(-10) == "−10 dB bandwidth of |e/F|"
    assert names.bandwidth_name(-10, ascii=True) == "-10 dB bandwidth of |e/F|"
    assert names.f_hat_bandwidth_name(-3, ascii=True) == "-3 dB bandwidth of |(F - F_hat)/F|"


# ------------------------------------------------------ 2. the error on its own axis

class _Run:
    def __init__(self, name, t, f, measured):
        self.name, self.t, self.f, self.measured = name, t, f, measured
        self.x = 0.1 * f


def test_scenarios_figure_draws_the_error_on_its_own_axis():
    t = np.arange(400) * 1e-5
    f = np.sin(2 * np.pi * 500 * t)
    m = np.concatenate([np.zeros(10), 0.99 * f[10:]])   # the aligned reading, 1 % low
    runs = [_Run("sine 500 Hz", t, f, m), _Run("copy", t, f, m)]
    fig = scenarios_figure(runs, "g", "um", "title", ell=10)
    try:
        axes = fig.axes
        assert len(axes) == 2 * len(runs) + 1
        for k in range(len(runs)):
            sig, err = axes[2 * k], axes[2 * k + 1]
            assert len(sig.lines) == 2                       # F and U(k-l)
            e = err.lines[0].get_ydata()
            assert np.all(np.isnan(e[:10]))                  # no reading yet
            np.testing.assert_allclose(e[10:], (f - m)[10:])
            assert err.get_ylabel() == "e (g)"
            # Its own scale: the error is 1 % of the input, and the axis shows it.
            lo, hi = err.get_ylim()
            assert hi - lo < 0.2 * (sig.get_ylim()[1] - sig.get_ylim()[0])
    finally:
        plt.close(fig)


# ------------------------------------------------------------- 3. readable spectra

def test_welch_asd_is_hann_windowed_and_averaged():
    fs, n = 1e5, 3000
    t = np.arange(n) / fs
    x = np.sin(2 * np.pi * 1234.5 * t)       # between bins
    f, a = fixed_summary.welch_asd(x, fs)
    assert len(f) == fixed_summary.SPECTRUM_SEGMENT // 2 + 1
    peak = np.argmax(a)
    # Bins 0-1 hold the window's own spectrum times each segment's removed mean.
    k = np.arange(len(a))
    far = (np.abs(k - peak) > 8) & (k >= 2)
    # Hann sidelobes decay fast: 8 bins away, 5e-4 of the peak (a rectangular
    # window leaves 5e-2 there).
    assert np.max(a[far]) < 2e-3 * a[peak]
    # White noise: the average of 4-5 segments scatters far less than one periodogram.
    rng = np.random.default_rng(1)
    _, w = fixed_summary.welch_asd(rng.normal(size=n), fs)
    assert np.std(w[1:-1] ** 2) / np.mean(w[1:-1] ** 2) < 0.6
    np.testing.assert_allclose(np.mean(w[1:-1] ** 2), 2 / fs, rtol=0.1)


# -------------------------------------------- the hardware example's comparison

@pytest.fixture(scope="module")
def hardware():
    cfg = load_config(HARDWARE)
    fd, err = pipeline.fixed_design(cfg, design_controller(cfg))
    s, data = fixed_summary.compare_summary(cfg, fd, pipeline.budget_scenario(cfg))
    return cfg, fd, err, s, data


def test_spectra_are_welch_averages(hardware):
    *_, data = hardware
    assert len(data.spectra) == 3
    for f, asd in data.spectra.values():
        assert len(f) == len(asd) == fixed_summary.SPECTRUM_SEGMENT // 2 + 1


def test_error_figure_axes_are_labelled_log_log(hardware):
    cfg, *_, s, data = hardware
    fig = error_figure(data, "g", cfg.analysis.noise_band_hz, s.measurement_error_rms)
    try:
        t_ax, asd_ax, spec_ax = fig.axes
        for ax in (asd_ax, spec_ax):
            assert ax.get_xscale() == ax.get_yscale() == "log"
            assert ax.get_ylabel() == ASD_LABEL == "ASD (µg/√Hz)"
        labels = [ln.get_label() for ln in spec_ax.lines]
        assert any("fixed: 0.536" in lb and "g RMS" in lb for lb in labels), labels
        # 6c: every panel of the figure names its scenario.
        what = scenario_text(data.scenario, "g")
        assert what == "budget: 2.5 g square at 100 Hz, 30 ms"
        for ax in (t_ax, asd_ax, spec_ax):
            assert what in ax.get_title()
    finally:
        plt.close(fig)


# ------------------------------------------- 4. the one-step error against the floor

def test_one_step_error_is_the_innovation_pair_and_its_rounding_is_below_the_floor(hardware):
    """The one-step error (0.218 DAC LSB RMS, max 0.96, inside the 0.5 budget) explained.

    The U row has the innovation as two large, nearly opposite coefficients,
    +41.83 on y and -41.77 on X_hat (per ADC LSB, to DAC LSB), each rounded
    to 2**-13 on its own (20-bit coefficients): their errors add (+1.24e-5,
    +5.6e-6), so the row carries 1.8e-5 DAC LSB per ADC LSB of X, a gain
    error proportional to the state, which the 2.5 g square (X to 54 000
    codes at +-70 um) turns into 0.22 LSB at the square's harmonics. With
    the paper's weights the pair's errors cancel (-5.4e-5, +5.2e-5), hence
    0.0135 there. It is deterministic, not noise: the old check ("through
    the loop below the ADC floor everywhere") held for the rounding, and
    still does; the coefficient part is held to its proved bound.
    """
    cfg, fd, err, s, data = hardware
    run = pipeline.run_fixed_scenario(cfg, fd, pipeline.budget_scenario(cfg), record_states=True)
    one = one_step_error(fd, run)
    np.testing.assert_array_equal(one.errors, err.errors)
    t = one_step_terms(fd, run, one)
    f_u = fd.datapath.fmt("u").frac_bits
    # Everything but the coefficient terms is the rounding of du: within half a U LSB.
    assert np.abs(t.rounding).max() <= 2.0 ** -(f_u + 1) * (1 + 1e-9)
    coef = np.sum(list(t.coefficient.values()), axis=0)
    pair = t.coefficient["xhat"] + t.coefficient["y_meas"]
    rms = lambda a: float(np.sqrt(np.mean(np.square(a))))         # noqa: E731
    assert 0.95 < rms(pair) / rms(coef) < 1.05                    # the pair is the cause
    assert rms(coef) > 10 * rms(t.rounding)
    # The computed bound (range proof): every sample within it.
    assert np.abs(one.errors).max() <= t.bound
    # The rounding through the same loop: below the ADC floor everywhere, and like
    # the analytic rounding of U's update (same loop, same place) within 2x.
    lq = LinearLoop(fd.datapath, truth_plant(cfg.plant, cfg.delay_s, cfg.t0), fd.adc_lsb,
                    fd.dac_lsb)
    to_ug = 1e6                                     # g -> ug
    f, closed = fixed_summary._asd(fixed_summary.one_step_through_loop(lq, t.rounding)
                                   * cfg.dac.lsb, cfg.rate_hz, to_ug)
    np.testing.assert_array_equal(f, data.psd_freq)
    assert np.all(closed[1:] < data.adc_floor_ug[1:])
    band = cfg.analysis.noise_band_hz
    ana = fixed_summary._output_asd(lq, f[1:], cfg, [(lq.input_index(LoopInput.OP, "u_next"),
                                                      4.0 ** -f_u / 12)]) * to_ug
    r = band_rms(f, closed, band)
    assert r < 0.25 * s.adc_floor_ug_rthz_in_band
    assert 0.5 < r / band_rms(f[1:], ana, band) < 2.0
    # The coefficient part is what lies above the floor at the harmonics (the symptom).
    assert band_rms(f, data.one_step_closed_ug, band) > s.adc_floor_ug_rthz_in_band


def test_one_step_through_loop_is_the_loop_response(hardware):
    cfg, fd, *_ = hardware
    lq = LinearLoop(fd.datapath, truth_plant(cfg.plant, cfg.delay_s, cfg.t0), fd.adc_lsb,
                    fd.dac_lsb)
    a, b, c, d = lq.matrices
    i = lq.input_index(LoopInput.OP, "u_next")
    j = lq.node_names.index(fd.datapath.output("dac"))
    impulse = np.zeros(40)
    impulse[0] = 1.0
    y = fixed_summary.one_step_through_loop(lq, impulse)
    expect = [d[j, i]] + [c[j] @ np.linalg.matrix_power(a, k - 1) @ b[:, i] for k in range(1, 40)]
    np.testing.assert_allclose(y, expect, atol=1e-12)
    assert y[0] == pytest.approx(1.0)       # the error is in this sample's DAC code


# ---------------------------------------------------------------- 5. tables with units

def _no_raw_floats(out: str) -> None:
    assert "{" not in out and "}" not in out, out
    assert not re.search(r"\d\.\d{8,}", out), out                  # no repr-length floats
    assert not re.search(r"^\w+: ", out, re.M), out                # no "key: value" dumps


def test_simulate_prints_a_table_with_units(capsys):
    assert cli.main(["simulate", str(HARDWARE), "--scenario", "square_0g5"]) == 0
    out = capsys.readouterr().out
    _no_raw_floats(out)
    assert out.startswith("scenario square_0g5: 0.5 g square at 10 Hz, 200 ms; 20000 samples")
    assert re.search(r"^quantity +value +unit$", out, re.M)
    assert re.search(r"^max \|X\|, displacement +\d+\.\d{4}  um$", out, re.M)
    assert re.search(r"^measurement error e = F - U\(k-l\), RMS +[\d.e-]+  g$", out, re.M)
    assert re.search(r"^DAC saturated +0  samples$", out, re.M)


def test_simulate_text_from_the_json_summary():
    s = {"scenario": "x", "kind": "step", "samples": 10, "engine": "event",
         "adc_quantized": False, "dac_quantized": True, "max_displacement": 1.23456789,
         "max_u": 2.0, "rms_error": 0.5, "max_error": 1.0, "dac_saturated_samples": 3,
         "units": {"input": "g", "displacement": "um"}}
    out = simulate_text(s, Scenario("x", "step", 0.01, amplitude=1.0, start_s=0.001))
    assert out.splitlines()[0] == ("scenario x: 1 g step at 1 ms, 10 ms; 10 samples, event "
                                   "engine, ADC ideal, DAC quantised")
    assert "1.2346  um" in out and "3  samples" in out


def test_compare_prints_a_table_with_units(hardware, capsys, monkeypatch):
    cfg, fd, err, s, data = hardware
    # The computation is the fixture's (the same call); the CLI's printing is under test.
    monkeypatch.setattr(cached, "fixed_design", lambda *_: (fd, err))
    monkeypatch.setattr(fixed_commands, "compare_summary", lambda *_, **__: (s, data))
    assert cli.main(["compare", str(HARDWARE)]) == 0
    out = capsys.readouterr().out
    _no_raw_floats(out)
    assert out == compare_text(s.as_json(), "g", cfg.analysis.noise_band_hz, -10.0,
                               pipeline.budget_scenario(cfg)) + "\n"
    assert out.startswith("fixed against float, scenario budget: 2.5 g square at 100 Hz, 30 ms")
    for pattern in (r"^one-step error of U, RMS +0\.2\d+  DAC LSB$",
                    r"^-10 dB bandwidth of \|e/F\|, fixed +60\d\.\d{3}  Hz$",
                    r"^ADC quantisation floor at U, closed loop, 1-100 Hz +[\d.]+  ug/rtHz$",
                    r"^zero-input limit cycle +\d+  DAC LSB p-p$",
                    r"^25 g shock: recovery +\d+\.\d\d  ms$",
                    r"^saturation events in the scenario +0  events$"):
        assert re.search(pattern, out, re.M), pattern


# ---------------------------------------------------------------- 6. stale numbers

def test_hardware_toml_comments_match_the_proof(hardware):
    cfg, fd, *_ = hardware
    text = HARDWARE.read_text()
    gap = r"\s*(?:#\s*)?"              # a comment may break the line anywhere
    m = re.search(rf"U can reach{gap}([\d.]+) g \(the peak gain{gap}from F to U is{gap}([\d.]+)",
                  text)
    assert m, "the [dac] comment no longer quotes the U bound"
    u = next(r for r in fd.proof if r.node == "u")
    bound_g = u.bound * fd.dac_lsb
    assert float(m.group(1)) == pytest.approx(round(bound_g, 1))
    assert float(m.group(2)) * fd.spec.input_full_scale == pytest.approx(bound_g, rel=0.03)
    margin = re.search(r"\+-32 g holds that with ([\d.]+)x margin", text)
    assert margin and float(margin.group(1)) == pytest.approx(32.0 / bound_g, abs=0.01)


def test_readme_intro_describes_the_whole_tool():
    intro = (ROOT / "README.md").read_text().split("## ")[0]
    assert "as the project grows" not in intro and "This release holds" not in intro
    for what in ("fixed point", "overflow proof", "Verilog", "bit-exact", "Verilator",
                 "Icarus", "fbagen build", "µg/√Hz"):
        assert what in intro, what


def test_the_report_lists_the_decimation_chain(hardware):
    """The build report's fixed-point rows name the [output] chain and each output's figures."""
    import dataclasses
    from fbagen.config import OutputSpec
    from fbagen.fixed.decimate_summary import decimation_summary
    from fbagen.report.html import _decimation_rows
    cfg, fd, *_ = hardware
    s = decimation_summary(dataclasses.replace(cfg, output=OutputSpec(rates_hz=(1000, 100))),
                           fd)
    rows = dict(_decimation_rows(s.as_json()))
    assert rows["output decimation chain"].startswith("linear phase: /10 (63 taps, 22-bit), ")
    assert rows["output at 100 samples/s"].startswith("group delay 339.7 ms, passband ripple ")
    assert _decimation_rows(None) == []
