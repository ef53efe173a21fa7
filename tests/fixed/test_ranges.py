"""The overflow proof: bounds are never exceeded, and worst-case inputs approach them."""

import numpy as np
import pytest

from fbagen.fixed.batch import compile_datapath
from fbagen.fixed.datapath import NodeRole
from fbagen.fixed.linear import LinearLoop, LoopInput
from fbagen.fixed.loop import run_fixed_loop
from fbagen.fixed.ranges import (int_bits_for, peak_gains, rounding_error_bound,
                                worst_case_input)


def test_int_bits_for():
    assert int_bits_for(127.0, 0) == 8          # sQ8.0 holds 127
    assert int_bits_for(128.0, 0) == 9
    assert int_bits_for(0.75, 2) == 1           # sQ1.2: width 3, largest code 3 -> 0.75
    assert int_bits_for(1000.0, 5) == 11


def test_hardware_design_is_proved(hw):
    _, _, fd, _, _ = hw
    assert fd.overflow_proved
    for row in fd.proof:
        assert row.capacity >= row.bound, row


@pytest.mark.parametrize("node", ["u_next", "xhat", "vhat", "muhat", "du_km1"])
def test_worst_case_sequence_reaches_the_bound(hw, node):
    """The sign-matched input drives the node to >= 80 % of the acceleration part of its bound."""
    cfg, _, fd, _, truth = hw
    loop = LinearLoop(fd.datapath, truth, fd.adc_lsb, fd.dac_lsb)
    gains = peak_gains(loop)
    seq, k_peak = worst_case_input(gains, node, loop, fd.spec.input_full_scale)
    j = gains.node_names.index(node)
    f_part = fd.spec.input_full_scale * (gains.l1[j, loop.input_index(LoopInput.F0)] +
                                          gains.l1[j, loop.input_index(LoopInput.F1)])
    f = np.concatenate([seq, np.zeros(50)])[:, None]
    run = run_fixed_loop(fd.datapath, truth, fd.adc_lsb, fd.adc_bits, fd.dac_lsb, f, f)
    names = run.state_names
    if node in names:
        vals = np.array([s[names.index(node)] for s in run.states], float)
    else:                                   # U(k) is the integrator state of sample k+1
        vals = np.array([s[names.index("u")] for s in run.states], float)
    peak = np.max(np.abs(vals)) * 2.0 ** -fd.datapath.fmt(node if node != "u_next" else "u").frac_bits
    assert peak <= fd.bounds[node if node != "u_next" else "u"] * (1 + 1e-9)
    assert peak >= 0.8 * f_part, (peak, f_part)
    assert sum(run.events.values()) == 0


def test_the_delay_buffer_holds_the_applied_increment(hw):
    """The buffer records du_eff = U' - U, which the held coil makes up to twice the DAC
    range (U at a rail, U_hold the other way): its registers hold du_eff's format, not
    only the proved range of du (the retuned example's proved du is sQ20.8; a 20-bit-integer
    buffer register truncated what the bit-true model kept, and the batch engine refused
    the datapath for it)."""
    cfg, _, fd, _, _ = hw
    dp = fd.datapath
    eff = dp.fmt(dp.the(NodeRole.APPLIED_INCREMENT))
    assert eff.int_bits == cfg.dac.bits + 1
    # the increment too: a saturated du then always rails U, where the supervisor sees it
    # (with du's proved range alone, sQ20.8, du alternated +-FS inside the DAC range)
    assert dp.fmt("du").int_bits == eff.int_bits
    for b in dp.with_role(NodeRole.BUFFER):
        assert dp.fmt(b).int_bits >= eff.int_bits and dp.fmt(b).frac_bits == eff.frac_bits, b
    compile_datapath(dp, 1 << (cfg.adc.bits - 1))         # bounded: the batch engine runs it


def test_an_exact_dot_adds_no_rounding_error(hw):
    """The difference state's update ``mu1_hat - dU(k-l)`` (unit coefficients, the finer
    fraction of the two) never rounds: no error in the proof, and the bit-true run keeps
    the state equal to the difference of its parts."""
    cfg, _, fd, _, truth = hw
    dp = fd.datapath
    (d, a, b), = dp.differences
    upd = next(op for op in dp.ops if op.dst == f"{d}_next")
    assert dp.is_exact(upd) and rounding_error_bound(upd, dp) == 0.0
    du = next(op for op in dp.ops if op.dst == "du")
    assert not dp.is_exact(du) and rounding_error_bound(du, dp) > 0.0
    n = 400
    f = np.full((n, 1), 0.5 * fd.spec.input_full_scale)
    run = run_fixed_loop(dp, truth, fd.adc_lsb, fd.adc_bits, fd.dac_lsb, f, f)
    got = np.array([s[run.state_names.index(d)] for s in run.states])
    want = np.array([dp.consistent(dict(zip(run.state_names, s)))[d] for s in run.states])
    np.testing.assert_array_equal(got, want)
    assert np.ptp(got) > 1000                        # it really moves
