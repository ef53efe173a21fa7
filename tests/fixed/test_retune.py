"""A new coefficient set for built hardware: fit, structure, proof and criteria."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fbagen.config import load_config
from fbagen.errors import DesignError
from fbagen.fixed.bittrue import BitTrue
from fbagen.fixed.coefbank import coefficient_slots, coefficients, set_id
from fbagen.fixed.datapath import Dot
from fbagen.fixed.pipeline import fixed_design
from fbagen.fixed.quantize import quantize_coef, quantize_coef_at
from fbagen.fixed.retune import hardware_values, retune
from fbagen.design.synthesis import design_controller


def test_retune_keeps_every_format_and_changes_the_codes(runtime_retune, runtime_fd):
    r, hw = runtime_retune, runtime_fd.datapath
    assert r.previous == coefficients(hw)
    assert r.values != r.previous and r.changed == sum(
        a != b for a, b in zip(r.values, r.previous)) > 0
    assert r.set_id == set_id(r.values) != set_id(r.previous)
    assert coefficients(r.datapath) == r.values
    assert r.datapath.nodes == hw.nodes and r.datapath.updates == hw.updates
    for a, b in zip(hw.ops, r.datapath.ops):
        if isinstance(a, Dot):
            assert (a.srcs, a.coef_fracs, a.coef_bits) == (b.srcs, b.coef_fracs, b.coef_bits)
        else:
            assert a == b
    assert all(s.min_code <= v <= s.max_code for s, v in zip(coefficient_slots(hw), r.values))
    # the codes are the new float coefficients at the hardware's exponents
    for s, v in zip(coefficient_slots(hw), r.values):
        op = r.datapath.ops[s.op]
        assert v == quantize_coef_at(op.float_coefs[s.term], s.coef_frac)
    # the re-checked criteria (measured: 10 of 29 slots, 0.30 LSB, -22.8 dB in band)
    assert r.one_step_rms_lsb <= 0.5 and r.noise_ratio_in_band_db <= -20
    assert r.min_margin >= 1 and r.fixed.overflow_proved
    # the new set changes what the hardware computes
    a, b = BitTrue(hw), BitTrue(r.datapath)
    outs = [(a.step(c), b.step(c)) for c in [0, 3000, -3000, 9000] * 30]
    assert any(x != y for x, y in outs)


def test_retune_to_the_same_file_gives_the_hardware_set(runtime_cfg, runtime_fd):
    r = retune(runtime_cfg, runtime_fd, hardware=hardware_values(runtime_cfg))
    assert r.values == coefficients(runtime_fd.datapath) and r.changed == 0
    assert r.datapath.ops == runtime_fd.datapath.ops


def test_a_hardware_value_is_refused_with_its_key(runtime_cfg, runtime_fd):
    hw = hardware_values(runtime_cfg)
    cfg = dataclasses.replace(runtime_cfg, supervisor=dataclasses.replace(
        runtime_cfg.supervisor, detect_samples=3))
    with pytest.raises(DesignError) as e:
        retune(cfg, runtime_fd, hardware=hw)
    assert str(e.value) == ("supervisor.detect_samples must be 1 as in the hardware (only "
                            "coefficients change at runtime), not 3")
    cfg = dataclasses.replace(runtime_cfg, adc=dataclasses.replace(runtime_cfg.adc,
                                                                   full_scale=70.0))
    with pytest.raises(DesignError) as e:       # without the build's values: what fd records
        retune(cfg, runtime_fd)
    assert str(e.value) == ("adc.full_scale must be 75.0 as in the hardware (only "
                            "coefficients change at runtime), not 70.0")


def test_ranges_that_do_not_fit_are_refused(runtime_cfg, runtime_fd, tmp_path,
                                            make_runtime_variant):
    # a quarter of the MPC weights: the loop is gentler and X can reach beyond the ADC
    path = make_runtime_variant(tmp_path, "gentle", "q_state = [8.0e6, 0.0, 2.0e5]",
                           "q_state = [2.0e6, 0.0, 5.0e4]")
    with pytest.raises(DesignError) as e:
        retune(load_config(path), runtime_fd, hardware=hardware_values(runtime_cfg))
    assert str(e.value) == (
        "fixed.input_full_scale: overflow not provable: the displacement can reach 84.5 um, "
        "beyond the ADC full scale 75 (lower fixed.input_full_scale or raise "
        "adc.full_scale), in the hardware's formats")


def test_a_code_beyond_its_slot_is_refused(tuned_toml, runtime_cfg):
    # hardware built for mu_step_std = 0.01, retuned back to 0.1: the X gain of du grows
    # 3.6x past the exponent its slot was given
    cfg = load_config(tuned_toml)
    fd = fixed_design(cfg, design_controller(cfg))[0]
    with pytest.raises(DesignError) as e:
        retune(runtime_cfg, fd, hardware=hardware_values(cfg))
    assert str(e.value) == (
        "tune: coefficient 0 (du <- xhat) = -43.5668 needs code -356899 at 2**-13, beyond "
        "its 18-bit slot (-131072 .. 131071): the new set does not fit the hardware's formats")


def test_another_structure_is_refused(runtime_cfg, runtime_fd):
    # without the supervisor the datapath has no gate: another structure
    sup = dataclasses.replace(runtime_cfg.supervisor, enable=False)
    cfg = dataclasses.replace(runtime_cfg, supervisor=sup)
    with pytest.raises(DesignError) as e:
        retune(cfg, runtime_fd)
    assert str(e.value) == ("tune: the new design has no node 'y_meas', which the hardware "
                            "has: another structure needs a new build")


def test_retune_codes_match_a_fresh_quantisation_where_the_exponent_agrees(runtime_retune):
    # the pinned quantiser is the quantiser: a slot whose new coefficient has the same
    # exponent gets exactly quantize_coef's code
    r = runtime_retune
    same = 0
    for s, v in zip(coefficient_slots(r.datapath), r.values):
        c = r.datapath.ops[s.op].float_coefs[s.term]
        code, frac = quantize_coef(c, s.bits)
        if frac == s.coef_frac:
            assert code == v
            same += 1
    assert same > 0
    assert np.all(np.abs(r.values) < 2 ** 17)


def test_the_hardware_examples_formats_refuse_the_slower_observer(hw, tmp_path):
    # examples/hardware.toml's own formats: mu_step_std 0.1 -> 0.01 lets X reach past its
    # 70 um ADC (why examples/runtime.toml has 75 um)
    cfg = hw[0]
    slow = dataclasses.replace(cfg, observer=dataclasses.replace(cfg.observer,
                                                                 mu_step_std=0.01))
    with pytest.raises(DesignError) as e:
        retune(slow, hw[2], hardware=hardware_values(cfg))
    assert str(e.value) == (
        "fixed.input_full_scale: overflow not provable: the displacement can reach 70.8 um, "
        "beyond the ADC full scale 70 (lower fixed.input_full_scale or raise adc.full_scale), "
        "in the hardware's formats")
