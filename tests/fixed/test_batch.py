"""The batch bit-true engine: word for word, flag for flag the interpreter's, or a refusal."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from fbagen.fixed.batch import BatchRefused
from fbagen.fixed.batch_engine import BatchBitTrue, run_batch, run_batch_loop
from fbagen.fixed.bittrue import BitTrue
from fbagen.fixed.datapath import (Datapath, Dot, Gate, Integrate, LockState, Node, NodeKind,
                                   NodeRole, Requant, Select, Supervise)
from fbagen.fixed.loop import run_fixed_loop
from fbagen.fixed.qformat import Overflow, QFormat, Rounding
from fbagen.fixed.ranges import format_magnitude
from fbagen.model.plant import Plant
from fbagen.model.truth import plant_step, plant_step_terms, truth_plant

WORDS = ("adc", "dac", "accel", "flags", "count", "x")


def _assert_rows_match(batch_run, b, run):
    for word in WORDS:
        np.testing.assert_array_equal(getattr(batch_run, word)[b], getattr(run, word),
                                      err_msg=f"run {b}: {word}")
    assert batch_run.events_of(b) == run.events


def _assert_states_match(batch_run, b, run):
    np.testing.assert_array_equal(batch_run.states[b], np.array(run.states, dtype=np.int64),
                                  err_msg=f"run {b}: states")


def _perturbed(plant: Plant, wn: float, zeta: float, gain: float) -> Plant:
    """The plant with its natural frequency, damping ratio and gain scaled."""
    return Plant(plant.mass / gain, plant.damping * wn * zeta / gain,
                 plant.stiffness * wn ** 2 / gain, plant.input_unit, plant.displacement_unit)


def test_closed_loop_matches_the_interpreter_run_by_run(hw):
    """Three runs in one batch: a noisy full-scale square, a 25 g shock that saturates
    the loop, and another plant (one sample more delay, +10 % natural frequency) from
    a displaced start; each row equals run_fixed_loop word for word, x bit for bit."""
    cfg, _, fd, _, truth = hw
    dp, n = fd.datapath, 1200
    t = np.arange(n)
    square = np.where((t // 300) % 2 == 0, 2.5, -2.5)
    shock = np.where((t >= 100) & (t < 200), 25.0, 0.0)
    f = np.stack([square, shock, 0.5 * square])
    rng = np.random.default_rng(12)
    noise = rng.standard_normal((3, n)) * cfg.adc.noise_rms_lsb * cfg.adc.lsb
    other = truth_plant(_perturbed(cfg.plant, 1.1, 1.0, 1.0), cfg.delay_s + cfg.t0, cfg.t0)
    plants = [truth, truth, other]
    x0 = np.array([[0.0, 0.0], [0.0, 0.0], [3.0, -2000.0]])
    br = run_batch_loop(dp, plants, cfg.adc.lsb, cfg.adc.bits, cfg.dac.lsb, f, f, noise, x0)
    assert bin(br.flags[1, -1]).count("1") >= 3 and br.count[1, -1] > 100     # saturated
    for b in range(3):
        run = run_fixed_loop(dp, plants[b], cfg.adc.lsb, cfg.adc.bits, cfg.dac.lsb,
                             f[b][:, None], f[b][:, None], noise[b][:, None],
                             record_states=False, x0=x0[b])
        _assert_rows_match(br, b, run)
    bt = BitTrue(dp)
    for code in br.adc[2]:
        bt.step(int(code))
    np.testing.assert_array_equal(br.final_states[2], bt.state_tuple())


K0 = 800          # the fault's first sample


def _fault_cases(cfg, n):
    """A 1 g, 200 Hz sine (phase 45 degrees at K0) with ADC noise, four runs: no fault, a
    5-sample rail glitch, the ADC stuck at 0 for 500 samples, a 25 g shock of 200 samples."""
    t = np.arange(n + 1) * cfg.t0
    f = np.tile(np.sin(2 * np.pi * 200.0 * (t - K0 * cfg.t0) + np.pi / 4), (4, 1))
    f[3, K0:K0 + 201] += 25.0
    f0, f1 = f[:, :-1].copy(), f[:, 1:].copy()
    f1[3, K0 + 199] -= 25.0                  # the shock ends with its last period
    mask, code = np.zeros((4, n), bool), np.zeros((4, n), np.int64)
    mask[1, K0:K0 + 5], code[1] = True, (1 << (cfg.adc.bits - 1)) - 1
    mask[2, K0:K0 + 500] = True
    noise = np.random.default_rng(3).normal(0.0, cfg.adc.noise_rms_lsb * cfg.adc.lsb, (4, n))
    return f0, f1, noise, (mask, code)


def test_supervised_faults_match_the_interpreter(hw):
    """The supervised design (Gate, Supervise, Select, the held Integrate) through a rail
    glitch, a stuck ADC and a shock during a sine: every word, the status, the events and
    every state register (the lock state, its counter, the losses, the held U) before every
    sample, run by run as run_fixed_loop; progress is reported as the interpreter does."""
    cfg, _, fd, _, truth = hw
    dp, n = fd.datapath, 2500
    assert {type(op) for op in dp.ops} >= {Gate, Supervise, Select}
    f0, f1, noise, (mask, code) = _fault_cases(cfg, n)
    calls = []
    br = run_batch_loop(dp, truth, fd.adc_lsb, fd.adc_bits, fd.dac_lsb, f0, f1, noise,
                        adc_override=(mask, code), record_states=True,
                        progress=lambda done, total: calls.append((done, total)))
    assert calls == []                       # fewer than 10 000 samples
    lock = br.state_names.index(dp.the(NodeRole.LOCK_STATE))
    for b in range(4):
        run = run_fixed_loop(dp, truth, fd.adc_lsb, fd.adc_bits, fd.dac_lsb, f0[b][:, None],
                             f1[b][:, None], noise[b][:, None], record_states=True,
                             adc_override=(mask[b], code[b]))
        _assert_rows_match(br, b, run)
        _assert_states_match(br, b, run)
        assert list(br.state_names) == run.state_names
    # the status word's lock fields: the registers after each sample (before the next)
    losses = br.state_names.index(dp.the(NodeRole.LOSSES))
    np.testing.assert_array_equal(br.lock[:, :-1], br.states[:, 1:, lock])
    np.testing.assert_array_equal(br.lock_losses[:, :-1], br.states[:, 1:, losses])
    ev = {b: br.events_of(b) for b in range(4)}
    assert ev[0]["lock_next"] == ev[1]["lock_next"] == 0 and ev[1]["y_meas"] == 5
    acquire = br.states[:, :, lock] == LockState.ACQUIRE
    assert not acquire[:2].any() and acquire[2:].any(axis=1).all()    # lost and held
    assert ev[2]["lock_next"] >= 1 and ev[3]["lock_next"] >= 1
    assert (br.states[2:, -1, lock] == LockState.LOCKED).all()        # and locked again


def test_progress_every_10000_samples(hw):
    """As run_fixed_loop: ``progress(done, total)`` after every 10 000th sample (a one-op
    controller, so that 20 001 samples take a moment)."""
    cfg, _, fd, _, truth = hw
    nodes = (Node("y", QFormat(fd.adc_bits, 0), NodeKind.INPUT, 1.0, "code"),
             Node("dac", QFormat(fd.dac_bits, 0), NodeKind.COMB, 1.0, "code"))
    dp = Datapath(nodes, (Requant("dac", "y", Rounding.FLOOR, Overflow.SATURATE),), (),
                  ("y",), (("dac", "dac"), ("accel", "dac")))
    calls = []
    f = np.zeros((2, 20_001))
    run_batch_loop(dp, truth, fd.adc_lsb, fd.adc_bits, fd.dac_lsb, f, f,
                   progress=lambda done, total: calls.append((done, total)))
    ref = []
    run_fixed_loop(dp, truth, fd.adc_lsb, fd.adc_bits, fd.dac_lsb, f[0][:, None],
                   f[0][:, None], record_states=False,
                   progress=lambda done, total: ref.append((done, total)))
    assert calls == ref == [(10_000, 20_001), (20_000, 20_001)]


@settings(max_examples=4, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2 ** 32 - 1), delay=st.integers(-2, 2),
       wn=st.floats(0.9, 1.1), zeta=st.floats(0.9, 1.1), gain=st.floats(0.9, 1.1),
       amplitude=st.floats(0.0, 6.0))
def test_random_plants_and_seeds_match_the_interpreter(hw, seed, delay, wn, zeta, gain,
                                                       amplitude):
    """Uncertain plants (delay +-2 samples, +-10 %) and random steps and noise, two runs."""
    cfg, _, fd, _, truth = hw
    n = 300
    rng = np.random.default_rng(seed)
    f = np.repeat(rng.uniform(-amplitude, amplitude, (2, n // 50)), 50, axis=1)
    noise = rng.standard_normal((2, n)) * 1.5 * cfg.adc.lsb
    other = truth_plant(_perturbed(cfg.plant, wn, zeta, gain), cfg.delay_s + delay * cfg.t0,
                        cfg.t0)
    plants = [truth, other]
    br = run_batch_loop(fd.datapath, plants, cfg.adc.lsb, cfg.adc.bits, cfg.dac.lsb, f, f, noise)
    for b in range(2):
        run = run_fixed_loop(fd.datapath, plants[b], cfg.adc.lsb, cfg.adc.bits, cfg.dac.lsb,
                             f[b][:, None], f[b][:, None], noise[b][:, None],
                             record_states=False)
        _assert_rows_match(br, b, run)


def test_open_loop_matches_the_interpreter_at_the_rails(hw):
    """Random ADC codes with runs held at either rail: every node, every sample."""
    _, _, fd, _, _ = hw
    dp = fd.datapath
    y = dp.fmt("y")
    rng = np.random.default_rng(5)
    adc = rng.integers(y.min_code, y.max_code + 1, (3, 400))
    adc[1, 50:150], adc[2, 200:260] = y.max_code, y.min_code
    _assert_every_node_matches(dp, adc)
    _assert_every_node_matches(dp, adc[:, 40:80], count=(1 << 16) - 8)   # the counter's top
    out = run_batch(dp, adc)
    bt = BitTrue(dp)
    for k, code in enumerate(adc[1]):
        o = bt.step(int(code))
        assert (out.dac[1, k], out.accel[1, k], out.flags[1, k], out.count[1, k]) == \
            (o.dac, o.accel, o.status.flags, o.status.count)


def _assert_every_node_matches(dp: Datapath, adc: np.ndarray, count: int = 0) -> None:
    """Step the engine and one interpreter per run from reset (the counter at ``count``)."""
    eng = BatchBitTrue(dp, adc.shape[0], input_magnitude=int(np.abs(adc).max()))
    bts = [BitTrue(dp) for _ in range(adc.shape[0])]
    eng.count[:] = count
    for bt in bts:
        bt.count = count
    names = [n.name for n in dp.nodes]
    for k in range(adc.shape[1]):
        eng.step(adc[:, k])
        for b, bt in enumerate(bts):
            o = bt.step(int(adc[b, k]))
            env = bt.env
            np.testing.assert_array_equal(eng.env[:, b], [env[nm] for nm in names],
                                          err_msg=f"run {b}, sample {k}")
            assert (eng.flags[b], eng.count[b]) == (o.status.flags, o.status.count)
    for b, bt in enumerate(bts):
        assert {k: int(v[b]) for k, v in eng.event_counts().items()} == bt.events
    if count:
        assert eng.count.max() == (1 << 16) - 1             # it did saturate


@st.composite
def datapaths(draw):
    """Random datapaths: Dots (with and without a base), Requants both ways, Integrates
    (with and without a hold), Gates, Selects (nodes and codes), a re-initial estimate
    (no flag) and a lock supervisor (:class:`Supervise`) over its own state registers;
    every rounding and overflow mode; formats and coefficients up to the int64 limit."""
    def fmt(frac=None):
        width = draw(st.integers(2, 40))
        frac = draw(st.integers(-4, 24)) if frac is None else frac
        return QFormat(width - frac, frac)

    nodes = [Node("y", QFormat(draw(st.integers(2, 20)), 0), NodeKind.INPUT, 1.0, "code")]
    n_states = draw(st.integers(1, 3))
    nodes += [Node(f"s{i}", fmt(), NodeKind.STATE, 1.0, "u") for i in range(n_states)]
    readable = [n.name for n in nodes]
    ops = []
    sup_updates = ()
    in_format = ["y"]               # nodes always within their formats
    for i in range(draw(st.integers(1, 7))):
        dst = f"c{i}"
        kind = draw(st.sampled_from(["dot", "dot", "requant", "integrate", "hold", "gate",
                                     "select", "init", "supervise"]))
        rnd = draw(st.sampled_from(list(Rounding)))
        mode = draw(st.sampled_from(list(Overflow)))
        if kind == "supervise" and sup_updates:
            kind = "dot"
        if kind == "supervise":
            sup_updates = _supervisor(draw, dst, nodes, readable, ops)
            continue
        if kind == "gate":          # the destination has the source's format
            src = draw(st.sampled_from(readable))
            nodes.append(Node(dst, nodes[readable.index(src)].fmt, NodeKind.COMB, 1.0, "u"))
            ops.append(Gate(dst, src, draw(st.sampled_from(readable)), draw(st.integers(0, 3)),
                            rnd))
            readable.append(dst)
            continue
        if kind == "select":
            def operand():
                return draw(st.sampled_from(readable) | st.integers(-(1 << 40), 1 << 40))
            nodes.append(Node(dst, fmt(), NodeKind.COMB, 1.0, "u"))
            ops.append(Select(dst, draw(st.sampled_from(readable)), operand(), operand()))
            readable.append(dst)
            continue
        if kind == "init":          # a format that holds any code of its source: never hits
            src = nodes[readable.index(draw(st.sampled_from(in_format)))]
            frac = max(src.fmt.frac_bits + draw(st.integers(-3, 3)), -src.fmt.int_bits)  # >= 1 bit
            nodes.append(Node(dst, QFormat(src.fmt.int_bits + 1, frac), NodeKind.COMB, 1.0,
                              "u", NodeRole.ESTIMATE_INIT))
            ops.append(Requant(dst, src.name, rnd, Overflow.SATURATE))
            readable.append(dst)
            continue
        if kind in ("integrate", "hold"):
            st_name = draw(st.sampled_from(readable[1:1 + n_states]))
            f_dst = fmt(nodes[readable.index(st_name)].fmt.frac_bits)
            src = f"c{i}_in"
            nodes.append(Node(src, f_dst, NodeKind.COMB, 1.0, "u"))
            ops.append(Requant(src, draw(st.sampled_from(readable)), rnd, mode))
            nodes += [Node(dst, f_dst, NodeKind.COMB, 1.0, "u"),
                      Node(f"{dst}_d", QFormat(f_dst.int_bits + 2, f_dst.frac_bits),
                           NodeKind.COMB, 1.0, "u")]
            hold = (draw(st.sampled_from(readable)), draw(st.sampled_from(readable))) \
                if kind == "hold" else (None, None)
            ops.append(Integrate(dst, st_name, src, f"{dst}_d", *hold))
            readable += [src, dst, f"{dst}_d"]
            continue
        f_dst = fmt()
        if kind == "requant":
            ops.append(Requant(dst, draw(st.sampled_from(readable)), rnd, mode))
        else:
            srcs = draw(st.lists(st.sampled_from(readable), min_size=1, max_size=4))
            coefs = [draw(st.integers(-(1 << 20), 1 << 20)) for _ in srcs]
            fracs = [draw(st.integers(-3, 20)) for _ in srcs]
            base = draw(st.sampled_from([None] + readable))
            if base is not None:          # the base shares the destination's fraction
                f_dst = fmt(nodes[readable.index(base)].fmt.frac_bits)
            elif draw(st.booleans()):     # a small final shift: rounding ties are common
                acc = max(nodes[readable.index(s)].fmt.frac_bits + cf for s, cf in zip(srcs, fracs))
                f_dst = fmt(acc - draw(st.integers(-2, 3)))
            ops.append(Dot(dst, tuple(srcs), tuple(coefs), tuple(fracs), 21, base, rnd, mode))
        nodes.append(Node(dst, f_dst, NodeKind.COMB, 1.0, "u"))
        readable.append(dst)
        in_format.append(dst)
    combs = readable[1 + n_states:]
    # Sources among the states too (a shift register, in any order: updates are simultaneous).
    updates = tuple((f"s{i}", draw(st.sampled_from(readable[1:]))) for i in range(n_states))
    updates += sup_updates
    outputs = (("dac", draw(st.sampled_from(combs))), ("accel", draw(st.sampled_from(combs))))
    return Datapath(tuple(nodes), tuple(ops), updates, ("y",), outputs)


def _supervisor(draw, name, nodes, readable, ops):
    """A :class:`Supervise` over new state registers (lock, counter, losses, held U);
    returns their updates. Its thresholds are small, so that 40 samples lose and re-engage."""
    detect, hold_min = draw(st.integers(0, 5)), draw(st.integers(0, 5))
    u = draw(st.sampled_from(readable))
    u_fmt = nodes[readable.index(u)].fmt
    fmts = {"s": QFormat(1, 0, signed=False),
            "c": QFormat(max(detect, hold_min, 1).bit_length(), 0, signed=False),
            "l": QFormat(draw(st.sampled_from([1, 2, 8])), 0, signed=False),
            "uh": draw(st.sampled_from([u_fmt, QFormat(u_fmt.int_bits - 1, u_fmt.frac_bits)]))}
    regs = {}
    for key, f in fmts.items():
        regs[key], regs[key + "_next"] = f"{name}_{key}", f"{name}_{key}_next"
        nodes += [Node(regs[key], f, NodeKind.STATE, 1.0, ""),
                  Node(regs[key + "_next"], f, NodeKind.COMB, 1.0, "")]
    hold = f"{name}_hold"
    nodes.append(Node(hold, fmts["s"], NodeKind.COMB, 1.0, ""))
    adc = draw(st.sampled_from(readable))
    engage = draw(st.integers(0, format_magnitude(nodes[readable.index(adc)].fmt)))
    ops.append(Supervise(adc, draw(st.sampled_from(readable)), u, regs["s"], regs["c"],
                         regs["l"], regs["uh"], regs["s_next"], regs["c_next"], regs["l_next"],
                         regs["uh_next"], hold, draw(st.integers(0, 3)), detect, hold_min,
                         engage, draw(st.sampled_from([0, 1, 3, 12, 70]))))
    readable += [regs[k] for k in fmts] + [regs[k + "_next"] for k in fmts] + [hold]
    return tuple((regs[k], regs[k + "_next"]) for k in fmts)


@settings(max_examples=80, deadline=None)
@given(dp=datapaths(), seed=st.integers(0, 2 ** 32 - 1))
def test_random_datapaths_match_the_interpreter(dp, seed):
    """Every node of random datapaths, on random codes with stretches at the input's rails
    (so sums reach their bounds), or a refusal that names a node whose intermediate needs
    more than 64 bits."""
    try:
        BatchBitTrue(dp, 1)
    except BatchRefused as exc:
        assert (exc.width is None or exc.width > 64) and exc.node in {n.name for n in dp.nodes}
        assume(False)
    y = dp.fmt("y")
    rng = np.random.default_rng(seed)
    adc = rng.integers(y.min_code, y.max_code + 1, (3, 40))
    adc[1, 5:25], adc[2, 10:30] = y.max_code, y.min_code
    _assert_every_node_matches(dp, adc)


def _small_supervised(ema_shift: int = 1) -> Datapath:
    """A gate, the held integrator and a supervisor that loses lock on one sample at a rail
    of ``y`` (it is the DAC too) and re-engages on the next in range; a 1-bit loss counter."""
    def node(name, fmt, kind=NodeKind.COMB):
        return Node(name, fmt, kind, 1.0, "")
    q8, q6, bit = QFormat(8, 0), QFormat(6, 0), QFormat(1, 0, signed=False)
    regs = {"s": bit, "c": QFormat(2, 0, signed=False), "l": bit, "uh": q6}
    nodes = [node("y", q8, NodeKind.INPUT), node("ym", q8), node("u", q6, NodeKind.STATE),
             node("du", q6), node("un", q6), node("de", QFormat(7, 0)), node("h", bit)]
    nodes += [node(r, f, NodeKind.STATE) for r, f in regs.items()]
    nodes += [node(r + "_n", f) for r, f in regs.items()]
    ops = (Gate("ym", "y", "u", 0, Rounding.CONVERGENT),
           Requant("du", "ym", Rounding.FLOOR, Overflow.SATURATE),
           Integrate("un", "u", "du", "de", "s", "uh"),
           Supervise("y", "y", "un", "s", "c", "l", "uh", "s_n", "c_n", "l_n", "uh_n", "h",
                     margin=0, detect=1, hold_min=1, engage_codes=10, ema_shift=ema_shift))
    updates = (("u", "un"),) + tuple((r, r + "_n") for r in regs)
    return Datapath(tuple(nodes), ops, updates, ("y",), (("dac", "un"), ("accel", "ym")))


def test_the_supervisor_at_its_counters_top_matches_the_interpreter():
    """Ten losses of lock in twenty samples (a rail, then a code near zero): the 1-bit loss
    counter saturates, the coil holds the average, the gate predicts; every node as BitTrue."""
    dp = _small_supervised()
    rng = np.random.default_rng(2)
    adc = np.stack([np.tile([127, 0], 10), np.tile([-128, 5], 10),
                    rng.integers(-128, 128, 20)])
    adc[:2, 12:] = rng.integers(-30, 30, (2, 8))
    _assert_every_node_matches(dp, adc)
    _assert_every_node_matches(_small_supervised(70), adc)
    bt = BitTrue(dp)
    for code in adc[0]:
        bt.step(int(code))
    assert bt.events["s_n"] == 6 and bt.events["ym"] == 6 and bt.env["l"] == 1
    out = run_batch(dp, adc)                 # the status word's lock fields, every sample
    for b in range(len(adc)):
        bt = BitTrue(dp)
        st = [bt.step(int(c)).status for c in adc[b]]
        np.testing.assert_array_equal(out.lock[b], [o.lock for o in st])
        np.testing.assert_array_equal(out.lock_losses[b], [o.lock_losses for o in st])
    assert out.lock.max() == 1 and out.lock_losses[0, -1] == 1     # lost; the counter's top


def _one_dot(coef: int, frac_in: int, src_width: int = 20) -> Datapath:
    """``acc = coef * y`` shifted left by ``frac_in``: bound ``|coef| 2**(frac_in + w - 1)``."""
    nodes = (Node("y", QFormat(src_width, 0), NodeKind.INPUT, 1.0, "code"),
             Node("acc", QFormat(8, 0), NodeKind.COMB, 1.0, "u"))
    dot = Dot("acc", ("y",), (coef,), (-frac_in,), 21, None, Rounding.CONVERGENT,
              Overflow.SATURATE)
    return Datapath(nodes, (dot,), (), ("y",), (("dac", "acc"), ("accel", "acc")))


def test_the_int64_limit_is_exact():
    """A value that reaches 2**62 at the rail runs and matches; one more bit is refused."""
    over = _one_dot(-1, 63 - 19)        # the rail -2**19 shifted left by 44: 2**63
    with pytest.raises(BatchRefused):
        BatchBitTrue(over, 1)
    near = _one_dot(-1, 62 - 19)        # 2**62: fits
    assert BatchBitTrue(near, 1).widths["acc"] == 64
    _assert_every_node_matches(near, np.array([[-(1 << 19), (1 << 19) - 1, 0, 5]]))


def test_refusal_names_the_node_and_its_width(hw):
    _, _, fd, _, _ = hw
    dp = fd.datapath
    ops = tuple(dataclasses.replace(op, coef_fracs=tuple(cf - 40 for cf in op.coef_fracs))
                if op.dst == "accel" else op for op in dp.ops)
    with pytest.raises(BatchRefused) as info:
        BatchBitTrue(dataclasses.replace(dp, ops=ops), 4)
    assert str(info.value) == ("batch engine: node 'accel' needs a 78-bit intermediate, beyond "
                               "int64 (64 bits); run the interpreter (fbagen.fixed.bittrue)")
    assert (info.value.node, info.value.width, info.value.op_type) == ("accel", 78, "Dot")


@dataclasses.dataclass(frozen=True)
class Calibrate:
    """An operation type the engine has no kernel for."""

    dst: str


def test_unknown_operation_type_is_refused_by_name(hw):
    _, _, fd, _, _ = hw
    dp = fd.datapath
    with pytest.raises(BatchRefused) as info:
        BatchBitTrue(dataclasses.replace(dp, ops=dp.ops + (Calibrate("dac"),)), 4)
    assert str(info.value) == ("batch engine: no kernel for operation type 'Calibrate' "
                               "(node 'dac'); run the interpreter (fbagen.fixed.bittrue)")
    assert (info.value.width, info.value.op_type) == (None, "Calibrate")


def test_the_plant_step_is_the_matrix_step(hw):
    """The fixed-order plant step is the truth plant's (to rounding), on floats and arrays."""
    cfg, _, _, _, truth = hw
    x, u_old, u_new, wx = np.array([1.5, -300.0]), np.array([0.7]), np.array([-0.2]), \
        np.array([1e-6, 3e-3])
    ref = plant_step(truth, x, lambda d: u_old if d == truth.delay.samples else u_new, u_new, wx)
    lists = truth.phi.tolist(), truth.gam_old.tolist(), truth.gam_new.tolist()
    got = plant_step_terms(*lists, x.tolist(), u_old.tolist(), u_new.tolist(), wx.tolist())
    np.testing.assert_allclose(got, ref, rtol=1e-14)
    batch = plant_step_terms(*lists, [np.full(3, v) for v in x], [np.full(3, u_old[0])],
                             [np.full(3, u_new[0])], [np.full(3, v) for v in wx])
    np.testing.assert_array_equal(np.stack(batch, 1), np.tile(got, (3, 1)))


def test_a_state_fed_back_without_a_bound_is_refused():
    """``s <- sat(s + y) - s`` has no bound from the formats (the delta is not saturated)."""
    q = QFormat(8, 0)
    nodes = (Node("y", q, NodeKind.INPUT, 1.0, "code"), Node("s", q, NodeKind.STATE, 1.0, "u"),
             Node("i", q, NodeKind.COMB, 1.0, "u"),
             Node("d", QFormat(9, 0), NodeKind.COMB, 1.0, "u"))
    dp = Datapath(nodes, (Integrate("i", "s", "y", "d"),), (("s", "d"),), ("y",),
                  (("dac", "i"), ("accel", "i")))
    with pytest.raises(BatchRefused) as info:
        BatchBitTrue(dp, 1)
    assert str(info.value) == ("batch engine: node 'd' has no static bound (a state update "
                               "feeds back and grows it); run the interpreter "
                               "(fbagen.fixed.bittrue)")
    fed_from_i = dataclasses.replace(dp, updates=(("s", "i"),))      # i is saturated: fine
    _assert_every_node_matches(fed_from_i, np.array([[127, 127, -128, 5, -128, -128]]))
