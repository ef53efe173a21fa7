"""Closed-loop engines (LTI vs sample-by-sample), lifted simulation, multi-axis."""

import copy
import tomllib

import numpy as np
import pytest

from fbagen.config import Scenario, parse_config
from fbagen.design.analysis import spectral_radius
from fbagen.design.gains import batch_gain, riccati_gain
from fbagen.design.observer import ObserverMode
from fbagen.design.synthesis import design_controller, make_loop, weights
from fbagen.model import Hold
from fbagen.design.closed_loop import (OUTPUTS, DacModel, Engine, Loop, lifted_lsim,
                                    simulate)
from fbagen.design.stimuli import stimulus

FULL, KALMAN = ObserverMode.FULL_STATE, ObserverMode.KALMAN
FIELDS = ("x", "dx", "u", "mu1", "f_hat", "y")


def assert_same_outputs(a, b, rtol=1e-9):
    """Every output group equal to ``rtol`` of its own peak."""
    for name in FIELDS:
        xa, xb = getattr(a, name), getattr(b, name)
        scale = max(np.max(np.abs(xb)), 1e-300)
        np.testing.assert_allclose(xa, xb, rtol=rtol, atol=rtol * scale, err_msg=name)


# ------------------------------------------------------------ acceptance 5: engines

STIMULI = {
    "sine": Scenario(name="sine", kind="sine", amplitude=1.0, frequency_hz=500.0,
                     duration_s=0.03),
    "square": Scenario(name="square", kind="square", amplitude=0.5, frequency_hz=100.0,
                       duration_s=0.03),
}


@pytest.mark.parametrize("stim", sorted(STIMULI))
@pytest.mark.parametrize("delay_samples", [10.0, 9.4])
@pytest.mark.parametrize("hold, mode", [(Hold.RAMP, FULL), (Hold.ZOH, FULL),
                                        (Hold.RAMP, KALMAN), (Hold.ZOH, KALMAN)])
def test_lti_engine_equals_event_engine(designs, stim, delay_samples, hold, mode):
    cfg, _ = designs.get(hold, mode, delay_samples)
    loop = designs.loop(hold, mode, delay_samples)
    f0, f1 = stimulus(STIMULI[stim], cfg.t0)
    assert f0.shape == (3000, 1)
    ev = simulate(loop, f0, f1, engine=Engine.EVENT)
    lti = simulate(loop, f0, f1, engine=Engine.LTI)
    assert (ev.engine, lti.engine) == (Engine.EVENT, Engine.LTI)
    assert_same_outputs(lti, ev)
    assert np.max(np.abs(ev.x)) > 1e-3                        # the loop was exercised
    if mode is FULL:
        # The full-state reading F_hat = U_ref + mu1 is F (sim/closed_loop.py fix).
        np.testing.assert_allclose(ev.f_hat, f0, rtol=0, atol=1e-12)
    else:
        assert np.max(np.abs(ev.f_hat - f0)) > 1e-4


def test_auto_engine_choice(designs):
    cfg, design = designs.get()
    f = np.full((400, 1), 2.5)
    assert simulate(designs.loop(), f, f).engine is Engine.LTI
    assert simulate(make_loop(cfg, design, quantized=True), f, f).engine is Engine.EVENT


def test_auto_engine_falls_back_when_the_dac_saturates(designs):
    """A 2.5 g step needs U = 8 g (overshoot); with a 5 g DAC the LTI run would
    exceed full scale, so AUTO reruns it sample by sample, saturated."""
    base = designs.loop()
    loop = Loop(base.design, base.truth, base.adc,
                DacModel(bits=20, full_scale=5.0, quantize=False, saturate=True))
    f = np.full((1000, 1), 2.5)
    res = simulate(loop, f, f)
    assert res.engine is Engine.EVENT
    assert np.max(np.abs(res.u)) == pytest.approx(5.0)
    lin = simulate(base, f, f)
    assert np.max(np.abs(lin.u)) == pytest.approx(7.98, abs=0.01)


def test_zero_input_gives_zero_output(designs):
    res = simulate(designs.loop(Hold.ZOH, KALMAN), np.zeros((300, 1)), np.zeros((300, 1)))
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(res, name), 0.0)
    assert len(OUTPUTS) == len(FIELDS)


# ------------------------------------------------------------ lifted_lsim

def naive_lsim(a, b, c, d, w, s0):
    s = s0.copy()
    out = np.empty((w.shape[0], c.shape[0]))
    for k in range(w.shape[0]):
        out[k] = c @ s + d @ w[k]
        s = a @ s + b @ w[k]
    return out


@pytest.mark.parametrize("block", [1, 7, 64, 100, 250, 400])
def test_lifted_lsim_equals_per_sample_recursion(block, rng, random_stable):
    """250 samples: not a multiple of 7, 64, 100 or 400, a multiple of 1 and 250."""
    ns, nw, ny, n = 6, 2, 3, 250
    a = random_stable(rng, ns, 0.97)
    b, c, d = rng.normal(size=(ns, nw)), rng.normal(size=(ny, ns)), rng.normal(size=(ny, nw))
    w = rng.normal(size=(n, nw))
    s0 = rng.normal(size=ns)
    ref = naive_lsim(a, b, c, d, w, s0)
    np.testing.assert_allclose(lifted_lsim(a, b, c, d, w, s0, block=block), ref,
                               rtol=1e-10, atol=1e-10 * np.max(np.abs(ref)))
    np.testing.assert_allclose(lifted_lsim(a, b, c, d, w, None, block=block),
                               naive_lsim(a, b, c, d, w, np.zeros(ns)),
                               rtol=1e-10, atol=1e-10 * np.max(np.abs(ref)))


# ------------------------------------------------------------ acceptance 9: multi-axis

def two_axis_data(paper_toml, coupling, q_state=None, method="riccati", horizon=500):
    """A 2-axis M, C, K plant: two copies of eq. (24) coupled symmetrically
    through the stiffness and the damping by the fraction ``coupling``."""
    with open(paper_toml, "rb") as fh:
        data = tomllib.load(fh)
    single = parse_config(copy.deepcopy(data)).plant
    m, c, k = single.mass[0, 0], single.damping[0, 0], single.stiffness[0, 0]
    data["plant"] = {
        "mass": [[m, 0.0], [0.0, m]],
        "damping": [[c, coupling * c], [coupling * c, c]],
        "stiffness": [[k, coupling * k], [coupling * k, k]],
        "delay_s": 1e-4,
    }
    # Q per axis, in the state order [X0, X1, X'0, X'1, mu1_0, mu1_1].
    data["mpc"]["q_state"] = q_state or [2e9, 2e9, 0.0, 0.0, 5e7, 5e7]
    data["mpc"]["method"] = method
    data["mpc"]["horizon"] = horizon
    data["scenario"] = [{"name": "sine_axis1", "kind": "sine", "amplitude": 1.0,
                         "frequency_hz": 200.0, "duration_s": 0.01, "axis": 1}]
    return data


@pytest.fixture(scope="module")
def coupled(paper_toml):
    # N = 200 rather than 500: the 2-axis batch problem is 8x the work of the
    # paper's (3.4 s at N = 500) and the gain has converged by N = 200 anyway.
    cfg = parse_config(two_axis_data(paper_toml, 0.2, method="batch", horizon=200))
    return cfg, design_controller(cfg)


def test_two_axis_coupled_batch_equals_riccati(coupled):
    cfg, design = coupled
    assert cfg.plant.n_axes == 2 and cfg.mpc.horizon == 200
    assert design.gain.shape == (2, 6 + 2 * 10)
    q, r, qf = weights(cfg, 10)
    e, g = design.model.e, design.model.g
    kr = riccati_gain(e, g, q, r, qf, 200)
    assert np.max(np.abs(design.gain - kr)) / np.max(np.abs(kr)) <= 1e-9
    # Coupled: each axis's control uses the other axis's states.
    assert np.max(np.abs(design.gain[0, [1, 3, 5]])) > 1e-3 * np.max(np.abs(design.gain[0]))
    kb5 = batch_gain(e, g, q, r, qf, 14)
    assert np.max(np.abs(kb5 - riccati_gain(e, g, q, r, qf, 14))) <= 1e-9 * np.max(np.abs(kb5))


def test_two_axis_coupled_loop(coupled):
    cfg, design = coupled
    loop = make_loop(cfg, design, quantized=False)
    rho = spectral_radius(loop)
    assert rho < 1
    assert rho == pytest.approx(0.928605, abs=1e-5)
    f0, f1 = stimulus(cfg.scenario("sine_axis1"), cfg.t0, 2)
    assert np.all(f0[:, 0] == 0) and np.max(np.abs(f0[:, 1])) > 0.99
    ev = simulate(loop, f0, f1, engine=Engine.EVENT)
    lti = simulate(loop, f0, f1, engine=Engine.LTI)
    assert_same_outputs(lti, ev)
    # The coupling moves axis 0 although only axis 1 is driven.
    assert np.max(np.abs(ev.x[:, 0])) > 1e-3 * np.max(np.abs(ev.x[:, 1])) > 0


@pytest.mark.parametrize("mode", ["full_state", "kalman"])
def test_two_uncoupled_axes_are_two_single_axes(designs, paper_toml, mode):
    data = two_axis_data(paper_toml, 0.0)
    data["observer"] = {"mode": mode}
    cfg2 = parse_config(data)
    d2 = design_controller(cfg2)
    cfg1, d1 = designs.get(Hold.RAMP, ObserverMode(mode))
    # State order [X0, X1, X'0, X'1, mu0, mu1, buffer slot 0 axes 0/1, ...].
    for ax in (0, 1):
        idx = [ax, 2 + ax, 4 + ax] + [6 + 2 * j + ax for j in range(10)]
        other = [i for i in range(26) if i not in idx]
        np.testing.assert_allclose(d2.gain[ax, idx], d1.gain[0], rtol=1e-12)
        np.testing.assert_array_equal(d2.gain[ax, other], 0.0)
        if d1.observer_gain is not None:
            np.testing.assert_allclose(d2.observer_gain[[ax, 2 + ax, 4 + ax], ax],
                                       d1.observer_gain[:, 0], rtol=1e-9)
    # Drive axis 0 with a sine and axis 1 with a square; each axis must be the
    # single-axis loop driven by its own stimulus.
    sine, square = STIMULI["sine"], STIMULI["square"]
    fa0, fa1 = stimulus(sine, cfg1.t0)
    fb0, fb1 = stimulus(square, cfg1.t0)
    f0, f1 = np.hstack([fa0, fb0]), np.hstack([fa1, fb1])
    both = simulate(make_loop(cfg2, d2, quantized=False), f0, f1, engine=Engine.EVENT)
    loop1 = designs.loop(Hold.RAMP, ObserverMode(mode))
    for ax, (g0, g1) in enumerate([(fa0, fa1), (fb0, fb1)]):
        one = simulate(loop1, g0, g1, engine=Engine.EVENT)
        for name in FIELDS:
            ref = getattr(one, name)[:, 0]
            np.testing.assert_allclose(getattr(both, name)[:, ax], ref, rtol=1e-9,
                                       atol=1e-9 * np.max(np.abs(ref)), err_msg=name)


def test_three_entry_q_state_means_per_axis_weights(paper_toml):
    """A 3-entry q_state weights X, X', mu1 of every axis, in the state order
    [X0, X1, X'0, X'1, mu0, mu1] (np.resize once gave [qX, qX', qmu, qX, ...])."""
    cfg = parse_config(two_axis_data(paper_toml, 0.0, q_state=[2e9, 0.0, 5e7]))
    np.testing.assert_array_equal(cfg.mpc.q_state, [2e9, 2e9, 0.0, 0.0, 5e7, 5e7])
    np.testing.assert_array_equal(cfg.mpc.qf_state, [2e9, 2e9, 0.0, 0.0, 5e7, 5e7])
