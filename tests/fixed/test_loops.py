"""The bit-true front (fbagen.fixed.loops): either engine, the same arrays; AUTO's fallback."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import fbagen.fixed.loops as loops
from fbagen.fixed.batch import BatchRefused
from fbagen.fixed.batch_engine import batch_loops
from fbagen.fixed.loop import interpreter_loops, run_fixed_loop
from fbagen.fixed.loops import (BatchRun, Engine, EngineRefused, LoopInputs, register_engine,
                                registered_engines, run_loops)
from fbagen.model.plant import Plant
from fbagen.model.truth import truth_plant

K0 = 600
ARRAYS = ("adc", "dac", "accel", "flags", "count", "lock", "lock_losses", "x", "events",
          "final_states", "states", "node_hits")


def _inputs(cfg, truth, n=1500) -> LoopInputs:
    """Four runs on a 1 g, 200 Hz sine with ADC noise: no fault, a rail glitch, the ADC stuck
    at 0, a 25 g shock; the last on another plant (one sample more delay, +10 % natural
    frequency) from a displaced start."""
    t = np.arange(n + 1) * cfg.t0
    f = np.tile(np.sin(2 * np.pi * 200.0 * t + np.pi / 4), (4, 1))
    f[3, K0:K0 + 101] += 25.0
    mask, code = np.zeros((4, n), bool), np.zeros((4, n), np.int64)
    mask[1, K0:K0 + 5], code[1] = True, (1 << (cfg.adc.bits - 1)) - 1
    mask[2, K0:K0 + 300] = True
    noise = np.random.default_rng(5).normal(0.0, cfg.adc.noise_rms_lsb * cfg.adc.lsb, (4, n))
    p = cfg.plant
    other = truth_plant(Plant(p.mass, p.damping * 1.1, p.stiffness * 1.21, p.input_unit,
                              p.displacement_unit), cfg.delay_s + cfg.t0, cfg.t0)
    x0 = np.array([[0.0, 0.0]] * 3 + [[2.0, -1000.0]])
    return LoopInputs((truth, truth, truth, other), f[:, :-1], f[:, 1:], noise, x0,
                      (mask, code))


def _assert_same(a: BatchRun, b: BatchRun) -> None:
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.event_names, a.state_names) == (b.event_names, b.state_names)


def test_each_engine_gives_the_same_arrays(hw):
    """BATCH, INTERPRETER and AUTO on the supervised design through faults: every array
    equal, the recorded states and per-node hits too; each says which engine ran."""
    cfg, _, fd, _, truth = hw
    inputs = _inputs(cfg, truth)
    runs = {e: run_loops(fd, inputs, e, record_states=True, record_hits=True) for e in Engine}
    assert {e: r.engine for e, r in runs.items()} == {
        Engine.AUTO: Engine.BATCH, Engine.BATCH: Engine.BATCH,
        Engine.INTERPRETER: Engine.INTERPRETER}
    _assert_same(runs[Engine.BATCH], runs[Engine.INTERPRETER])
    _assert_same(runs[Engine.AUTO], runs[Engine.BATCH])
    br = runs[Engine.BATCH]
    assert br.events[1:].sum() > 0 and br.node_hits.sum() == br.events.sum()
    # the rows are run_fixed_loop's, on the design's converters
    run = run_fixed_loop(fd.datapath, inputs.plants[3], fd.adc_lsb, fd.adc_bits, fd.dac_lsb,
                         inputs.f0[3][:, None], inputs.f1[3][:, None],
                         inputs.noise[3][:, None], x0=inputs.x0[3],
                         adc_override=(inputs.adc_override[0][3], inputs.adc_override[1][3]),
                         record_hits=True)
    np.testing.assert_array_equal(br.dac[3], run.dac)
    np.testing.assert_array_equal(br.x[3], run.x)
    np.testing.assert_array_equal(br.node_hits[3], run.node_hits)
    np.testing.assert_array_equal(run.node_hits.sum(axis=1), run.hits)


def test_without_noise_start_or_rewrites_the_engines_agree(hw):
    cfg, _, fd, _, truth = hw
    f = np.full((2, 400), 2.5)
    inputs = LoopInputs(truth, f, f)
    _assert_same(run_loops(fd, inputs, Engine.BATCH), run_loops(fd, inputs, Engine.INTERPRETER))


def test_auto_runs_the_interpreter_when_the_batch_engine_refuses(hw):
    """A 78-bit accel intermediate: BATCH refuses (EngineRefused), AUTO runs the
    interpreter, whose words are INTERPRETER's."""
    cfg, _, fd, _, truth = hw
    ops = tuple(dataclasses.replace(op, coef_fracs=tuple(cf - 40 for cf in op.coef_fracs))
                if op.dst == "accel" else op for op in fd.datapath.ops)
    wide = dataclasses.replace(fd, datapath=dataclasses.replace(fd.datapath, ops=ops))
    inputs = _inputs(cfg, truth, 300)
    with pytest.raises(BatchRefused) as info:
        run_loops(wide, inputs, Engine.BATCH)
    assert isinstance(info.value, EngineRefused)
    auto = run_loops(wide, inputs)
    assert auto.engine is Engine.INTERPRETER
    _assert_same(auto, run_loops(wide, inputs, Engine.INTERPRETER))


def test_progress_counts_the_fraction_run(hw):
    cfg, _, fd, _, truth = hw
    inputs = LoopInputs(truth, np.zeros((2, 10_001)), np.zeros((2, 10_001)))
    calls = []
    run_loops(fd, inputs, Engine.INTERPRETER, progress=lambda d, t: calls.append((d, t)))
    assert calls == [(10_000, 20_002), (20_001, 20_002)]


def test_the_engines_register_themselves():
    assert registered_engines() == (Engine.BATCH, Engine.INTERPRETER)
    assert loops.get_engine(Engine.BATCH) is batch_loops
    assert loops.get_engine(Engine.INTERPRETER) is interpreter_loops
    with pytest.raises(TypeError, match="engine must be Engine.BATCH or Engine.INTERPRETER"):
        register_engine(Engine.AUTO)
    with pytest.raises(ValueError, match="engine 'batch' is registered already"):
        register_engine(Engine.BATCH)(lambda *a, **k: None)
    with pytest.raises(TypeError, match="engine must be an Engine"):
        run_loops(None, None, "batch")


def test_the_inputs_are_checked(hw):
    cfg, _, _, _, truth = hw
    f = np.zeros((2, 10))
    with pytest.raises(ValueError, match=r"f0 must have shape \(batch, samples\)"):
        LoopInputs(truth, np.zeros(10), np.zeros(10))
    with pytest.raises(ValueError, match=r"f1 must have shape \(2, 10\), not \(2, 9\)"):
        LoopInputs(truth, f, np.zeros((2, 9)))
    with pytest.raises(ValueError, match="truth must be one TruthPlant or 2"):
        LoopInputs((truth,), f, f)
    with pytest.raises(ValueError, match="adc_override must be two arrays of shape"):
        LoopInputs(truth, f, f, adc_override=(np.zeros((2, 9), bool), np.zeros((2, 9), int)))
    li = LoopInputs(truth, f, f, x0=[1.0, 2.0])
    assert (li.runs, li.samples, li.plants) == (2, 10, (truth, truth))
    np.testing.assert_array_equal(li.x0, [[1.0, 2.0], [1.0, 2.0]])
