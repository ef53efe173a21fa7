"""The cycle schedule: exact latency formulas, dependencies, lanes, value ranges."""

import dataclasses
import math

import pytest

from fbagen.fixed.datapath import Datapath, Dot, NodeKind, NodeRole, Requant
from fbagen.fixed.qformat import Overflow, Rounding
from fbagen.hdl.schedule import (MAC_DEPTH, check_datapath, dot_leaves, dot_terms, is_input_gate,
                                 node_ranges, op_results, op_sources, schedule)
from fbagen.config import Architecture

PAR, SER = Architecture.PARALLEL, Architecture.SERIAL


def _du_terms(dp):
    return len(dot_terms(next(op for op in dp.ops if op.dst == "du"), dp))


def test_parallel_latency_formula(hardware):
    _, fd = hardware
    dp = fd.datapath
    sch = schedule(dp, PAR)
    du = next(op for op in dp.ops if op.dst == "du")
    leaves = dot_leaves(dot_terms(du, dp), node_ranges(dp))
    # The ECP5's count (2 x 2 18-bit chunks for a wide term), the most of the multipliers.
    assert leaves == 43
    # y registered (1) + operand copies (1) + product leaves (1) + ceil(log2 leaves) tree
    # levels + round (1) + base (1) + saturation (1), then the integrator's sum (1) and the
    # DAC requantisation (1).
    assert sch.latency == 1 + 1 + 1 + math.ceil(math.log2(leaves)) + 1 + 1 + 1 + 1 + 1 == 14
    assert sch.interval == sch.commit_cycle + 1


@pytest.mark.parametrize("lanes", [1, 2, 3, 4, 7, 14, 20])
def test_serial_latency_formula(hardware, lanes):
    _, fd = hardware
    dp = fd.datapath
    sch = schedule(dp, SER, lanes)
    n = _du_terms(dp)
    # The DAC path goes first on the lanes: ceil(n/P) issue cycles, product leaves, their
    # sums, accumulate, the lane reduction tree when P > 1, rounding, base,
    # saturation; then the integrator's sum and the DAC.
    assert sch.lane_levels == 2         # 35-bit operand x 25-bit coefficient: 2 x 2 leaves
    want = 1 + math.ceil(n / lanes) + (MAC_DEPTH - 1) + sch.lane_levels + \
        math.ceil(math.log2(lanes)) + 3 + 1 + 1
    assert sch.latency == want
    assert sch.timing("du").start == 1


@pytest.mark.parametrize("arch,lanes", [(PAR, 1), (SER, 1), (SER, 2), (SER, 5)])
def test_every_operand_is_ready_before_it_is_read(hardware, arch, lanes):
    _, fd = hardware
    dp = fd.datapath
    sch = schedule(dp, arch, lanes)
    ready = {dp.inputs[0]: 1, **{n.name: 1 for n in dp.states()}}
    for t in sorted(sch.ops, key=lambda t: t.start):
        op = dp.ops[t.index]
        lane_op = arch is SER and isinstance(op, Dot) and dot_terms(op, dp)
        if lane_op:     # the terms are checked per slot below; the base with the rounding
            assert op.base is None or ready[op.base] <= t.ready - 3
        elif is_input_gate(op, dp):          # reads the adc_data port and a settled state
            assert t.start == 0 and t.ready == 1
        else:
            assert all(ready[s] <= t.start for s in op_sources(op))
        for d in op_results(op):
            ready[d] = t.ready_of(d)
    for s in sch.slots:                      # serial: each term after its source is ready
        if s.term is not None:
            assert ready[s.term.src] <= s.cycle
    assert max(t.ready for t in sch.ops) <= sch.commit_cycle


@pytest.mark.parametrize("lanes", [1, 2, 3, 5])
def test_serial_slots_cover_every_term_once(hardware, lanes):
    _, fd = hardware
    dp = fd.datapath
    sch = schedule(dp, SER, lanes)
    seen = [(s.op, s.term) for s in sch.slots if s.term is not None]
    want = [(k, t) for k, op in enumerate(dp.ops) if isinstance(op, Dot)
            for t in dot_terms(op, dp)]
    assert sorted(seen, key=repr) == sorted(want, key=repr)
    cells = [(s.cycle, s.lane) for s in sch.slots]
    assert len(cells) == len(set(cells))     # one term per lane per cycle
    assert {s.lane for s in sch.slots} <= set(range(lanes))


def test_a_term_reading_this_samples_node_is_issued_last(hardware):
    """A fractional-delay design reads du_eff in the observer update: it waits for it."""
    _, fd = hardware
    dp = fd.datapath
    k = next(i for i, op in enumerate(dp.ops) if op.dst == "xhat_next")
    op = dp.ops[k]
    op2 = dataclasses.replace(op, srcs=op.srcs + ("du_eff",), coefs=op.coefs + (12345,),
                              coef_fracs=op.coef_fracs + (20,))
    dp2 = dataclasses.replace(dp, ops=dp.ops[:k] + (op2,) + dp.ops[k + 1:])
    sch = schedule(dp2, SER, 2)
    du_eff_ready = sch.timing("u_next").ready
    slot = next(s for s in sch.slots if s.term is not None and s.term.src == "du_eff")
    assert slot.cycle >= du_eff_ready
    assert slot.cycle == max(s.cycle for s in sch.slots if s.op == k)


def test_node_ranges_hold_formats_and_the_exact_delta(hardware):
    _, fd = hardware
    dp = fd.datapath
    rng = node_ranges(dp)
    exact = {op.dst for op in dp.ops if isinstance(op, Dot) and dp.is_exact(op)}
    assert exact == {"muhat_less_du_km10_next"}   # a difference, exact by construction
    for n in dp.nodes:
        lo, hi = rng[n.name]
        if n.role is NodeRole.ESTIMATE_INIT or n.name in exact:   # exact: within the format
            assert n.fmt.min_code <= lo <= hi <= n.fmt.max_code
        elif n.name != "du_eff":
            assert (lo, hi) == (n.fmt.min_code, n.fmt.max_code) or n.kind is NodeKind.STATE
    u = dp.fmt("u")
    assert rng["du_eff"] == (u.min_code - u.max_code, u.max_code - u.min_code)


def _tiny(**kw):
    from fbagen.fixed.datapath import Node
    from fbagen.fixed.qformat import QFormat
    nodes = (Node("y", QFormat(8, 0), NodeKind.INPUT, 1.0, ""),
             Node("a", QFormat(8, 0), NodeKind.COMB, 1.0, ""))
    base = dict(nodes=nodes, ops=(Requant("a", "y", Rounding.FLOOR, Overflow.SATURATE),),
                updates=(), inputs=("y",), outputs=(("dac", "a"), ("accel", "a")))
    base.update(kw)
    return Datapath(**base)


@pytest.mark.parametrize("change,message", [
    (dict(inputs=()), "datapath.inputs must hold exactly one node (one axis per core), not 0"),
    (dict(outputs=(("dac", "a"),)), "datapath.outputs must include the role 'accel', "
                                    "not only ['dac']"),
    (dict(ops=(Requant("a", "b", Rounding.FLOOR, Overflow.SATURATE),)),
     "datapath.ops[0] (a) must read the input, a state or an earlier operation's result, "
     "not 'b'"),
    (dict(ops=(Requant("y", "y", Rounding.FLOOR, Overflow.SATURATE),)),
     "datapath.ops[0] must write a comb node, not 'y'"),
    (dict(updates=(("a", "y"),)), "datapath.updates must assign state nodes, not 'a'"),
])
def test_check_datapath_messages(change, message):
    with pytest.raises(ValueError) as exc:
        check_datapath(_tiny(**change))
    assert str(exc.value) == message
