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
from fbagen.fixed.cost import Multiplier
from fbagen.hdl.hardware import build_core, build_hardware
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


@pytest.mark.parametrize("arch", [(Architecture.PARALLEL, 1), (Architecture.SERIAL, 1)],
                         ids=["parallel", "serial1"])
def test_the_ecp5_split_is_bit_exact_in_closed_loop(hardware, support, arch):
    """The hardware `--board ulx3s_85f` builds (MULT18X18D split) in the same closed loop."""
    cfg, fd = hardware
    cfg = support.with_arch(cfg, fd, *arch)
    hw = build_hardware(cfg, fd, top=False, multiplier=Multiplier.MULT18X18D)
    res = cosimulate(cfg, fd, cfg.scenario("square_2g5"), samples=600, hardware=hw)
    got, want = res.trace.vectors, res.expected
    assert res.comparison.mismatches == 0, str(res.comparison.first)
    np.testing.assert_array_equal(got.dac, want.dac)
    np.testing.assert_array_equal(got.accel, want.accel)
    np.testing.assert_array_equal(got.flags, want.flags)
    assert np.ptp(got.dac) > 1000


def test_hardware_toml_budget_adds_up(hardware):
    """As written (no hdl.analog_delay_s), examples/hardware.toml's budget is derived: the
    analog part is plant.delay_s minus CNV-to-LDAC, 103 + 14 + 99 cycles."""
    cfg, fd = hardware
    sch = schedule(fd.datapath, cfg.hdl.architecture)
    budget = check_delay(cfg, sch)
    assert cfg.hdl.analog_delay_s is None and budget.derived
    assert cfg.hdl.architecture is Architecture.PARALLEL and sch.latency == 14
    assert (budget.adc_cycles, budget.core_cycles, budget.dac_cycles) == (103, 14, 99)
    assert budget.latency_cycles == 216
    assert budget.analog_delay_s == pytest.approx(1e-4 - 216e-8, rel=1e-12)
    assert budget.mismatch_cycles == pytest.approx(0, abs=1e-6)
    assert budget.cycles_per_sample == 1000 >= sch.interval


def test_a_delay_that_does_not_add_up_is_refused(hardware, support):
    """A set hdl.analog_delay_s that fits the parallel core does not fit the serial one."""
    cfg, fd = hardware
    bad = dataclasses.replace(cfg, hdl=dataclasses.replace(
        support.with_arch(cfg, fd, Architecture.PARALLEL).hdl,
        architecture=Architecture.SERIAL))
    with pytest.raises(DesignError) as exc:
        build_core(bad, fd)
    assert str(exc.value) == (
        "plant.delay_s = 0.0001 s must equal hdl.analog_delay_s + the pipeline's latency within "
        "one clock cycle (10 ns at hdl.clock_hz = 1e+08), not 9.784e-05 s + ADC 103 + core 23 "
        "(serial, 1 lane) + DAC 99 cycles = 225 cycles, 2250 ns = 0.00010009 s, +9 cycles off; "
        "set hdl.analog_delay_s = 9.775e-05")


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


def test_a_latency_longer_than_the_loop_delay_is_refused(hardware):
    """With the analog part derived, the digital pipeline alone must fit in plant.delay_s."""
    cfg, fd = hardware
    short = dataclasses.replace(cfg, delay_s=2e-6)
    with pytest.raises(DesignError) as exc:
        check_delay(short, schedule(fd.datapath, Architecture.PARALLEL))
    assert str(exc.value) == (
        "plant.delay_s = 2e-06 s must be at least the pipeline's latency (CNV to LDAC: 216 "
        "cycles, 2160 ns at hdl.clock_hz = 1e+08), not less: raise plant.delay_s or "
        "hdl.clock_hz")


def test_a_slow_clock_is_refused(hardware, support):
    cfg, fd = hardware
    cfg = support.with_arch(cfg, fd, Architecture.SERIAL, 1)
    slow = dataclasses.replace(cfg, hdl=dataclasses.replace(
        cfg.hdl, clock_hz=4e6, analog_delay_s=None))
    sch = schedule(fd.datapath, Architecture.SERIAL, 1)
    with pytest.raises(DesignError) as exc:
        check_delay(slow, sch)
    assert str(exc.value) == (
        "hdl.clock_hz = 4e+06 gives 40 cycles per sample at sampling.rate_hz = 100000, fewer "
        f"than the {38 + 1 + sch.interval} the ADC read and the serial, 1 lane core need "
        "(raise hdl.clock_hz or hdl.adc_sck_hz or hdl.lanes)")
