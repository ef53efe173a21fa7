"""Random designs are bit-exact: plant, weights, delay, word lengths, rounding, architecture.

Each example draws a plant around the paper's, MPC weights, a delay of 1..12
samples (whole or fractional), the hold model, converter widths, fraction
and integer bits (narrow ones saturate), coefficient width and rounding, and
the architecture and lane count. The bit-true model runs the closed loop
with the truth plant; the core replays its ADC codes (open loop) and must
give every DAC code, accel word and status word exactly. A few examples run
the core itself in the closed loop.
"""

import dataclasses
from types import SimpleNamespace

import numpy as np
from hypothesis import HealthCheck, Phase, event, given, reject, settings
from hypothesis import strategies as st

from fbagen.cosim.check import bittrue_vectors
from fbagen.cosim.front import cosimulate, replay
from fbagen.errors import DesignError
from fbagen.fixed.cost import Multiplier
from fbagen.fixed.datapath import Datapath, Dot, Integrate, NodeKind, Requant
from fbagen.fixed.loop import run_fixed_loop
from fbagen.fixed.qformat import Overflow, Rounding
from fbagen.hdl.core import ControllerCore
from fbagen.hdl.pipeline import matched_hdl
from fbagen.config import Architecture
from fbagen.design.stimuli import adc_noise, stimulus
from fbagen.model.truth import truth_plant

# No shrinking: an example takes ~0.5 s, and the draws of a failure are printed anyway.
SETTINGS = dict(derandomize=True, database=None, deadline=None, print_blob=True,
                phases=[Phase.explicit, Phase.reuse, Phase.generate],
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

archs = st.one_of(st.just((Architecture.PARALLEL, 1)),
                  st.tuples(st.just(Architecture.SERIAL), st.integers(1, 6)))


def _design(data, support):
    try:
        return support.random_datapath(data, st)
    except DesignError:
        reject()


def _bittrue_loop(cfg, dp, sc):
    truth = truth_plant(cfg.plant, cfg.delay_s, cfg.t0)
    f0, f1 = stimulus(sc, cfg.t0)
    v = adc_noise(sc, f0.shape[0], 1, cfg.adc.noise_rms_lsb * cfg.adc.lsb)
    run = run_fixed_loop(dp, truth, cfg.adc.lsb, cfg.adc.bits, cfg.dac.lsb, f0, f1, v,
                         record_states=False)
    # The status word's every field (the lock state and loss counter too): the model
    # replayed on the loop's ADC codes, which gives the loop's own outputs.
    vec = bittrue_vectors(dp, run.adc)
    np.testing.assert_array_equal(vec.dac, run.dac)
    return vec


@settings(max_examples=50, **SETTINGS)
@given(data=st.data())
def test_random_designs_open_loop(support, data):
    cfg, dp = _design(data, support)
    arch, lanes = data.draw(archs)
    multiplier = data.draw(st.sampled_from(list(Multiplier)))
    expected = _bittrue_loop(cfg, dp, support.random_stimulus(data, st, cfg, 200))
    core = ControllerCore(datapath=dp, architecture=arch, lanes=lanes, multiplier=multiplier)
    res = replay(core, expected)
    event(f"{multiplier.value}")
    event(f"{arch.value}, {'fractional' if cfg.delay_s * cfg.rate_hz % 1 else 'whole'} delay, "
          f"{'saturating' if expected.count[-1] else 'in range'}")
    if any("du_eff" in getattr(op, "srcs", ()) for op in dp.ops):
        event("the observer reads this sample's du_eff (delay under one sample)")
    assert res.comparison.first is None, str(res.comparison.first)
    np.testing.assert_array_equal(res.trace.vectors.dac, expected.dac)
    np.testing.assert_array_equal(res.trace.vectors.accel, expected.accel)
    np.testing.assert_array_equal(res.trace.vectors.flags, expected.flags)
    np.testing.assert_array_equal(res.trace.vectors.count, expected.count)


@settings(max_examples=6, **SETTINGS)
@given(data=st.data())
def test_random_designs_closed_loop(support, data):
    cfg, dp = _design(data, support)
    arch, lanes = data.draw(archs)
    try:
        hdl = matched_hdl(cfg, dp, architecture=arch, lanes=lanes)
    except DesignError:           # a DAC wider than the AD5791's 20 bits has no delay budget
        reject()
    cfg = dataclasses.replace(cfg, hdl=hdl)
    sc = support.random_stimulus(data, st, cfg, 200)
    # cosimulate reads only the datapath and the design's truth plant (its LoopSetup's)
    fd = SimpleNamespace(datapath=dp, truth=truth_plant(cfg.plant, cfg.delay_s, cfg.t0))
    res = cosimulate(cfg, fd, sc)
    assert res.comparison.first is None, str(res.comparison.first)
    np.testing.assert_array_equal(res.trace.vectors.dac, res.expected.dac)
    np.testing.assert_array_equal(res.trace.vectors.accel, res.expected.accel)


# ------------------------------------------------------------------ synthetic datapaths

def _synthetic(data):
    """Any datapath shape: unsigned nodes, wrap, every rounding, bases, up-shifts, no terms."""
    from fbagen.fixed.datapath import Node
    from fbagen.fixed.qformat import QFormat

    def fmt(signed=None):
        s = data.draw(st.booleans()) if signed is None else signed
        width = data.draw(st.integers(1 if not s else 2, 14))
        frac = data.draw(st.integers(-3, 6))
        return QFormat(width - frac, frac, s)

    nodes = [Node("y", fmt(True), NodeKind.INPUT, 1.0, "")]
    n_state = data.draw(st.integers(1, 3))
    nodes += [Node(f"s{i}", fmt(), NodeKind.STATE, 1.0, "") for i in range(n_state)]
    known = ["y"] + [f"s{i}" for i in range(n_state)]
    ops = []
    for k in range(data.draw(st.integers(2, 6))):
        name = f"c{k}"
        kind = data.draw(st.sampled_from(["dot", "dot", "req", "int"]))
        rnd = data.draw(st.sampled_from(list(Rounding)))
        ovf = data.draw(st.sampled_from(list(Overflow)))
        if kind == "dot":
            srcs = tuple(data.draw(st.lists(st.sampled_from(known), min_size=1, max_size=5)))
            coefs = tuple(data.draw(st.integers(-300, 300)) for _ in srcs)
            cfs = tuple(data.draw(st.integers(-2, 8)) for _ in srcs)
            base = data.draw(st.sampled_from([None] + known))
            nodes.append(Node(name, fmt(), NodeKind.COMB, 1.0, ""))
            ops.append(Dot(name, srcs, coefs, cfs, 10, base, rnd, ovf))
        elif kind == "req":
            nodes.append(Node(name, fmt(), NodeKind.COMB, 1.0, ""))
            ops.append(Requant(name, data.draw(st.sampled_from(known)), rnd, ovf))
        else:
            state = data.draw(st.sampled_from(known[1:]))
            nodes.append(Node(name, fmt(), NodeKind.COMB, 1.0, ""))
            nodes.append(Node(f"d{k}", fmt(), NodeKind.COMB, 1.0, ""))
            ops.append(Integrate(name, state, data.draw(st.sampled_from(known)), f"d{k}"))
            known.append(f"d{k}")
        known.append(name)
    comb = [n for n in known if n.startswith(("c", "d"))]
    updates = tuple((f"s{i}", data.draw(st.sampled_from(comb))) for i in range(n_state))
    outs = (("dac", data.draw(st.sampled_from(comb))), ("accel", data.draw(st.sampled_from(comb))))
    return Datapath(tuple(nodes), tuple(ops), updates, ("y",), outs)


@settings(max_examples=40, **SETTINGS)
@given(data=st.data())
def test_synthetic_datapaths(data):
    """The generator is generic over any datapath, not only the controller's shape."""
    dp = _synthetic(data)
    arch, lanes = data.draw(archs)[0], data.draw(st.integers(1, 4))
    multiplier = data.draw(st.sampled_from(list(Multiplier)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2 ** 32)))   # every draw first
    try:
        core = ControllerCore(datapath=dp, architecture=arch, lanes=lanes, multiplier=multiplier)
    except ValueError as exc:   # an update chain with no saturation: unbounded ranges
        assert "grows without bound" in str(exc)
        return
    y = dp.fmt("y")
    adc = rng.integers(y.min_code, y.max_code + 1, 40)
    expected = bittrue_vectors(dp, adc)
    res = replay(core, expected)
    assert res.comparison.first is None, str(res.comparison.first)


def test_random_configs_cover_fractional_and_whole_delays(support):
    """The strategy really draws both delay cases (a check of the test, not of the core)."""
    from fbagen.config import parse_config
    draws = iter(np.random.default_rng(1).random(4000))
    f = lambda lo, hi: lo + (hi - lo) * next(draws)  # noqa: E731
    i = lambda lo, hi: int(lo + (hi - lo + 1) * next(draws) * 0.999)  # noqa: E731
    b = lambda: next(draws) < 0.5  # noqa: E731
    delays = [parse_config(support.random_config(f, i, b)).delay_s * 1e5 for _ in range(60)]
    assert any(d % 1 > 1e-6 for d in delays) and any(d % 1 < 1e-6 for d in delays)
    assert any(d < 1 for d in delays)
