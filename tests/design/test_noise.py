"""Noise of the readings: the analytic model against the quantised simulation.

The analytic spectra (white ADC/DAC errors through the linear loop) are
checked against Welch PSDs of the event-driven loop with the ADC and DAC
quantisers on; the -10 dB bandwidth is measured by sine fits in the same
quantised loop. Everything runs on ``examples/hardware.toml``, whose ADC range
and observer tuning come from :func:`fbagen.design.noise.sweep`.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

from fbagen.cli import main
from fbagen.config import AdcConfig, DacConfig, load_config
from fbagen.design import noise as nz
from fbagen.design.noise import sweeps as nz_sweep
from fbagen.design.analysis import bandwidth_hz, frequency_response, noise_response
from fbagen.design.observer import ObserverMode
from fbagen.design.synthesis import design_controller, make_loop
from fbagen.model import Hold
from fbagen.design.closed_loop import Engine, simulate
from fbagen.design.run import run_scenario, scenario_summary

ROOT = Path(__file__).resolve().parents[2]
HARDWARE_TOML = ROOT / "examples" / "hardware.toml"

#: Bands for comparing PSDs (12.2 Hz Welch bins): from the third bin up, because the
#: first two bins of a Hann-windowed estimate carry DC leakage, to near Nyquist.
BANDS = (37, 200, 400, 800, 1600, 3200, 6400, 12800, 25600, 49000)


@pytest.fixture(scope="module")
def hw_cfg():
    """``examples/hardware.toml`` with the paper's MPC weights and the ADC at +-50 um: the
    design the noise sweep tuned (README, the sweep's extract), before the robust retune
    (bench/retune_hardware.py); the sweep's figures below are of it."""
    cfg = load_config(HARDWARE_TOML)
    paper = load_config(ROOT / "examples" / "paper.toml")
    mpc = dataclasses.replace(cfg.mpc, q_state=paper.mpc.q_state, qf_state=paper.mpc.qf_state)
    return dataclasses.replace(cfg, mpc=mpc, adc=dataclasses.replace(cfg.adc, full_scale=50.0))


@pytest.fixture(scope="module")
def hw_file_cfg():
    """``examples/hardware.toml`` itself."""
    return load_config(HARDWARE_TOML)


@pytest.fixture(scope="module")
def hw_file_design(hw_file_cfg):
    """Its float design."""
    return design_controller(hw_file_cfg)


@pytest.fixture(scope="module")
def hw_design(hw_cfg):
    """Its float design (batch MPC gain, Kalman observer)."""
    return design_controller(hw_cfg)


@pytest.fixture(scope="module")
def hw_loop(hw_cfg, hw_design):
    """The quantised loop: 18-bit ADC with 1.5 LSB noise, 20-bit DAC, saturation."""
    return make_loop(hw_cfg, hw_design, quantized=True)


def band_db(freq, measured, analytic, lo, hi):
    """10 log10 of the band-averaged ratio measured / analytic."""
    m = (freq >= lo) & (freq < hi)
    assert m.sum() >= 2, (lo, hi)
    return 10 * np.log10(measured[m].mean() / analytic[m].mean())


# --------------------------------------------------------------------- the noise model

def test_converter_variances():
    adc = AdcConfig(bits=18, full_scale=25.0, noise_rms_lsb=1.5, quantize=True)
    lsb = 25.0 / 2 ** 17
    n = nz.adc_noise(adc)
    assert n.lsb == lsb
    assert n.var == pytest.approx(lsb ** 2 / 12 + (1.5 * lsb) ** 2, rel=1e-15)
    assert n.psd(1e-5) == pytest.approx(2e-5 * n.var, rel=1e-15)
    assert nz.adc_noise(dataclasses.replace(adc, quantize=False)).var == \
        pytest.approx((1.5 * lsb) ** 2)
    d = nz.dac_noise(DacConfig(bits=20, full_scale=16.0))
    assert d.var == pytest.approx((16.0 / 2 ** 19) ** 2 / 12)


def test_unit_conversion():
    assert nz.ug_per_unit("g") == 1e6
    assert nz.ug_per_unit("m/s^2") == pytest.approx(1e6 / 9.80665)
    with pytest.raises(ValueError, match="input unit"):
        nz.ug_per_unit("furlong")


def test_transfer_matches_noise_response(hw_loop):
    """The batched ADC-noise transfer is analysis.noise_response exactly."""
    f = np.array([0.0, 1.0, 37.0, 1000.0, 12345.0, 49000.0])
    h = nz.noise_transfer(hw_loop, f)
    ref = noise_response(hw_loop.linear(), f).response
    for k in ("U", "F_hat"):
        np.testing.assert_allclose(h[k][:, 0], ref[k][:, 0], rtol=1e-9)


def test_in_band_floor_is_lsb_over_static_gain(hw_cfg, hw_loop):
    """Below the bandwidth U/v -> 1/G(0): the floor is set by the LSB, not the observer."""
    num, den0 = 5.917e8, 2.495e6
    h = nz.noise_transfer(hw_loop, np.array([1.0]))
    assert abs(h["U"][0, 0]) == pytest.approx(den0 / num, rel=1e-3)
    p = nz.evaluate_point(hw_cfg, design_controller(hw_cfg))
    expected = np.sqrt(nz.adc_noise(hw_cfg.adc).psd(hw_cfg.t0)) * den0 / num * 1e6
    assert p.noise_floor_u_ug == pytest.approx(expected, rel=0.03)   # measured: -2.0 %


def test_kalman_shortcut_equals_design_controller(hw_cfg, hw_design):
    """The sweep's reuse of the MPC gain gives design_controller's observer gain."""
    pc = nz.point_config(hw_cfg, 1e-3, 50.0)
    ref = design_controller(pc)
    got = nz_sweep._kalman_design(pc, hw_design)
    np.testing.assert_allclose(got.observer_gain, ref.observer_gain, rtol=1e-10)
    np.testing.assert_allclose(got.gain, ref.gain, rtol=1e-10)


def test_error_spectrum_adds_signal_and_noise(hw_cfg, hw_loop):
    f = np.array([1.0, 100.0, 1000.0])
    an, dn = nz.adc_noise(hw_cfg.adc).psd(hw_cfg.t0), nz.dac_noise(hw_cfg.dac).psd(hw_cfg.t0)
    quiet = nz.measurement_error_spectrum(hw_loop, f, 0.0, an, dn)
    noise = nz.output_noise(hw_loop, f, an, dn)
    np.testing.assert_allclose(quiet.total, noise.psd("U"), rtol=1e-12)
    loud = nz.measurement_error_spectrum(hw_loop, f, lambda x: 1e-8 + 0 * x, an, dn,
                                         output="F_hat")
    fr = frequency_response(hw_loop.linear(), f).response
    np.testing.assert_allclose(loud.signal, np.abs(1 - fr["F_hat"][:, 0]) ** 2 * 1e-8,
                               rtol=1e-12)
    with pytest.raises(ValueError):
        nz.measurement_error_spectrum(hw_loop, f, 0.0, an, output="X")


# --------------------------------------------------------------------- against simulation

def test_quantised_noise_psd_matches_analytic(hw_cfg, hw_loop):
    """Acceptance: Welch PSDs of U and F_hat in the quantised loop, within 1.5 dB per band.

    Zero input; the 1.5 LSB ADC noise dithers the quantiser. 0.66 s of loop time,
    8192-sample segments. Measured over six seeds: within 0.85 dB in every band.
    """
    freq, psd = nz.simulated_noise_psd(hw_loop, 2 ** 16, nperseg=2 ** 13, seed=3)
    model = nz.loop_noise(hw_cfg, hw_loop, freq)
    for k in ("U", "F_hat"):
        errs = [band_db(freq, psd[k], model.psd(k), lo, hi) for lo, hi in zip(BANDS, BANDS[1:])]
        assert max(abs(e) for e in errs) < 1.5, (k, np.round(errs, 2))
        # The check can fail: a two-sided PSD (T0 sigma^2, off by 3 dB) would.
        half = [band_db(freq, psd[k], 0.5 * model.psd(k), lo, hi)
                for lo, hi in zip(BANDS, BANDS[1:])]
        assert min(abs(e) for e in half) > 1.5
    # The quoted in-band floor is the model's, RMS-averaged over the noise band.
    p = nz.evaluate_point(hw_cfg, design_controller(hw_cfg))
    band = np.linspace(*hw_cfg.analysis.noise_band_hz, 201)
    assert p.noise_floor_u_ug == pytest.approx(
        np.sqrt(np.mean(nz.loop_noise(hw_cfg, hw_loop, band).psd("U"))) * 1e6, rel=1e-3)


def test_undithered_adc_is_not_white(hw_cfg, hw_design):
    """Without ADC noise the quantiser at rest sits on one code: the white model is an
    upper bound, not a prediction (why the hardware example states its ADC noise)."""
    cfg = dataclasses.replace(hw_cfg, adc=dataclasses.replace(hw_cfg.adc, noise_rms_lsb=0.0))
    loop = make_loop(cfg, hw_design, quantized=True)
    freq, psd = nz.simulated_noise_psd(loop, 2 ** 14, nperseg=2 ** 12)
    model = nz.loop_noise(cfg, loop, freq)
    with np.errstate(divide="ignore"):
        assert band_db(freq, psd["U"], model.psd("U"), 100, 49000) < -20


def test_error_spectrum_matches_simulation_with_input(hw_cfg, hw_loop):
    """Measurement error under a white 3 ug/rtHz input plus the converters' noise.

    The input is white at the loop rate and linear between samples; compared up to
    5 kHz, where that interpolation changes the input PSD by < 0.1 dB, and from the
    third 12.2 Hz bin (the error vanishes at DC, so the first bins are all leakage).
    """
    rng = np.random.default_rng(7)
    n, asd = 2 ** 16, 3e-6
    s = rng.normal(0.0, asd * np.sqrt(0.5 / hw_cfg.t0), n + 1)
    f0, f1 = s[:-1, None], s[1:, None]
    v = rng.normal(0.0, hw_loop.adc.noise_rms, (n, 1))
    r = simulate(hw_loop, f0, f1, v, Engine.EVENT)
    skip = 1000
    errs = {"U": r.mu1[skip:, 0], "F_hat": r.f[skip:, 0] - r.f_hat[skip:, 0]}
    an, dn = nz.adc_noise(hw_cfg.adc).psd(hw_cfg.t0), nz.dac_noise(hw_cfg.dac).psd(hw_cfg.t0)
    for k, e in errs.items():
        freq, p = scipy.signal.welch(e, 1 / hw_cfg.t0, nperseg=2 ** 13)
        spec = nz.measurement_error_spectrum(hw_loop, freq, asd ** 2, an, dn, output=k)
        bands = (36, 200, 400, 800, 1600, 3200, 5000)
        db = [band_db(freq, p, spec.total, lo, hi) for lo, hi in zip(bands, bands[1:])]
        assert max(abs(x) for x in db) < 1.5, (k, np.round(db, 2))
    # Both parts matter in this test: at 10-100 Hz the ADC noise is the larger.
    spec = nz.measurement_error_spectrum(hw_loop, np.array([30.0, 1000.0]), asd ** 2, an, dn)
    assert spec.adc[0] > spec.signal[0] and spec.signal[1] > 10 * spec.adc[1]


@pytest.mark.parametrize("output", ["mu1", "F_hat"])
def test_quantised_bandwidth_matches_analytic(hw_cfg, hw_loop, output):
    """Acceptance: the -10 dB bandwidth measured from sine fits in the quantised loop
    (ADC quantisation and noise on, DAC quantised) agrees with the analytic one.

    Measured: 988.9 vs 988.4 Hz (U), 5633 vs 5605 Hz (F_hat).
    """
    lvl = hw_cfg.analysis.bandwidth_level_db
    ana = bandwidth_hz(hw_loop.linear(), output, lvl)
    meas = nz.measured_bandwidth_hz(hw_loop, ana, lvl, output=output)
    assert meas == pytest.approx(ana, rel=0.02)
    # The fitted error gain really crosses the level there (the fit can fail).
    below = nz.measured_error_gain(hw_loop, 0.7 * ana, output=output)
    above = nz.measured_error_gain(hw_loop, 1.4 * ana, output=output)
    assert 20 * np.log10(below) < lvl - 1 and 20 * np.log10(above) > lvl + 1


def test_quantised_bandwidth_other_point(hw_cfg, hw_design):
    """A slow observer and the paper's +-200 um range: bandwidth 795 Hz, also measured."""
    pc = nz.point_config(hw_cfg, 1e-3, 200.0)
    loop = make_loop(pc, nz_sweep._kalman_design(pc, hw_design), quantized=True)
    ana = bandwidth_hz(loop.linear())
    assert 780 < ana < 810
    assert nz.measured_bandwidth_hz(loop, ana) == pytest.approx(ana, rel=0.02)


# --------------------------------------------------------------------- sweep and choice

@pytest.fixture(scope="module")
def small_sweep(hw_cfg, hw_design):
    calls = []
    sw = nz.sweep(hw_cfg, [1e-2, 3e-2, 1e-1], [12.5, 25.0, 50.0], base=hw_design,
                  progress=lambda i, n, r: calls.append((i, n)))
    return sw, calls


def test_sweep_shape_and_physics(small_sweep):
    sw, calls = small_sweep
    assert calls == [(i, 9) for i in range(1, 10)]
    assert len(sw.rows) == 9 and all(r.stable for r in sw.rows)
    by = {(r.mu_step_std, r.adc_full_scale): r for r in sw.rows}
    for mu in (1e-2, 3e-2, 1e-1):
        # The in-band floor doubles with the full scale (it is the LSB) ...
        assert by[(mu, 50.0)].noise_floor_u_ug / by[(mu, 25.0)].noise_floor_u_ug == \
            pytest.approx(2.0, rel=0.01)
        # ... and the 2.5 g step rails a +-12.5 um ADC at every tuning.
        assert by[(mu, 12.5)].adc_rails
    for fs in (12.5, 25.0, 50.0):
        bws = [by[(mu, fs)].bandwidth_hz for mu in (1e-2, 3e-2, 1e-1)]
        noise = [by[(mu, fs)].rms_u_total_ug for mu in (1e-2, 3e-2, 1e-1)]
        assert bws == sorted(bws) and noise == sorted(noise)   # the trade-off
    assert sw.full_state_bandwidth_hz > max(r.bandwidth_hz for r in sw.rows)
    json.dumps(sw.as_json())


def test_hardware_example_is_the_chosen_point(hw_cfg, hw_design, small_sweep):
    """With the paper's weights, examples/hardware.toml's observer and ADC range then
    (mu_step_std 0.1, +-50 um) are what choose_point picks, and the sweep's figures for it
    are the design file's own (the MPC-gain shortcut changes nothing)."""
    sw, _ = small_sweep
    c = nz.choose_point(sw)
    assert (c.mu_step_std, c.adc_full_scale) == (hw_cfg.observer.mu_step_std,
                                                 hw_cfg.adc.full_scale)
    own = nz.evaluate_point(hw_cfg, hw_design)
    for k in ("bandwidth_hz", "bandwidth_f_hat_hz", "noise_floor_u_ug", "rms_u_total_ug",
              "step_max_displacement", "step_max_u"):
        assert getattr(own, k) == pytest.approx(getattr(c, k), rel=1e-6), k


def test_choose_point_rules(small_sweep):
    sw, _ = small_sweep
    strict = nz.ChoiceRule(adc_margin=100.0)
    assert nz.choose_point(sw, strict) is None
    # With no knee requirement the least broadband noise wins among the lowest floors.
    loose = nz.ChoiceRule(bandwidth_fraction=0.0)
    c = nz.choose_point(sw, loose)
    assert (c.mu_step_std, c.adc_full_scale) == (1e-2, 50.0)
    # An impossible knee falls back to the widest bandwidth.
    c = nz.choose_point(sw, nz.ChoiceRule(bandwidth_fraction=2.0))
    assert (c.mu_step_std, c.adc_full_scale) == (1e-1, 50.0)


# --------------------------------------------------------------------- the hardware example

def test_hardware_example_settings(hw_file_cfg, hw_file_design):
    hw_cfg, hw_design = hw_file_cfg, hw_file_design
    assert hw_cfg.hold is Hold.ZOH and hw_design.mode is ObserverMode.KALMAN
    assert hw_cfg.adc.bits == 18 and hw_cfg.adc.quantize and hw_cfg.adc.noise_rms_lsb > 0
    assert hw_cfg.dac.bits == 20
    paper = load_config(ROOT / "examples" / "paper.toml")
    assert [s.name for s in hw_cfg.scenarios] == [s.name for s in paper.scenarios]
    assert hw_cfg.mpc.horizon == paper.mpc.horizon == 500
    # Retuned for robustness (bench/retune_hardware.py): the paper's Q(1,1), Q(3,3) x 0.004.
    np.testing.assert_array_equal(hw_cfg.mpc.q_state, paper.mpc.q_state * 0.004)
    np.testing.assert_array_equal(hw_cfg.mpc.q_buffer, paper.mpc.q_buffer)
    np.testing.assert_array_equal(hw_cfg.mpc.r, paper.mpc.r)


def test_hardware_example_holds_a_2g5_square_without_railing(hw_file_cfg, hw_file_design):
    """The 2.5 g square wave, quantised: the ADC keeps >= 1.5x headroom, the DAC never
    saturates (measured with the retuned file: X peak 28.8 um of 70, U peak 4.6 g of 32)."""
    hw_cfg, hw_design = hw_file_cfg, hw_file_design
    run = run_scenario(hw_cfg, hw_design, hw_cfg.scenario("square_2g5"))
    s = scenario_summary(hw_cfg, run)
    assert s.engine is Engine.EVENT and s.adc_quantized and s.dac_quantized
    assert np.max(np.abs(run.result.y)) < hw_cfg.adc.full_scale / 1.5
    assert s.dac_saturated_samples == 0 and s.max_u < hw_cfg.dac.full_scale / 1.5


# --------------------------------------------------------------------- CLI

def paper_weights_toml(tmp_path):
    """examples/hardware.toml with the paper's MPC weights (as :func:`hw_cfg`), as a file.

    The retuned file's own loop (spectral radius 0.9606) is slower than the sweep's
    choice rule allows (0.95), so no point of its sweep is chosen.
    """
    text = HARDWARE_TOML.read_text()
    old = "q_state = [8.0e6, 0.0, 2.0e5]"
    assert old in text
    p = tmp_path / "hardware_paper_weights.toml"
    p.write_text(text.replace(old, "q_state = [2.0e9, 0.0, 5.0e7]"))
    return p


def test_cli_noise_json_and_plot(tmp_path, capsys):
    png = tmp_path / "t.png"
    rc = main(["noise", str(paper_weights_toml(tmp_path)), "--mu-steps", "3e-2",
               "--adc-full-scales", "50", "--json", "--plot", str(png)])
    out = capsys.readouterr()
    assert rc == 0, out.err
    d = json.loads(out.out)
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    assert d["chosen"]["adc_full_scale"] == 50.0
    des = d["design"]
    assert des["measured_bandwidth_hz"] == pytest.approx(des["bandwidth_hz"], rel=0.02)
    assert "fbagen: noise: noise sweep (1 mu_step_std x 1 ADC full scales) ..." in out.err
    assert "fbagen: noise: noise sweep (1 mu_step_std x 1 ADC full scales): done (" in out.err


def test_cli_noise_table(capsys, tmp_path):
    rc = main(["noise", str(paper_weights_toml(tmp_path)), "--mu-steps", "1e-2,3e-2",
               "--adc-full-scales", "12.5,50"])
    out = capsys.readouterr().out
    assert rc == 0
    assert out.count("\n| ") == 4 and "ADC RAILS" in out and "**chosen**" in out
    assert "measured in quantised simulation" in out


@pytest.mark.parametrize("flag,value", [("--mu-steps", "x"), ("--mu-steps", "1e-3,,2"),
                                        ("--adc-full-scales", "10,-5"),
                                        ("--adc-full-scales", "nan")])
def test_cli_noise_bad_lists(flag, value, capsys):
    rc = main(["noise", str(HARDWARE_TOML), flag, value])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.strip() == (f"fbagen: error: {flag} must be a comma-separated list of "
                           f"finite positive numbers, not {value!r}")
