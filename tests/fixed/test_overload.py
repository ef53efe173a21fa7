"""The overload recovery table (fbagen.fixed.overload) and the lock definition (fbagen.fixed.lock).

The definition of "locked" is checked on figures (synthetic tracking errors
whose recovery is known in closed form); the table on short runs of the real
design: a fault of size zero re-locks at 0 ms, an overload the loop cannot
leave within the run reports not re-locked. Nothing here depends on how well
today's controller recovers. (The table's hardware spot check is
tests/cosim/test_cosim_overload.py's.)
"""

import numpy as np
import pytest

import fbagen.fixed.loops as loops
import fbagen.fixed.overload as overload
from fbagen.cosim.check import bittrue_vectors
from fbagen.errors import DesignError
from fbagen.fixed.batch import BatchRefused
from fbagen.fixed.bittrue import COUNTER_BITS
from fbagen.fixed.faults import Fault, FaultKind, apply_shocks
from fbagen.fixed.loop import run_fixed_loop
from fbagen.fixed.loops import Engine, run_loops
from fbagen.fixed.lock import LockCriterion, default_criterion, lock_recovery, tracking_error
from fbagen.fixed.overload import (Background, OverloadCase, case_input, default_grid,
                                   length_groups, overload_table, run_cases, stacked_inputs)
from fbagen.model.truth import truth_plant


@pytest.fixture(scope="module")
def hardware(hw):
    """``(cfg, fixed design)`` of examples/hardware.toml."""
    cfg, _, fd, _, _ = hw
    return cfg, fd


CRIT = LockCriterion(window=100, factor=2.0, hold=50, floor=1e-3)


def burst(n=1000, end=400, d=60, level=1.0, big=10.0):
    """``level`` everywhere, ``big`` over ``end .. end + d - 1``."""
    e = np.full(n, level)
    e[end:end + d] = big
    return e


# ------------------------------------------------------------------ the definition, on figures

def test_a_burst_recovers_when_no_window_sees_more_than_it_allows():
    """A window with j burst samples has rms sqrt(1 + 99 j / W): <= 2 for j <= 3 (W = 100)."""
    rel = lock_recovery(burst(), 300, 400, CRIT)
    assert rel.pre_rms == pytest.approx(1.0) and rel.threshold == pytest.approx(2.0)
    assert rel.relocked and rel.samples == 60 - 3
    assert rel.peak_rms == pytest.approx(np.sqrt((40 + 100 * 60) / 100))


def test_no_fault_relocks_at_zero_and_a_late_burst_does_not():
    assert lock_recovery(np.ones(1000), 300, 400, CRIT).samples == 0
    # the burst ends too late for the hold (50 window starts) before the run ends
    late = lock_recovery(burst(d=460), 300, 400, CRIT)
    assert not late.relocked and late.samples is None
    # a burst that never ends
    assert lock_recovery(burst(d=600), 300, 400, CRIT).samples is None


def test_the_floor_is_the_threshold_of_a_noiseless_loop():
    e = np.zeros(1000)
    e[450] = 5e-3                              # one sample: rms 5e-4 in any window, < floor
    assert lock_recovery(e, 300, 400, CRIT).samples == 0
    e[450] = 5e-2                              # rms 5e-3 > floor: windows from 351 to 450 see it
    assert lock_recovery(e, 300, 400, CRIT).samples == 51


def test_the_criterion_and_the_windows_are_checked():
    with pytest.raises(DesignError, match="lock criterion window must be a positive integer"):
        LockCriterion(window=0, factor=2.0, hold=1, floor=0.0)
    with pytest.raises(DesignError, match="lock criterion factor must be a finite number of at "
                                          "least 1, not 0.5"):
        LockCriterion(window=10, factor=0.5, hold=1, floor=0.0)
    with pytest.raises(ValueError, match="one window before the overload"):
        lock_recovery(np.ones(1000), 50, 400, CRIT)


def test_the_tracking_error_is_f_minus_the_delayed_feedback():
    f = np.ones(8)
    dac = np.array([4, 4, 4, 4, 4, 4, 4, 4])
    np.testing.assert_array_equal(tracking_error(f, dac, 0.25, 3), [1, 1, 1, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(tracking_error(f, dac, 0.25, 0), np.zeros(8))


# ------------------------------------------------------------------ the grid and the faults

def test_the_grid_covers_issue_11(hardware):
    cfg, _ = hardware
    cases = default_grid(cfg)
    groups = [c.group for c in cases]
    assert groups.count("adc glitch") == 16 and groups.count("adc stuck") == 4
    shocks = [c for c in cases if c.group == "shock"]
    assert len(shocks) == 3 * 4 * 9
    assert {(c.faults[0].amplitude, c.faults[0].n) for c in shocks} == \
        {(a, n) for a in (5.0, 25.0, 100.0) for n in (10, 100, 200, 1000)}
    phases = sorted({c.phase_deg for c in shocks if c.background is Background.SINE})
    np.testing.assert_allclose(phases, np.arange(8) * 45.0, atol=0.5)
    sus = [c for c in cases if c.group == "sustained"]
    assert [c.faults[0].amplitude for c in sus] == [5.0, 1.25 * cfg.dac.full_scale]
    assert all(c.faults[0].kind is FaultKind.OVERRANGE and c.faults[0].n == 100_000
               for c in sus)


def test_an_overrange_fault_replaces_the_input():
    f0, f1 = apply_shocks((Fault.overrange(2, 3, 5.0), Fault.shock(1, 3, 1.0)),
                          np.ones((6, 1)), np.full((6, 1), 2.0))
    np.testing.assert_array_equal(f0[:, 0], [1, 2, 5, 5, 5, 1])
    np.testing.assert_array_equal(f1[:, 0], [2, 3, 5, 5, 5, 2])
    with pytest.raises(DesignError, match="a overrange fault needs amplitude"):
        Fault(FaultKind.OVERRANGE, 3, 2)
    assert str(Fault.overrange(3, 2, 5.0)) == "overrange of 5 from sample 3 for 2"


def test_the_loop_takes_adc_rewrites_and_counts_every_event(hardware):
    """run_fixed_loop(adc_override=...): the codes forced; hits add up past the counter's top."""
    cfg, fd = hardware
    case = OverloadCase("t", "rail", Background.REST, (Fault.rail(200, 1),), 700)
    li = case_input(cfg, case)
    truth = truth_plant(cfg.plant, cfg.delay_s, cfg.t0)
    run = run_fixed_loop(fd.datapath, truth, cfg.adc.lsb, cfg.adc.bits, cfg.dac.lsb, li.f0,
                         li.f1, li.noise, record_states=False, adc_override=li.override)
    assert run.adc[200] == (1 << (cfg.adc.bits - 1)) - 1
    want = bittrue_vectors(fd.datapath, run.adc)
    np.testing.assert_array_equal(run.dac, want.dac)
    np.testing.assert_array_equal(run.count, want.count)
    assert int(run.hits.sum()) == sum(run.events.values())
    below = run.count < (1 << COUNTER_BITS) - 1
    np.testing.assert_array_equal(np.cumsum(run.hits)[below], run.count[below])


# ------------------------------------------------------------------ the table on the real design

def _short(cfg, faults, samples, bg=Background.SINE):
    return OverloadCase("t", "t", bg, faults, samples, 0.0)


def test_a_fault_of_size_zero_relocks_at_zero_ms(hardware):
    cfg, fd = hardware
    crit = LockCriterion(window=200, factor=2.0, hold=200, floor=2 * cfg.dac.lsb)
    case = _short(cfg, (Fault.shock(500, 50, 0.0),), 1200)
    table, runs = overload_table(cfg, fd, [case], criterion=crit)
    (row,) = table.rows
    assert row.relocked and row.recovery_ms == 0.0 and row.flagged == 0.0
    assert row.pre_rms > 0 and table.samples == 1200


def test_an_overload_the_loop_cannot_leave_in_the_run_is_not_relocked(hardware):
    """40 g held (beyond the DAC's 32 g) to near the end: no hold is left before the run ends."""
    cfg, fd = hardware
    crit = LockCriterion(window=200, factor=2.0, hold=200, floor=2 * cfg.dac.lsb)
    case = _short(cfg, (Fault.overrange(500, 450, 40.0),), 1200)
    table, _ = overload_table(cfg, fd, [case], criterion=crit)
    (row,) = table.rows
    assert not row.relocked and row.recovery_ms is None
    assert row.flagged > 0.5 and row.events > 0     # from when U reaches the DAC rail
    assert row.peak_rms > 10 * row.pre_rms
    s = table.as_json()
    assert s["relocked"] == 0 and s["worst_recovery_ms"] is None
    assert s["groups"][0]["cases"] == 1 and s["rows"][0]["relocked"] is False


def _spy(monkeypatch, calls):
    real = overload.run_loops

    def spy(fd, inputs, engine=Engine.AUTO, **kwargs):
        calls.append((inputs.f0.shape, engine))
        return real(fd, inputs, engine, **kwargs)

    monkeypatch.setattr(overload, "run_loops", spy)


def test_every_case_runs_through_the_one_front(hardware, monkeypatch):
    """run_cases calls run_loops only: a small group case by case on the interpreter
    (AUTO), as one batch with Engine.BATCH; the same words either way."""
    cfg, fd = hardware
    calls = []
    _spy(monkeypatch, calls)
    cases = [_short(cfg, (Fault.rail(300, 2),), 500), _short(cfg, (Fault.stuck(300, 5, 0),), 500)]
    plain = run_cases(cfg, fd, cases)
    assert calls == [((1, 500), Engine.INTERPRETER)] * 2
    calls.clear()
    runs = run_cases(cfg, fd, cases, engine=Engine.BATCH)
    assert calls == [((2, 500), Engine.BATCH)]
    for a, b in zip(runs, plain):
        for k in ("adc", "dac", "accel", "flags", "count", "hits", "x"):
            np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
        assert a.events == b.events
    with pytest.raises(TypeError, match="engine must be an Engine"):
        run_cases(cfg, fd, cases, engine="batch")


def test_cases_of_similar_length_share_a_batch():
    assert length_groups([800, 5000, 700, 875, 4100]) == [[2, 0, 3], [4, 1]]
    assert length_groups([]) == []


def test_the_batch_engine_gives_the_interpreters_rows(hardware, monkeypatch):
    """Eight cases of 700-850 samples in one batch (padded), one alone (the interpreter):
    rows, words, hits and events equal to the interpreter's."""
    cfg, fd = hardware
    calls = []
    _spy(monkeypatch, calls)
    crit = LockCriterion(window=100, factor=2.0, hold=100, floor=2 * cfg.dac.lsb)
    rest = Background.REST
    cases = [_short(cfg, (Fault.rail(300, 2),), 700),
             _short(cfg, (Fault.overrange(300, 300, 40.0),), 800),
             _short(cfg, (Fault.shock(300, 100, 100.0),), 850, rest),
             _short(cfg, (Fault.stuck(300, 50, 0),), 2000),
             _short(cfg, (Fault.stuck(300, 50, 0),), 750),
             _short(cfg, (Fault.rail(300, 50, high=False),), 700, rest),
             _short(cfg, (Fault.shock(320, 100, 25.0),), 820),
             _short(cfg, (Fault.overrange(300, 200, 5.0),), 760),
             _short(cfg, (Fault.shock(300, 20, 5.0),), 780, rest)]
    tb, rb = overload_table(cfg, fd, cases, criterion=crit)
    assert calls == [((8, 850), Engine.AUTO), ((1, 2000), Engine.INTERPRETER)]
    assert overload.MIN_BATCH == 8
    ti, ri = overload_table(cfg, fd, cases, criterion=crit, engine=Engine.INTERPRETER)
    assert (tb.engine, ti.engine) == ("batch", "interpreter")
    assert tb.rows == ti.rows
    assert not tb.rows[1].relocked and tb.rows[1].events > 0   # padded, and saturating
    for a, b in zip(rb, ri):
        for k in ("adc", "dac", "accel", "flags", "count", "hits", "x"):
            np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
        assert a.events == b.events


def test_the_interpreter_runs_the_grid_when_the_batch_engine_refuses(hardware, monkeypatch):
    cfg, fd = hardware

    def refuse(*args, **kwargs):
        raise BatchRefused("no", node="u", width=70, op_type="Dot")

    monkeypatch.setitem(loops._REGISTRY, Engine.BATCH, refuse)
    case = _short(cfg, (Fault.rail(300, 2),), 500)
    table, _ = overload_table(cfg, fd, [case] * overload.MIN_BATCH,
                              criterion=LockCriterion(100, 2.0, 50, 1e-3))
    assert table.engine == "interpreter" and table.as_json()["engine"] == "interpreter"
    with pytest.raises(BatchRefused):
        run_loops(fd, stacked_inputs(truth_plant(cfg.plant, cfg.delay_s, cfg.t0),
                                     [case_input(cfg, case)] * overload.MIN_BATCH),
                  Engine.BATCH)


def test_the_default_criterion(hardware):
    cfg, _ = hardware
    c = default_criterion(cfg)
    assert (c.window, c.factor, c.hold) == (500, 2.0, 1000)
    assert c.floor == 2 * cfg.dac.lsb
