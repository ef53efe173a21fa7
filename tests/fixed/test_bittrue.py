"""The bit-true model: exact integers, saturation counted, never wrapped."""

import dataclasses

import numpy as np
import pytest
import scipy.signal

from fbagen.fixed.bittrue import BitTrue, dot_code
from fbagen.fixed.datapath import Dot, NodeRole
from fbagen.fixed.linear import linear_step
from fbagen.fixed.loop import run_fixed_loop
from fbagen.fixed.qformat import Overflow
from fbagen.fixed.comparison import accel_values


def test_compiled_step_matches_reference_dot(hw):
    """The compiled fast path gives the same codes as the reference ``dot_code``."""
    _, _, fd, _, _ = hw
    dp = fd.datapath
    bt = BitTrue(dp)
    rng = np.random.default_rng(3)
    for _ in range(200):
        before = bt.state
        y = int(rng.integers(-3000, 3000))
        bt.step(y)
        env = dict(before, y=y)
        for op in dp.ops:
            if isinstance(op, Dot):
                env[op.dst], _ = dot_code(op, dp, env)
            else:
                env[op.dst] = bt.env[op.dst]
                if hasattr(op, "delta"):
                    env[op.delta] = bt.env[op.delta]
            assert env[op.dst] == bt.env[op.dst], op.dst


def test_rounding_error_is_within_half_lsb(hw):
    """Nodes that read only the state and the input (``du``, ``accel``) differ from the
    exact real value of the same integer sum by at most half their LSB (convergent).

    ``accel`` reads the DAC code of sample ``k - d`` from the delay line of DAC codes
    (a state: no rounding of its own)."""
    _, _, fd, _, _ = hw
    dp = fd.datapath
    bt = BitTrue(dp)
    rng = np.random.default_rng(4)
    worst = {"du": 0.0, "accel": 0.0}
    accel_srcs = next(op.srcs for op in dp.ops if op.dst == dp.output("accel"))
    names = [n.name for n in dp.states()]
    for _ in range(300):
        # A random in-range state each time (the controller alone is unstable, so
        # running it open loop would only drive it to the rails).
        bt.state = {n: int(rng.integers(-2000, 2000)) for n in names}
        st = bt.state
        y = int(rng.integers(-3000, 3000))
        bt.step(y)
        real_state = {n: c * 2.0 ** -dp.fmt(n).frac_bits for n, c in st.items()}
        assert any(dp.node(s).role is NodeRole.DAC_HISTORY for s in accel_srcs)
        _, env = linear_step(dp, real_state, {"y": float(y)}, {}, quantized=True)
        for node in worst:
            lsb = 2.0 ** -dp.fmt(node).frac_bits
            err = abs(bt.env[node] * lsb - env[node]) / lsb
            worst[node] = max(worst[node], err)
    for node, err in worst.items():
        assert err <= 0.5 + 1e-6, (node, err)
        assert err > 0.3, (node, err)          # the rounding is really exercised


def test_saturation_is_counted_and_sticky(hw):
    _, _, fd, _, _ = hw
    bt = BitTrue(fd.datapath)
    top = fd.datapath.fmt("y").max_code
    for _ in range(50):
        out = bt.step(top)
    assert out.status.count > 0 and out.status.flags != 0
    flags = out.status.flags
    for _ in range(5):
        out = bt.step(0)
    assert out.status.flags & flags == flags            # sticky
    assert sum(bt.events.values()) == out.status.count
    dac = fd.datapath.fmt("dac")
    assert dac.min_code <= out.dac <= dac.max_code


def test_every_operation_saturates(hw):
    _, _, fd, _, _ = hw
    for op in fd.datapath.ops:
        assert getattr(op, "overflow", Overflow.SATURATE) is Overflow.SATURATE


def test_saturated_node_sits_on_its_rail(hw):
    """An out-of-range sum is clamped to the rail of its format, with the sign of the sum."""
    _, _, fd, _, _ = hw
    dp = fd.datapath
    op = next(o for o in dp.ops if o.dst == "du")
    fmt = dp.fmt("du")
    y_src = op.srcs.index("y_meas")          # the gated ADC code
    sign = 1 if op.coefs[y_src] > 0 else -1
    env = {s: 0 for s in op.srcs}
    env["y_meas"] = dp.fmt("y_meas").max_code
    code, hit = dot_code(op, dp, env)
    assert hit and code == (fmt.max_code if sign > 0 else fmt.min_code)
    wrapped, hit_w = dot_code(dataclasses.replace(op, overflow=Overflow.WRAP), dp, env)
    assert hit_w and wrapped != code and fmt.min_code <= wrapped <= fmt.max_code


def test_f_hat_is_built_from_the_codes_the_dac_held(hw):
    """``accel`` (F_hat) reads the DAC code of sample ``k - d`` (a delay line of DAC codes),
    so F_hat is offset by the force the coil really applied."""
    cfg, _, fd, _, truth = hw
    dp = fd.datapath
    n = 3000
    t = np.arange(n) * cfg.t0
    f = 0.5 * np.sin(2 * np.pi * 300.0 * t)[:, None]
    v = np.random.default_rng(5).normal(0.0, cfg.adc.noise_rms_lsb * cfg.adc.lsb, (n, 1))
    run = run_fixed_loop(dp, truth, fd.adc_lsb, fd.adc_bits, fd.dac_lsb, f, f, v,
                         record_states=False)
    accel = next(op for op in dp.ops if op.dst == dp.output("accel"))
    held = [s for s in accel.srcs if dp.node(s).role is NodeRole.DAC_HISTORY]
    assert len(held) == len(fd.realisation.references) == 1
    (d,) = fd.realisation.reference_delays
    bt = BitTrue(dp)
    got = np.zeros(n, dtype=np.int64)
    for k, code in enumerate(run.adc):
        got[k] = bt.state[held[0]]          # what accel reads in sample k
        bt.step(int(code))
    np.testing.assert_array_equal(got[d:], run.dac[:-d])
    assert np.ptp(run.dac) > 1000                    # the DAC really moves


def test_f_hat_noise_floor_from_the_accel_words(hw):
    """The in-band floor of the ``accel`` words, closed loop, 1.5 LSB ADC noise, zero
    input: at most 0.02 ug/rtHz, about U's floor (from the unrounded integrator it
    carried the DAC's rounding, 61 ug/sqrt(12) white: 0.09 ug/rtHz)."""
    cfg, _, fd, _, truth = hw
    n, nper, fs = 32768, 8192, cfg.rate_hz
    z = np.zeros((n, 1))
    v = np.random.default_rng(2024).normal(0.0, cfg.adc.noise_rms_lsb * cfg.adc.lsb, z.shape)
    run = run_fixed_loop(fd.datapath, truth, fd.adc_lsb, fd.adc_bits, fd.dac_lsb, z, z, v,
                         record_states=False)
    band = (max(cfg.analysis.noise_band_hz[0], 3 * fs / nper), cfg.analysis.noise_band_hz[1])
    floor = {}
    for name, x in (("U", run.dac * fd.dac_lsb), ("F_hat", accel_values(fd, run.accel))):
        fr, p = scipy.signal.welch(x, fs, nperseg=nper)
        sel = (fr >= band[0]) & (fr <= band[1])
        floor[name] = float(np.sqrt(np.mean(p[sel]))) * 1e6          # g -> ug
    assert floor["F_hat"] <= 0.02, floor
    assert floor["F_hat"] == pytest.approx(floor["U"], rel=0.25), floor
