"""The paper's hardware design in closed loop: the core is bit-exact with the bit-true model.

Truth plant -> ADC (sampled at the adc_valid cycle, quantised) -> ControllerCore
-> DAC (taking effect at the dac_valid cycle plus the analog delay) -> plant,
every DAC code and accel word compared with the bit-true model on the same ADC
codes, for both architectures.
"""

import dataclasses

import numpy as np
import pytest

from fbagen.cosim.front import Backend, cosimulate
from fbagen.errors import DesignError
from fbagen.hdl.pipeline import check_delay
from fbagen.hdl.hardware import build_core
from fbagen.hdl.schedule import schedule
from fbagen.config import Architecture

SCENARIOS = ["square_2g5", "sine_500hz"]


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("arch", [(Architecture.PARALLEL, 1), (Architecture.SERIAL, 1)],
                         ids=["parallel", "serial1"])
def test_hardware_design_is_bit_exact_in_closed_loop(hardware, support, arch, scenario):
    cfg, fd = hardware
    cfg = support.with_arch(cfg, fd, *arch)
    res = cosimulate(cfg, fd, cfg.scenario(scenario), samples=2000)
    got, want = res.trace.vectors, res.expected
    assert res.comparison.mismatches == 0, str(res.comparison.first)
    np.testing.assert_array_equal(got.dac, want.dac)
    np.testing.assert_array_equal(got.accel, want.accel)
    np.testing.assert_array_equal(got.flags, want.flags)
    np.testing.assert_array_equal(got.count, want.count)
    np.testing.assert_array_equal(res.trace.dac_cycle, res.latency_cycles)
    assert res.bit_exact and res.backend is Backend.AMARANTH
    assert np.ptp(got.dac) > 1000          # the loop is really working, not idling
    # The hardware delay equals plant.delay_s here, so the loop is the bit-true
    # model's own closed loop, sample for sample.
    run = support.hardware_run(scenario, 2000)
    np.testing.assert_array_equal(got.adc, run.adc)
    np.testing.assert_array_equal(got.dac, run.dac)


def test_hardware_toml_budget_adds_up(hardware):
    """As written, examples/hardware.toml's [hdl] table passes the delay check."""
    cfg, fd = hardware
    sch = schedule(fd.datapath, cfg.hdl.architecture)
    budget = check_delay(cfg, sch)
    assert cfg.hdl.architecture is Architecture.PARALLEL and sch.latency == 9
    assert (budget.adc_cycles, budget.core_cycles, budget.dac_cycles) == (103, 9, 99)
    assert budget.latency_cycles == 211
    assert abs(budget.mismatch_cycles) < 1e-3
    assert budget.cycles_per_sample == 1000 >= sch.interval


def test_a_delay_that_does_not_add_up_is_refused(hardware, support):
    cfg, fd = hardware
    bad = dataclasses.replace(cfg, hdl=dataclasses.replace(
        support.with_arch(cfg, fd, Architecture.PARALLEL).hdl,
        architecture=Architecture.SERIAL))
    with pytest.raises(DesignError) as exc:
        build_core(bad, fd)
    assert str(exc.value) == (
        "plant.delay_s = 0.0001 s must equal hdl.analog_delay_s + the pipeline's latency within "
        "one clock cycle (10 ns at hdl.clock_hz = 1e+08), not 9.789e-05 s + ADC 103 + core 19 "
        "(serial, 1 lane) + DAC 99 cycles = 221 cycles, 2210 ns = 0.0001001 s, +10 cycles off; "
        "set hdl.analog_delay_s = 9.779e-05")


def test_within_one_cycle_is_accepted_and_the_plant_gets_the_real_delay(hardware, support):
    """Half a cycle off passes; the truth plant then runs with analog + digital delay."""
    cfg, fd = hardware
    cfg = support.with_arch(cfg, fd, Architecture.PARALLEL)
    cfg = dataclasses.replace(cfg, hdl=dataclasses.replace(
        cfg.hdl, analog_delay_s=cfg.hdl.analog_delay_s + 5e-9))
    core, budget = build_core(cfg, fd)
    assert budget.mismatch_cycles == pytest.approx(0.5)
    res = cosimulate(cfg, fd, cfg.scenario("square_2g5"), samples=300, core=core)
    assert res.bit_exact, str(res.comparison.first)


def test_missing_analog_delay_says_what_to_set(hardware):
    cfg, fd = hardware
    cfg = dataclasses.replace(cfg, hdl=dataclasses.replace(cfg.hdl, analog_delay_s=None))
    with pytest.raises(DesignError) as exc:
        build_core(cfg, fd)
    assert str(exc.value) == (
        "hdl.analog_delay_s is missing: the pipeline's latency (CNV to LDAC) is 211 cycles "
        "(2110 ns at hdl.clock_hz = 1e+08), so for plant.delay_s = 0.0001 s set "
        "hdl.analog_delay_s = 9.789e-05")


def test_a_slow_clock_is_refused(hardware, support):
    cfg, fd = hardware
    cfg = support.with_arch(cfg, fd, Architecture.SERIAL, 1)
    slow = dataclasses.replace(cfg, hdl=dataclasses.replace(
        cfg.hdl, clock_hz=4e6, analog_delay_s=cfg.delay_s - (38 + 20 + 50) / 4e6))
    sch = schedule(fd.datapath, Architecture.SERIAL, 1)
    with pytest.raises(DesignError) as exc:
        check_delay(slow, sch)
    assert str(exc.value) == (
        "hdl.clock_hz = 4e+06 gives 40 cycles per sample at sampling.rate_hz = 100000, fewer "
        f"than the {38 + 1 + sch.interval} the ADC read and the serial, 1 lane core need "
        "(raise hdl.clock_hz or hdl.adc_sck_hz or hdl.lanes)")
