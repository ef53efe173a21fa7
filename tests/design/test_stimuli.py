"""Stimuli: the paper's squares and sines, steps, chirps, noise at an ASD, CSV files."""

import numpy as np
import pytest
import scipy.signal

from fbagen.config import Scenario
from fbagen.errors import ConfigError
from fbagen.design.stimuli import adc_noise, n_samples, stimulus

T0 = 1e-5
FS = 1 / T0


@pytest.mark.parametrize("amplitude, freq", [(0.5, 10.0), (2.5, 10.0), (1.0, 1000.0)])
def test_square_is_rectangular_between_zero_and_amplitude(amplitude, freq):
    sc = Scenario(name="sq", kind="square", amplitude=amplitude, frequency_hz=freq,
                  duration_s=2 / freq)
    f0, f1 = stimulus(sc, T0)
    v = f0[:, 0]
    half = int(round(0.5 / (freq * T0)))
    assert v.size == 4 * half
    np.testing.assert_array_equal(f0, f1)                 # piecewise constant
    assert set(np.unique(v)) == {0.0, amplitude}
    # High first, then low, each for exactly half a period: four flat runs.
    np.testing.assert_array_equal(v, np.tile(np.repeat([amplitude, 0.0], half), 2))
    assert np.count_nonzero(np.diff(v)) == 3
    assert v.mean() == pytest.approx(amplitude / 2)


def test_sine_samples_and_period_end_values():
    sc = Scenario(name="s", kind="sine", amplitude=0.7, frequency_hz=200.0, duration_s=0.01)
    f0, f1 = stimulus(sc, T0)
    k = np.arange(1000)
    np.testing.assert_allclose(f0[:, 0], 0.7 * np.sin(2 * np.pi * 200 * k * T0), atol=1e-14)
    np.testing.assert_allclose(f1[:, 0], 0.7 * np.sin(2 * np.pi * 200 * (k + 1) * T0), atol=1e-14)


def test_step_starts_on_the_nearest_sample():
    sc = Scenario(name="st", kind="step", amplitude=-2.5, start_s=1.00004e-3, duration_s=2e-3)
    f0, f1 = stimulus(sc, T0)
    assert f0.shape == (200, 1)
    np.testing.assert_array_equal(f0[:100, 0], 0.0)
    np.testing.assert_array_equal(f0[100:, 0], -2.5)
    np.testing.assert_array_equal(f0, f1)


def test_chirp_is_a_linear_sweep_from_zero_phase():
    sc = Scenario(name="c", kind="chirp", amplitude=1.5, f0_hz=10.0, f1_hz=2000.0,
                  duration_s=0.2)
    f0, _ = stimulus(sc, T0)
    t = np.arange(f0.shape[0]) * T0
    phase = 2 * np.pi * (10.0 * t + (2000.0 - 10.0) * t ** 2 / (2 * 0.2))
    np.testing.assert_allclose(f0[:, 0], 1.5 * np.sin(phase), atol=1e-9)
    assert f0[0, 0] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("band", [(50.0, 500.0), (500.0, 5000.0), (5000.0, 45000.0)])
def test_noise_has_the_configured_asd(band):
    """One-sided ASD 1e-4 g/sqrt(Hz) (the paper scenario), measured by Welch."""
    asd = 1e-4
    sc = Scenario(name="n", kind="noise", asd=asd, seed=1, duration_s=0.5)
    f0, f1 = stimulus(sc, T0)
    np.testing.assert_array_equal(f0, f1)
    freq, psd = scipy.signal.welch(f0[:, 0], fs=FS, nperseg=4096)
    sel = (freq >= band[0]) & (freq <= band[1])
    assert np.sqrt(np.mean(psd[sel])) == pytest.approx(asd, rel=0.10)
    # Over the whole band (~1800 Welch bins) the estimate is far tighter: 0.995.
    wide = (freq >= 50.0) & (freq <= 45000.0)
    assert np.sqrt(np.mean(psd[wide])) == pytest.approx(asd, rel=0.02)
    # Reproducible from the seed, different for another seed.
    again, _ = stimulus(sc, T0)
    np.testing.assert_array_equal(again, f0)
    other, _ = stimulus(Scenario(name="n", kind="noise", asd=asd, seed=2, duration_s=0.5), T0)
    assert not np.array_equal(other, f0)


def test_csv_is_interpolated_to_the_loop_rate(tmp_path):
    """A 1 kHz file, column 1, read at the 100 kHz loop rate and held after its end."""
    values = np.array([0.0, 1.0, 3.0, -2.0])
    rows = "\n".join(f"{i},{v}" for i, v in enumerate(values))
    (tmp_path / "accel.csv").write_text("# index, acceleration in g\n" + rows + "\n")
    sc = Scenario(name="f", kind="csv", path="accel.csv", column=1, sample_rate_hz=1000.0,
                  duration_s=5e-3)
    f0, f1 = stimulus(sc, T0, base_dir=tmp_path)
    assert f0.shape == (500, 1)
    t_file = np.arange(4) / 1000.0
    t = np.arange(501) * T0
    expected = np.interp(t, t_file, values)
    np.testing.assert_allclose(f0[:, 0], expected[:-1], atol=1e-15)
    np.testing.assert_allclose(f1[:, 0], expected[1:], atol=1e-15)
    assert f0[50, 0] == pytest.approx(0.5)                # halfway between 0 and 1
    assert f0[250, 0] == pytest.approx(0.5)               # halfway between 3 and -2
    np.testing.assert_array_equal(f0[300:, 0], -2.0)      # held after the last sample
    # An absolute path works as well, and a too-large column is a ConfigError.
    abs_sc = Scenario(name="f", kind="csv", path=str(tmp_path / "accel.csv"), column=1,
                      sample_rate_hz=1000.0, duration_s=5e-3)
    np.testing.assert_array_equal(stimulus(abs_sc, T0)[0], f0)
    with pytest.raises(ConfigError, match="column must be below 2"):
        stimulus(Scenario(name="f", kind="csv", path="accel.csv", column=2,
                          sample_rate_hz=1000.0, duration_s=5e-3), T0, base_dir=tmp_path)
    with pytest.raises(ConfigError, match="cannot read CSV"):
        stimulus(Scenario(name="f", kind="csv", path="missing.csv", sample_rate_hz=1000.0,
                          duration_s=5e-3), T0, base_dir=tmp_path)


def test_stimulus_goes_to_its_axis():
    sc = Scenario(name="s", kind="sine", amplitude=1.0, frequency_hz=100.0, duration_s=1e-3,
                  axis=1)
    f0, f1 = stimulus(sc, T0, n_axes=3)
    assert f0.shape == f1.shape == (100, 3)
    np.testing.assert_array_equal(f0[:, [0, 2]], 0.0)
    assert np.max(np.abs(f0[:, 1])) > 0.5


def test_n_samples():
    assert n_samples(Scenario(name="a", kind="step", duration_s=0.2), T0) == 20000
    assert n_samples(Scenario(name="a", kind="step", duration_s=1e-9), T0) == 1


def test_adc_noise():
    sc = Scenario(name="n", kind="noise", seed=3, duration_s=1.0)
    np.testing.assert_array_equal(adc_noise(sc, 100, 2, 0.0), 0.0)
    v = adc_noise(sc, 200000, 2, 0.25)
    assert v.shape == (200000, 2)
    assert np.std(v) == pytest.approx(0.25, rel=0.01)
    assert abs(np.mean(v)) < 0.01 * 0.25
    np.testing.assert_array_equal(adc_noise(sc, 200000, 2, 0.25), v)
