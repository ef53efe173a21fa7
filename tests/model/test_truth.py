"""The truth plant at another delay, and the loop setup made once from a design file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fbagen.config import load_config
from fbagen.design.synthesis import design_controller, loop_setup, make_loop
from fbagen.model.truth import truth_plant

ROOT = Path(__file__).resolve().parents[2]
MATRICES = ("phi", "gam_old", "gam_new", "psi0", "psi1")


@pytest.fixture(scope="module")
def cfg():
    return load_config(ROOT / "examples" / "hardware.toml")


@pytest.mark.parametrize("offset", [0.3, -2.0, 1.0, -0.75, 5.5])
@pytest.mark.parametrize("start", [0.0, 0.4])
def test_with_delay_is_a_fresh_truth_plant_bit_for_bit(cfg, start, offset):
    base = truth_plant(cfg.plant, cfg.delay_s + start * cfg.t0, cfg.t0)
    tau = cfg.delay_s + offset * cfg.t0
    moved, fresh = base.with_delay(tau), truth_plant(cfg.plant, tau, cfg.t0)
    assert moved.delay == fresh.delay
    for name in MATRICES:
        assert np.array_equal(getattr(moved, name), getattr(fresh, name)), name


def test_a_delay_that_splits_alike_gives_the_same_plant(cfg):
    truth = truth_plant(cfg.plant, cfg.delay_s, cfg.t0)
    # the hardware's delay: the derived analog part plus the digital latency
    digital = 137 / cfg.hdl.clock_hz
    assert truth.with_delay((cfg.delay_s - digital) + digital) is truth


def test_the_loop_setup_is_the_design_files(cfg):
    s = loop_setup(cfg)
    assert (s.adc_lsb, s.adc_bits, s.dac_lsb, s.dac_bits) == \
        (cfg.adc.lsb, cfg.adc.bits, cfg.dac.lsb, cfg.dac.bits)
    assert s.t0 == cfg.t0 and s.delay_samples == s.truth.delay.samples
    fresh = truth_plant(cfg.plant, cfg.delay_s, cfg.t0)
    for name in MATRICES:
        assert np.array_equal(getattr(s.truth, name), getattr(fresh, name)), name


def test_make_loop_runs_in_the_setup_it_is_given(cfg):
    s = loop_setup(cfg)
    design = design_controller(cfg)
    assert make_loop(cfg, design, setup=s).truth is s.truth
    other = make_loop(cfg, design, setup=s, truth_delay_s=cfg.delay_s + 0.5 * cfg.t0)
    fresh = make_loop(cfg, design, truth_delay_s=cfg.delay_s + 0.5 * cfg.t0)
    for name in MATRICES:
        assert np.array_equal(getattr(other.truth, name), getattr(fresh.truth, name)), name
