"""The spec sheet's measurements (fbagen.fixed.specsheet), on figures; the clip on the design."""

import math

import numpy as np
import pytest

from fbagen.fixed.specsheet import _bisect, _clean, allan_deviation, half_octave_rms
from fbagen.report.spec import spec_rows


def test_the_allan_deviation_of_white_noise_falls_as_one_over_root_tau():
    y = np.random.default_rng(1).normal(0.0, 2.0, 1 << 16)
    tau, dev = allan_deviation(y, 1e-5)
    np.testing.assert_allclose(tau[:4], [1e-5, 2e-5, 4e-5, 8e-5])
    assert tau[-1] == pytest.approx((1 << 14) * 1e-5)
    np.testing.assert_allclose(dev[:6], 2.0 / np.sqrt(2.0 ** np.arange(6)), rtol=0.03)


def test_the_allan_deviation_of_a_constant_is_zero_and_of_a_step_is_known():
    assert np.all(allan_deviation(np.full(64, 3.0), 1.0)[1] == 0)
    y = np.r_[np.zeros(8), np.ones(8)]          # m = 1: one difference of 1 among 15
    assert allan_deviation(y, 1.0)[1][0] == pytest.approx(math.sqrt(0.5 / 15))


def test_half_octave_rms_of_a_flat_psd():
    f = np.arange(0, 1000.0, 0.5)
    bands = half_octave_rms(f, np.full(f.size, 4.0), 10.0, 100.0)
    assert [round(b["center_hz"], 3) for b in bands][:3] == [10.0, 14.142, 20.0]
    for b in bands:      # sqrt(S * width), the width of [fc 2^-1/4, fc 2^1/4), 0.5 Hz bins
        width = b["center_hz"] * (2 ** 0.25 - 2 ** -0.25)
        assert b["rms"] == pytest.approx(math.sqrt(4.0 * width), rel=0.05)


def test_the_bisection_finds_the_edge():
    assert _bisect(lambda a: a <= 7.3, 2.5, 0.01) == pytest.approx(7.3, rel=0.01)
    assert _bisect(lambda a: a <= 7.3, 2.5, 0.01) <= 7.3
    assert _bisect(lambda a: a <= 1.0, 2.5, 0.01) == pytest.approx(1.0, rel=0.01)


def test_the_clip_criterion_on_the_design(hw):
    """A slow DC input at half the DAC's full scale runs clean; past the full scale it clips."""
    cfg, _, fd, _, _ = hw
    n = 1500
    ramp = np.concatenate([0.5 - 0.5 * np.cos(np.pi * np.arange(500) / 500), np.ones(n - 500)])
    noise = np.random.default_rng(3).normal(0.0, cfg.adc.noise_rms_lsb * cfg.adc.lsb, n)
    assert _clean(cfg, fd, 0.5 * cfg.dac.full_scale * ramp, noise)
    assert not _clean(cfg, fd, 1.1 * cfg.dac.full_scale * ramp, noise)


def test_the_report_rows_of_a_summary():
    sp = {"unit": "g",
          "clip_level": {"dc": 31.9, "sine_200hz_amplitude": 31.2, "sine_200hz_rms": 22.1,
                         "bisection_tolerance": 0.02, "criterion": "no saturation"},
          "noise_floor": {"band_hz": [18.3, 100.0], "asd_ug_rthz_in_band": 0.011,
                          "rms_in_band": 1e-7, "rms_0_to_nyquist": 0.029,
                          "half_octave_rms": [{"center_hz": 20.0, "rms": 3e-8}]},
          "dynamic_range_db": {"in_band": 167.1, "full_band": 57.7},
          "bandwidth_hz": {"u": 993.9, "f_hat": None, "level_db": -10.0},
          "recovery": None,
          "allan": {"min_adev": 2e-6, "min_tau_s": 0.16, "samples": 65536,
                    "paper_output_stability": 8.67e-5, "note": "white; paper"}}
    rows = dict(spec_rows(sp))
    assert rows["dynamic range (clip rms / noise rms)"] == \
        "167.1 dB in band, 57.7 dB 0 to Nyquist"
    assert "not reproduced" in rows["zero-input output stability (Allan deviation)"]
    assert spec_rows(None) == []
