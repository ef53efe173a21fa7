"""Closed-loop figures of the float designs against the ZOH truth plant.

Measured on the paper design (examples/paper.toml) when these tests were written:

=================================================  ==========================
full state, ramp model: spectral radius            0.92711
full state, ramp model: -10 dB bandwidth of mu1    1041.0 Hz (paper: ~1000 Hz)
full state, ZOH model: spectral radius             0.903367 (= design model)
Kalman, ramp model (vs ZOH truth): spectral radius 0.99884   (barely stable)
Kalman, ZOH model: spectral radius                 0.903367
controller alone, Kalman (ramp / ZOH): max |pole|  1.0923 / 1.0910
controller alone, full state (buffer + gain)       1.0972
full state, true delay -1 / +1 sample              1.0466 / 1.0422 (unstable)
2.5 g step, full state: max |X|, max |U|           11.43 um (paper: 60 um), 7.98 g
=================================================  ==========================
"""

import numpy as np
import pytest

from fbagen.config import Scenario
from fbagen.design.analysis import (bandwidth_hz, closed_loop_poles, controller_poles,
                                    delay_robustness, frequency_response, spectral_radius,
                                    step_metrics)
from fbagen.design.observer import ObserverMode
from fbagen.design.synthesis import make_loop
from fbagen.model import DelaySplit, Hold, discretise
from fbagen.design.closed_loop import Engine, simulate
from fbagen.design.stimuli import stimulus

FULL, KALMAN = ObserverMode.FULL_STATE, ObserverMode.KALMAN


def design_radius(design):
    """max |eig(E - G K)| of the design model closed by its own gain."""
    m = design.model
    return float(np.max(np.abs(np.linalg.eigvals(m.e - m.g @ design.gain))))


# ------------------------------------------------------------ acceptance 4

@pytest.mark.parametrize("delay_samples", [10.0, 9.4])
@pytest.mark.parametrize("mode", [FULL, KALMAN])
def test_zoh_design_model_is_the_truth_plant(designs, delay_samples, mode):
    """With hold ZOH the design model is exact, so the loop against the truth
    plant has the design model's poles (the observer's are faster: separation)."""
    cfg, design = designs.get(Hold.ZOH, mode, delay_samples)
    loop = designs.loop(Hold.ZOH, mode, delay_samples)
    assert loop.truth.delay.is_integer == (delay_samples == 10.0)
    assert spectral_radius(loop) == pytest.approx(design_radius(design), abs=1e-9)
    assert spectral_radius(loop) == pytest.approx(0.903367, abs=1e-6)


def test_ramp_design_model_is_not_the_truth_plant(designs):
    """The same check fails for the paper's ramp model: its closed loop differs."""
    _, design = designs.get(Hold.RAMP, FULL)
    assert design_radius(design) == pytest.approx(0.903471, abs=1e-6)
    assert spectral_radius(designs.loop(Hold.RAMP, FULL)) == pytest.approx(0.927110, abs=1e-6)


# ------------------------------------------------------------ the paper's figures (7)

def test_paper_bandwidth(designs):
    """Fig. 3: |mu1/F| below -10 dB up to about 1000 Hz (measured 1041.0 Hz)."""
    loop = designs.loop(Hold.RAMP, FULL)
    bw = bandwidth_hz(loop)
    assert 900 < bw < 1100
    assert bw == pytest.approx(1041.0, abs=1.0)
    fr = frequency_response(loop, np.array([0.5 * bw, bw, 1.5 * bw]))
    db = fr.db("mu1")
    assert db[0] < -10 and db[1] == pytest.approx(-10, abs=1e-4) and db[2] > -10


@pytest.mark.parametrize("hold, expected", [(Hold.RAMP, 868.1), (Hold.ZOH, 884.9)])
def test_observer_bandwidth(designs, hold, expected):
    """What the hardware gets: the Kalman loop loses ~15 % of the bandwidth."""
    assert bandwidth_hz(designs.loop(hold, KALMAN)) == pytest.approx(expected, abs=1.0)


def test_ramp_observer_against_zoh_plant_is_barely_stable(designs):
    """A Kalman filter on the paper's ramp model, run against a real (ZOH) DAC."""
    rho = spectral_radius(designs.loop(Hold.RAMP, KALMAN))
    assert 0.99 < rho < 1.0
    assert rho == pytest.approx(0.998840, abs=1e-5)


def test_zoh_observer_is_well_damped(designs):
    rho = spectral_radius(designs.loop(Hold.ZOH, KALMAN))
    assert rho < 0.95
    assert rho == pytest.approx(0.903367, abs=1e-6)


@pytest.mark.parametrize("hold, mode, expected", [
    (Hold.RAMP, KALMAN, 1.0923), (Hold.ZOH, KALMAN, 1.0910), (Hold.RAMP, FULL, 1.0972)])
def test_controller_alone_is_unstable(designs, hold, mode, expected):
    """The controller on its own (plant input held at zero) has poles outside the
    unit circle (the issue says about 1.1): only the plant stabilises it."""
    _, design = designs.get(hold, mode)
    mag = np.max(np.abs(controller_poles(design)))
    assert mag > 1.0
    assert mag == pytest.approx(expected, abs=1e-4)


def test_step_metrics(designs):
    """2.5 g step: the paper's Fig. 5 shows 60 um; this model gives 11.4 um.

    The feedback U overshoots 3.2 times the step (DESIGN fact 4, actuator
    headroom), which is why the DAC full scale (20 g) is well above 2.5 g.
    """
    m = step_metrics(designs.loop(Hold.RAMP, FULL), 2.5)
    assert m.max_displacement == pytest.approx(11.43, abs=0.01)
    assert m.max_u == pytest.approx(7.98, abs=0.01)
    assert m.u_overshoot_ratio == pytest.approx(m.max_u / 2.5)
    assert m.max_u < 20.0
    assert 0 < m.settling_time_s < 2e-3


# ------------------------------------------------------------ F_hat

@pytest.mark.parametrize("hold, delay_samples",
                         [(Hold.RAMP, 10.0), (Hold.ZOH, 10.0), (Hold.ZOH, 9.4), (Hold.RAMP, 9.4)])
def test_full_state_f_hat_is_exact(designs, hold, delay_samples):
    """With the true mu1, F_hat = U_ref + mu1 is F itself, at every frequency."""
    fr = frequency_response(designs.loop(hold, FULL, delay_samples),
                            np.array([1.0, 200.0, 2000.0, 20000.0]))
    np.testing.assert_allclose(fr.response["F_hat"][:, 0], 1.0, atol=1e-9)


@pytest.mark.parametrize("hold, bw_mu1, bw_f_hat", [(Hold.RAMP, 868.1, 1158.5),
                                                    (Hold.ZOH, 884.9, 1439.7)])
def test_observer_f_hat_widens_the_bandwidth(designs, hold, bw_mu1, bw_f_hat):
    loop = designs.loop(hold, KALMAN)
    b_mu1, b_fhat = bandwidth_hz(loop), bandwidth_hz(loop, "F_hat")
    assert b_fhat > 1.2 * b_mu1
    assert b_fhat == pytest.approx(bw_f_hat, abs=1.0)
    assert b_mu1 == pytest.approx(bw_mu1, abs=1.0)


def test_bandwidth_rejects_unknown_output(designs):
    with pytest.raises(ValueError, match="output must be"):
        bandwidth_hz(designs.loop(), "X")


# ------------------------------------------------------------ acceptance 3 (6)

def _fit_sine(y, t, f):
    """Least-squares ``y = a sin + b cos + c``; returns the phasor ``a + j b``."""
    w = 2 * np.pi * f * t
    basis = np.column_stack([np.sin(w), np.cos(w), np.ones_like(t)])
    (a, b, _), *_ = np.linalg.lstsq(basis, y, rcond=None)
    return a + 1j * b


SKIP, WINDOW = 2000, 4000      # 4000 samples = 1, 8 and 20 periods of 25, 200, 500 Hz


@pytest.mark.parametrize("freq", [25.0, 200.0, 500.0])
@pytest.mark.parametrize("hold, mode", [(Hold.RAMP, FULL), (Hold.ZOH, KALMAN)])
def test_simulated_sine_error_matches_analytic(designs, hold, mode, freq):
    """The sample-by-sample engine's steady-state mu1 = F - U(k-l) for a sine
    agrees with the analytic frequency response (0.5 dB, 2 degrees)."""
    cfg, _ = designs.get(hold, mode)
    loop = designs.loop(hold, mode)
    sc = Scenario(name="s", kind="sine", amplitude=1.0, frequency_hz=freq,
                  duration_s=(SKIP + WINDOW) * cfg.t0)
    f0, f1 = stimulus(sc, cfg.t0)
    res = simulate(loop, f0, f1, engine=Engine.EVENT)
    t = res.t[SKIP:]
    assert t.size == WINDOW and round(WINDOW * cfg.t0 * freq, 9) % 1 == 0
    sim = _fit_sine(res.mu1[SKIP:, 0], t, freq)
    analytic = frequency_response(loop, np.array([freq])).response["mu1"][0, 0]
    db = 20 * np.log10(abs(sim) / abs(analytic))
    assert abs(db) < 0.5
    assert abs(np.degrees(np.angle(sim / analytic))) < 2.0
    # The fit explains the signal: what is left is far below the error itself.
    resid = res.mu1[SKIP:, 0] - (sim.real * np.sin(2 * np.pi * freq * t)
                                 + sim.imag * np.cos(2 * np.pi * freq * t))
    assert np.std(resid) < 0.02 * abs(sim)


# ------------------------------------------------------------ delay robustness (8)

def _mismatch_radius(design, plant, truth_samples):
    """Independent route: the ZOH model with the true delay, closed by the gain.

    The full-state controller sees the true [X, X', mu1] and its own buffer
    U_hat(k-ld) .. U_hat(k-1). The ZOH model is the truth plant exactly
    (tests/model/test_discretise.py), so this small matrix, built from
    ``discretise`` alone, must have the loop's spectral radius.
    """
    ld, t0 = design.delay_samples, design.t0
    lt = truth_samples
    truth = discretise(plant, DelaySplit(lt, 0.0, t0), Hold.ZOH)
    big = max(lt, ld)
    nz = 3 + big
    m = np.zeros((nz, nz))
    # U_hat(k) = -K [alpha; U_hat(k-ld) .. U_hat(k-1)] as a row over [alpha; U_hat(k-big)..]
    k_row = np.zeros(nz)
    k_row[:3] = -design.gain[0, :3]
    k_row[3 + big - ld:] = -design.gain[0, 3:]
    m[:3, :3] = truth.a_hat
    for d in range(1, lt + 1):
        m[:3, 3 + big - d] += truth.taps[d][:, 0]
    m[:3] += np.outer(truth.taps[0][:, 0], k_row)
    for j in range(big - 1):
        m[3 + j, 4 + j] = 1.0
    m[-1] = k_row
    return float(np.max(np.abs(np.linalg.eigvals(m))))


def test_delay_robustness_half_samples(designs):
    """A half-sample shorter delay already destabilises the paper's full-state design
    (the idealised mu1 sample then falls on the other side of a DAC update)."""
    cfg, design = designs.get(Hold.RAMP, FULL)
    rows = delay_robustness(lambda tau: make_loop(cfg, design, quantized=False, truth_delay_s=tau),
                            cfg.delay_s, cfg.t0, 1)
    by_off = {r.offset_samples: r.stable for r in rows}
    assert by_off == {-1.0: False, -0.5: False, 0.0: True, 0.5: True, 1.0: False}


def test_delay_robustness_paper_design(designs):
    """True delay = design +- 1 sample destabilises the paper's full-state design.

    This is a property of the design, not of the simulator: the controller alone
    has poles at |z| = 1.097 (see above) and the mismatched loop's unstable pair
    sits near z = -1 (a ~45 kHz oscillation of the delay buffer). Two independent
    routes agree with ``delay_robustness``: the ZOH model closed by the gain, and
    the growth rate of a simulated perturbation.
    """
    cfg, design = designs.get(Hold.RAMP, FULL)
    rows = delay_robustness(lambda tau: make_loop(cfg, design, quantized=False, truth_delay_s=tau),
                            cfg.delay_s, cfg.t0, 1, step=1.0)
    by_off = {r.offset_samples: r for r in rows}
    assert sorted(by_off) == [-1, 0, 1]
    assert by_off[0].stable and by_off[0].spectral_radius == pytest.approx(0.927110, abs=1e-6)
    assert not by_off[-1].stable and not by_off[1].stable
    assert by_off[-1].spectral_radius == pytest.approx(1.04657, abs=1e-4)
    assert by_off[1].spectral_radius == pytest.approx(1.04219, abs=1e-4)
    for off in (-1, 0, 1):
        assert _mismatch_radius(design, cfg.plant, 10 + off) == pytest.approx(
            by_off[off].spectral_radius, abs=1e-9)


def test_delay_mismatch_growth_matches_spectral_radius(designs):
    """Simulate a 1e-9 g step with the true delay one sample longer: the response
    grows at the predicted rate rho = 1.0422 per sample.

    The unstable poles form a ring (|z| = 1.0422, 1.0421, 1.0419, 1.0414 at
    different angles), so the envelope beats; the growth rate is the slope of
    log(window maximum) fitted over 30 windows of 100 samples, after 1000.
    """
    cfg, design = designs.get(Hold.RAMP, FULL)
    loop = make_loop(cfg, design, quantized=False, truth_delay_s=cfg.delay_s + cfg.t0)
    rho = spectral_radius(loop)
    assert loop.truth.delay.samples == 11
    n, w, skip = 4000, 100, 1000
    f = np.full((n, 1), 1e-9)
    x = np.abs(simulate(loop, f, f, engine=Engine.EVENT).x[skip:, 0])
    peaks = np.log(x.reshape(-1, w).max(axis=1))
    growth = np.exp(np.polyfit(np.arange(peaks.size) * w, peaks, 1)[0])
    assert growth == pytest.approx(rho, abs=1e-3)
    assert peaks[-1] - peaks[0] > np.log(1e40)


@pytest.mark.parametrize("hold, mode, expected", [
    (Hold.RAMP, KALMAN, {-1: 1.06136, 0: 0.99884, 1: 0.98881}),
    (Hold.ZOH, KALMAN, {-1: 1.03606, 0: 0.90337, 1: 1.02644})])
def test_delay_robustness_observer_designs(designs, hold, mode, expected):
    """Recorded: the ramp-model Kalman loop happens to be stable at +1 sample
    (the ramp model lags the ZOH plant), the ZOH one is not; neither survives -1."""
    cfg, design = designs.get(hold, mode)
    rows = delay_robustness(lambda tau: make_loop(cfg, design, quantized=False, truth_delay_s=tau),
                            cfg.delay_s, cfg.t0, 1, step=1.0)
    got = {r.offset_samples: r.spectral_radius for r in rows}
    assert got == pytest.approx(expected, abs=1e-4)


def test_closed_loop_poles_are_the_lti_poles(designs):
    loop = designs.loop(Hold.ZOH, FULL)
    poles = closed_loop_poles(loop)
    assert np.max(np.abs(poles)) == pytest.approx(spectral_radius(loop))
    # Loop state: x (2) + DAC history (11) + controller (3 + 10 + 1).
    assert poles.size == 27
