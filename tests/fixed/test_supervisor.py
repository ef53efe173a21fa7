"""The lock supervisor (fbagen.fixed.datapath.Supervise) in the bit-true loop.

LOCKED: after ``detect`` consecutive samples with the DAC saturated, lock is
lost (a railed ADC alone is gated, fbagen.fixed.datapath.Gate). ACQUIRE: the coil holds the slow average of U from
before the loss and the observer is re-initialised from the measurement every
sample (X = y, X' = 0, mu1 = X / G0); after ``hold_min`` samples the
controller re-engages as soon as the ADC is in range and |X| is within
``engage``. Measured on examples/hardware.toml over the issue's grid (1 g,
200 Hz sine, 1.5 LSB ADC noise; ``/tmp`` script in the report): every case
re-locks, worst about 1200 samples (12 ms) after the overload ends. The cases below are the hardest of each kind.
"""

import math

import numpy as np
import pytest

from fbagen.config import SupervisorSpec
from fbagen.cosim.faults import recovery
from fbagen.fixed.bittrue import supervise
from fbagen.fixed.datapath import LockState, NodeRole, Supervise
from fbagen.fixed.loop import run_fixed_loop
from fbagen.fixed.qformat import QFormat
from fbagen.fixed.quantize import SupervisorLimits, build_datapath, supervisor_limits

K0, TAIL = 1000, 2500
RELOCK = 2000                      # 20 ms at 100 kHz: the acceptance


def unsupervised(fd):
    dp = fd.datapath
    ib = {n.name: n.fmt.int_bits for n in dp.nodes}
    return build_datapath(fd.realisation, fd.word_lengths, fd.adc_bits, fd.dac_bits, ib,
                          SupervisorSpec(enable=False))


def case(cfg, fd, truth, dp, *, shock=None, stuck=None, phase_deg=0.0):
    """A 1 g, 200 Hz sine with one overload from ``K0``; returns ``(run, overload end)``."""
    n = K0 + (shock[1] if shock else stuck[0]) + TAIL
    t = np.arange(n + 1) * cfg.t0
    f = np.sin(2 * np.pi * 200.0 * (t - K0 * cfg.t0) + math.radians(phase_deg))
    mask, code = np.zeros(n, bool), np.zeros(n, np.int64)
    if shock:
        f[K0:K0 + shock[1] + 1] += shock[0]
        end = K0 + shock[1]
    else:
        mask[K0:K0 + stuck[0]], code[:] = True, stuck[1]
        end = K0 + stuck[0]
    f0 = f[:-1, None].copy()
    f1 = f[1:, None].copy()
    f1[end - 1] -= shock[0] if shock else 0.0          # the shock ends with its last period
    v = np.random.default_rng(1).normal(0.0, cfg.adc.noise_rms_lsb * cfg.adc.lsb, (n, 1))
    run = run_fixed_loop(dp, truth, fd.adc_lsb, fd.adc_bits, fd.dac_lsb, f0, f1, v,
                         record_states=False, adc_override=(mask, code))
    return run, end


def lock_word(fd, run, name):
    names = fd.datapath.saturating_ops()
    return (run.flags >> names.index(name)) & 1


CASES = {
    "shock_25g_2ms_45deg": dict(shock=(25.0, 200), phase_deg=45.0),
    "shock_100g_10ms_180deg": dict(shock=(100.0, 1000), phase_deg=180.0),
    "shock_25g_0.1ms_270deg": dict(shock=(25.0, 10), phase_deg=270.0),
    "stuck_500_at_0": dict(stuck=(500, 0)),
}


@pytest.mark.parametrize("name", list(CASES))
def test_the_loop_relocks_within_20_ms(hw, name):
    cfg, _, fd, _, truth = hw
    run, end = case(cfg, fd, truth, fd.datapath, **CASES[name])
    rec = recovery(run.x, K0, end, window=500)
    print(f"\n{name}: peak {rec.peak:.4g} um, recovery {rec.samples} samples, "
          f"{run.events['lock_next']} loss(es) of lock")
    assert rec.samples is not None and rec.samples <= RELOCK, rec
    assert run.events["lock_next"] >= 1 and lock_word(fd, run, "lock_next")[-1] == 1
    # locked again at the end, and nothing saturates in the last 500 samples
    assert run.count[-1] == run.count[-500]


# (A stuck ADC no longer needs it: the retuned example's loop rides 500 samples at 0 out.)
@pytest.mark.parametrize("name", ["shock_25g_2ms_45deg", "shock_100g_10ms_180deg"])
def test_without_the_supervisor_lock_is_lost(hw, name):
    cfg, _, fd, _, truth = hw
    run, end = case(cfg, fd, truth, unsupervised(fd), **CASES[name])
    assert recovery(run.x, K0, end, window=500).samples is None


def test_the_thresholds_derive_from_the_design(hw):
    cfg, _, fd, _, _ = hw
    lim = supervisor_limits(fd.realisation, cfg.adc.bits, SupervisorSpec())
    # the loop delay; the delay + 3; a tenth of the ADC range; 2**12 samples >= 30 x 117
    assert lim == SupervisorLimits(detect=10, hold_min=13, engage=13107, ema_shift=12)
    assert 110 < fd.realisation.plant_tau_samples < 125      # 1 / (zeta omega_n) = 1.17 ms
    given = SupervisorSpec(detect_samples=3, hold_samples=40, engage_codes=99, ema_shift=5)
    assert supervisor_limits(fd.realisation, cfg.adc.bits, given) == \
        SupervisorLimits(detect=3, hold_min=40, engage=99, ema_shift=5)
    sup, = [op for op in fd.datapath.ops if isinstance(op, Supervise)]
    # examples/hardware.toml sets detect_samples = 1 (its rail limit cycle passes through 0)
    assert cfg.supervisor.detect_samples == 1
    assert (sup.detect, sup.hold_min, sup.engage_codes, sup.ema_shift) == (1, 13, 13107, 12)
    assert fd.datapath.the(NodeRole.LOCK_STATE) == "lock"
    assert fd.datapath.the(NodeRole.LOSSES) == "lock_losses"


def test_supervise_steps():
    """The state machine on integers: detection, the loss counter, the hold, the engage."""
    op = Supervise("y", "un", "u", "s", "c", "l", "uh", "s2", "c2", "l2", "uh2", "h",
                   margin=0, detect=3, hold_min=2, engage_codes=10, ema_shift=2)
    adc, dac = QFormat(8, 0), QFormat(6, 0)
    top = 3

    def step(st, y, un, u=None):
        s, c, l_, uh = st
        out = supervise(op, (y, un, uh if u is None else u, s, c, l_, uh), adc, dac, top)
        assert out[4] == out[0]                               # hold is the next state
        return out[:4]

    st = (LockState.LOCKED, 0, 0, 0)
    st = step(st, 0, 0, u=8)
    assert st == (0, 0, 0, 2)                                 # the average: 0 + (8 - 0) >> 2
    assert step(st, 127, 0, u=10) == (0, 0, 0, 4)             # railed: no loss (gated)
    st = step(step(st, 0, 31), 127, -32)                      # saturated DAC
    assert st == (0, 2, 0, 2)
    st = step(st, 0, 0)
    assert st == (0, 0, 0, 2)                                 # a good sample clears the run
    st = step(step(step(st, -128, 31), 0, -32), 0, 31)
    assert st == (LockState.ACQUIRE, 0, 1, 2)                 # lost: one loss, hold the average
    st = step(st, 50, 0)                                      # held 1 sample: no engage yet
    assert st == (1, 1, 1, 2)
    st = step(st, 50, 0)                                      # held long enough, |X| too large
    assert st == (1, 2, 1, 2)
    assert step(st, 127, 0) == (1, 2, 1, 2)                   # railed: no engage
    assert step(st, -10, 0) == (LockState.LOCKED, 0, 1, 2)     # in range and near zero
    st = (LockState.LOCKED, 2, top, 2)
    assert step(st, 0, 31) == (LockState.ACQUIRE, 0, top, 2)   # the loss counter saturates
