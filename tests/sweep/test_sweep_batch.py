"""The sweep's bit-true steps through the batch engine: the same results rows as the
interpreter, case by case, and the interpreter when the batch engine refuses.

One design of the hardware example (the Riccati gain and a one-step error
budget the first word lengths meet, as in the Dask tests), six cases of 200
samples with true delays of 9 to 12 samples and gain errors: a 6.5 g step that
saturates some, a gain error that leaves no plant; no delay-margin search.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from fbagen.config.sweep import ParamOp, Uncertainty, parse_sweep
from fbagen.config.table import read_toml
from fbagen.sweep import (BitTrueEngine, CaseStatus, bit_true_figures, build_design,
                          evaluate_case, evaluate_cases, expand)
from fbagen.fixed.overload import MIN_BATCH, overload_table
from fbagen.sweep.evaluate import _analytic, _Pending, recovery_cases, true_plant

HARDWARE = Path(__file__).resolve().parents[2] / "examples" / "hardware.toml"
DOC = read_toml(HARDWARE, "design file")

# A 6.5 g step: with the retuned example some true plants saturate and some do not
# (at 2.5 g none does; at 7 g most do).
EVALUATE = {"duration_s": 0.002, "step_amplitude": 6.5, "delay_margin_samples": 0}


@pytest.fixture(scope="module")
def product():
    p = build_design(DOC, str(HARDWARE.parent), "hardware",
                     (("mpc.method", ParamOp.SET, "riccati"),
                      ("fixed.rms_error_budget_lsb", ParamOp.SET, 2.0)))
    assert p.refusal is None
    return p


@pytest.fixture(scope="module")
def cases():
    spec = parse_sweep({"sweep": {"draws": 6, "seed": 8}, "uncertainty": [
        {"name": "delay_samples", "random": {"distribution": "uniform", "low": -2.0,
                                             "high": 2.0}},
        {"name": "gain_pct", "random": {"distribution": "normal", "mean": -50.0,
                                        "std": 40.0}}]},
        DOC, HARDWARE.parent, "hardware", "test")
    return expand(spec)


def test_batch_and_interpreter_give_the_same_results_rows(product, cases):
    batch = evaluate_cases(product, cases, **EVALUATE)
    interp = evaluate_cases(product, cases, engine=BitTrueEngine.INTERPRETER, **EVALUATE)
    assert [r.as_json() for r in batch] == [r.as_json() for r in interp]
    assert [r.as_json() for r in batch] == [evaluate_case(product, c, **EVALUATE).as_json()
                                            for c in cases]
    ok = [r for r in batch if r.status is CaseStatus.OK]
    # the rows differ: delays of both signs, saturating and clean runs, one refusal
    assert len(ok) == 5 and len({r.x_peak for r in ok}) == 5
    assert {r.saturation_events > 0 for r in ok} == {True, False}


def _steps(product, cases):
    pending = [p for p in (_analytic(product, c, **EVALUATE) for c in cases)
               if isinstance(p, _Pending)]
    return ([p.truth for p in pending], np.stack([p.f0 for p in pending]),
            np.stack([p.f1 for p in pending]), np.stack([p.noise for p in pending]))


def test_the_batch_engine_runs_them_and_a_refused_datapath_falls_back(product, cases):
    truths, f0, f1, noise = _steps(product, cases)
    assert sorted({t.delay.samples for t in truths}) == [9, 10, 11, 12]    # one ring per run
    fd = product.fixed
    figs, engine = bit_true_figures(fd, truths, f0, f1, noise)
    assert engine is BitTrueEngine.BATCH
    assert bit_true_figures(fd, truths, f0, f1, noise,
                            engine=BitTrueEngine.INTERPRETER) == (figs, BitTrueEngine.INTERPRETER)
    # a 75-bit accel intermediate: the batch engine refuses, the interpreter runs it
    dp = fd.datapath
    ops = tuple(dataclasses.replace(op, coef_fracs=tuple(cf - 40 for cf in op.coef_fracs))
                if op.dst == "accel" else op for op in dp.ops)
    wide = dataclasses.replace(fd, datapath=dataclasses.replace(dp, ops=ops))
    wide_figs, engine = bit_true_figures(wide, truths, f0, f1, noise)
    assert engine is BitTrueEngine.INTERPRETER
    assert wide_figs == bit_true_figures(wide, truths, f0, f1, noise,
                                         engine=BitTrueEngine.INTERPRETER)[0]


def test_the_recovery_column_is_the_overload_tables_verdict(product, cases):
    """recovery_ms / relocked: three overload rows per true plant in one batch call, judged
    as ``fbagen overload`` judges them (its table, through the interpreter, agrees)."""
    fd, cfg = product.fixed, product.cfg
    rows = evaluate_cases(product, cases[:3], recovery=True, **EVALUATE)
    ok = [(c, r) for c, r in zip(cases[:3], rows) if r.status is CaseStatus.OK]
    assert len(ok) >= 2 and all(r.relocked is not None for _, r in ok)
    names = [(c.name, c.background.value) for c in recovery_cases(cfg)]
    assert names == [("ADC at +FS x50", "rest"), ("shock 25 g 1 ms", "rest"),
                     ("shock 25 g 1 ms", "sine")]
    for c, r in ok[:2]:
        u = dict(c.uncertainty)
        true = dataclasses.replace(
            cfg, plant=true_plant(cfg.plant, u[Uncertainty.NATURAL_FREQUENCY_PCT],
                                  u[Uncertainty.DAMPING_PCT], u[Uncertainty.GAIN_PCT]),
            delay_s=cfg.delay_s + u[Uncertainty.DELAY_SAMPLES] * cfg.t0)
        table, _ = overload_table(true, fd, recovery_cases(true))
        assert table.engine == "batch" and len(table.rows) < MIN_BATCH      # run one by one
        assert r.relocked == all(row.relocked for row in table.rows)
        assert r.recovery_ms == (table.worst_recovery_ms if r.relocked else None)
    assert evaluate_cases(product, cases[:1], **EVALUATE)[0].recovery_ms is None   # not asked
