"""Commit with automatic rollback: the rule (coefbank.Probation) and the bit-true model's bank.

The closed-loop acceptance: examples/runtime.toml at rest with the truth plant,
the MPC gain negated (every coefficient of the increment's row, -1 x) committed
at sample 100 as a raw set (no `fbagen tune`): the loop loses lock 48 samples
later, the bank rolls back at the next sample by itself and the supervisor
re-locks on the design's set 2.4 ms later. Without the window (PROBATION 0)
the same set keeps the loop out of lock.
"""

import numpy as np
import pytest

from fbagen.fixed.bittrue import BitTrue, run_schedule
from fbagen.fixed.coefbank import DEFAULT_PROBATION, BankEvent, Probation, coefficients
from fbagen.fixed.loop import run_fixed_loop
from fbagen.fixed.loops import scenario_inputs


def test_the_rule_commits_counts_down_and_rolls_back():
    st = Probation()
    event, st = st.boundary(True, 3)
    assert event is BankEvent.COMMIT and st == Probation(3) and st.on_probation
    event, st = st.boundary(True, 2)                 # over a set still on probation
    assert event is BankEvent.RECOMMIT and st.left == 2
    st = st.after(False)
    _, st = st.boundary(False, 9)
    assert st == Probation(1)                        # the window's last sample
    st = st.after(True)
    assert st.doomed
    event, st = st.boundary(True, 5)                 # the rollback comes before the commit
    assert event is BankEvent.ROLLBACK and st == Probation(0, False, 1, True)
    assert st.after(True) == st                      # off probation: a loss changes nothing
    event, st = st.boundary(True, 0)                 # PROBATION 0: good at once
    assert event is BankEvent.COMMIT and st == Probation(0, False, 1, False)
    event, st = Probation(1).boundary(True, 4)       # the window is over at this boundary
    assert event is BankEvent.COMMIT
    assert Probation(rollbacks=(1 << 32) - 1, doomed=True, left=2).boundary(False, 0)[1] \
        .rollbacks == 0


def test_bittrue_checks_its_probation(hw):
    dp = hw[2].datapath
    with pytest.raises(TypeError, match=r"^probation must be an integer, not str$"):
        BitTrue(dp, probation="5")
    with pytest.raises(ValueError, match=r"^probation must be a number of samples from 0 to "
                                         r"4294967295, not 4294967296$"):
        BitTrue(dp, probation=1 << 32)
    assert BitTrue(dp).window == 0 and DEFAULT_PROBATION == 5000


@pytest.fixture(scope="module")
def at_rest(runtime_cfg, runtime_fd, negated_gain):
    """``(run, run without a window)``: the negated gain committed at sample 100, in the
    ``noise`` scenario (1e-4 g/rtHz and the ADC's noise: at rest)."""
    cfg, fd = runtime_cfg, runtime_fd
    f0, f1, v = scenario_inputs(cfg, cfg.scenario("noise"), 700)
    args = (fd.datapath, fd.truth, cfg.adc.lsb, cfg.adc.bits, cfg.dac.lsb, f0, f1, v)
    bad = ((100, negated_gain),)
    return (run_fixed_loop(*args, schedule=bad, probation=cfg.hdl.probation_samples),
            run_fixed_loop(*args, schedule=bad, probation=0))


def _edges(lock):
    lock = np.asarray(lock)
    lost = np.flatnonzero((lock[1:] != 0) & (lock[:-1] == 0)) + 1
    relock = np.flatnonzero((lock[1:] == 0) & (lock[:-1] != 0)) + 1
    return lost, relock


def test_a_destabilising_set_rolls_back_and_the_loop_relocks(at_rest, runtime_cfg):
    run, _ = at_rest
    lost, relock = _edges(run.lock)
    assert run.rollbacks == (lost[0] + 1,)           # the boundary after the loss
    back = run.rollbacks[0]
    assert 100 < back <= 100 + runtime_cfg.hdl.probation_samples     # inside the window
    assert back - 100 == 49
    assert len(relock) == 1 and relock[0] - back == 242               # 2.42 ms <= 20 ms
    assert relock[0] - back <= 0.020 * runtime_cfg.rate_hz
    assert (run.lock[relock[0]:] == 0).all() and run.lock_losses[-1] == 1
    # Re-locked on the design's own set, the mass goes back to rest (the bad set had 7.7 um).
    assert np.abs(run.x[-100:]).max() < 0.5 and np.abs(run.x[100:back]).max() > 5


def test_without_the_window_the_same_set_stays_out_of_lock(at_rest):
    run, bare = at_rest
    assert bare.rollbacks == () and bare.lock_losses[-1] >= 2
    np.testing.assert_array_equal(bare.dac[:run.rollbacks[0]], run.dac[:run.rollbacks[0]])
    assert (bare.lock[-200:] != 0).any()


def test_a_commit_waits_for_a_rollback(runtime_fd, negated_gain):
    """A commit pending at the boundary a rollback takes: it takes effect one sample later
    (the bank's order); run_schedule on open-loop codes that rail the DAC."""
    dp = runtime_fd.datapath
    bt = BitTrue(dp, probation=50)
    bad, reset = negated_gain, coefficients(dp)
    events = []
    for k, code in enumerate([0] * 5 + [130000] * 40):
        if k == 2:
            bt.load(bad)
        if bt.bank.doomed and not bt.pending:
            bt.load(bad)                            # again, into the rollback's boundary
        bt.step(code)
        events.append(bt.event)
    back = events.index(BankEvent.ROLLBACK)
    assert events[2] is BankEvent.COMMIT and events[back + 1] is BankEvent.COMMIT
    assert bt.values == bad and bt.good == reset and bt.bank.rollbacks >= 1
    outs = run_schedule(dp, [0] * 5 + [130000] * 40, ((2, bad),), probation=50)
    assert [o.status.lock for o in outs][:back] == [o.status.lock for o in
                                                    run_schedule(dp, [0] * 5 + [130000] * 40,
                                                                 ((2, bad),))][:back]
