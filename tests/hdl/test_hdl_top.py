"""The pipeline top level: latency bookkeeping, closed loop at the pins, protocol violations."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from amaranth.hdl import Fragment

from fbagen.cosim.bfm import ProtocolError
from fbagen.cosim.front import Backend, cosimulate_top
from fbagen.hdl.core import ControllerCore
from fbagen.hdl.parts import AD4003, AD5791, AdcTiming, DacTiming
from fbagen.hdl.pipeline import interfaces
from fbagen.hdl.hardware import build_top
from fbagen.config import Architecture
from fbagen.hdl.top import Top


def _top(cfg, fd, **over):
    io = interfaces(cfg)
    kw = dict(period=io.period, adc_timing=io.adc, dac_timing=io.dac,
              telemetry_divisor=io.telemetry_divisor)
    kw.update(over)
    if "core" not in kw:
        kw["core"] = ControllerCore.from_design(fd)
    return Top(**kw)


def test_latency_is_the_sum_of_the_parts_and_the_budget(hardware):
    cfg, fd = hardware
    top, budget = build_top(cfg, fd)
    io = interfaces(cfg)
    assert io.adc == AdcTiming.for_clock(AD4003(), 100e6, 25e6)
    assert io.dac == DacTiming.for_clock(AD5791(), 100e6, 25e6)
    assert (io.adc_cycles, top.core.latency, io.dac_cycles) == (103, 14, 99)
    assert top.latency == budget.latency_cycles == 216
    assert budget.derived and budget.analog_delay_s == pytest.approx(cfg.delay_s - 216e-8)
    assert budget.total_delay_s == pytest.approx(cfg.delay_s, abs=1e-12)
    assert top.period == 1000 and top.telemetry.decimation == 3
    Fragment.get(top, None)          # elaborates: the whole hierarchy builds


@pytest.mark.parametrize("arch", [(Architecture.PARALLEL, 1), (Architecture.SERIAL, 1)],
                         ids=["parallel", "serial1"])
def test_closed_loop_at_the_pins_is_bit_exact(hardware, support, arch):
    """12 samples of the 2.5 g square, at the real 1000-cycle period, with the BFMs."""
    cfg, fd = hardware
    cfg = support.with_arch(cfg, fd, *arch)
    res = cosimulate_top(cfg, fd, cfg.scenario("square_2g5"), samples=12)
    assert res.bit_exact, str(res.comparison.first)
    np.testing.assert_array_equal(res.trace.vectors.dac, res.expected.dac)
    np.testing.assert_array_equal(res.trace.vectors.accel, res.expected.accel)
    # The DAC model saw every update exactly `latency` cycles after the CNV edge.
    np.testing.assert_array_equal(res.trace.dac_cycle, np.full(12, res.latency_cycles))
    s = res.as_json()
    assert s["level"] == "top" and s["latency_ns"] == pytest.approx(res.latency_cycles * 10)
    assert s["uart_frames"] == 4 and s["uart_mismatches"] == 0
    # The ADC codes are the plant's: the same as the bit-true model's own closed loop.
    run = support.hardware_run("square_2g5", 12)
    if arch[0] is Architecture.PARALLEL:
        np.testing.assert_array_equal(res.trace.vectors.adc, run.adc)


def test_a_broken_adc_conversion_time_is_caught_by_the_model(hardware):
    """CNV held high 10 cycles instead of tCONV (320 ns): the AD4003 model names tCONV."""
    cfg, fd = hardware
    io = interfaces(cfg)
    top = _top(cfg, fd, adc_timing=dataclasses.replace(io.adc, conv=10))
    with pytest.raises(ProtocolError) as exc:
        cosimulate_top(cfg, fd, cfg.scenario("square_2g5"), samples=2, top=top)
    assert str(exc.value) == ("AD4003 tCONV violated: CNV falling edge 100 ns after the CNV "
                              "rising edge, needs >= 320 ns")


def test_a_broken_dac_sclk_is_caught_by_the_model(hardware):
    """SCLK low for one cycle (10 ns) instead of t3 (15 ns): the AD5791 model names t3."""
    cfg, fd = hardware
    io = interfaces(cfg)
    top = _top(cfg, fd, dac_timing=dataclasses.replace(io.dac, sclk_low=1))
    with pytest.raises(ProtocolError) as exc:
        cosimulate_top(cfg, fd, cfg.scenario("square_2g5"), samples=2, top=top)
    assert str(exc.value).startswith("AD5791 t3 violated:")


@pytest.mark.parametrize("over,error,message", [
    (dict(period=0), ValueError, "period must be a positive integer, not 0"),
    (dict(period=100), ValueError,
     "period must be at least the 127 cycles the ADC read, the core and the DAC frame take, "
     "not 100"),
    (dict(adc_timing="fast"), TypeError, "adc_timing must be an AdcTiming, not str"),
    (dict(core=None), TypeError, "core must be a ControllerCore, not NoneType"),
])
def test_top_arguments_are_checked(hardware, over, error, message):
    cfg, fd = hardware
    with pytest.raises(error) as exc:
        _top(cfg, fd, **over)
    assert str(exc.value) == message


def test_a_dac_frame_longer_than_the_first_sample_is_refused(hardware):
    """The AD5791's control frame must be written before the first code arrives."""
    from fbagen.errors import DesignError
    cfg, fd = hardware
    slow = dataclasses.replace(cfg, hdl=dataclasses.replace(cfg.hdl, dac_sclk_hz=12.5e6))
    slow = dataclasses.replace(slow, hdl=dataclasses.replace(
        slow.hdl, analog_delay_s=cfg.delay_s - (103 + 14 + 195) / 1e8))
    with pytest.raises(DesignError) as exc:
        build_top(slow, fd)
    assert str(exc.value).startswith("the first DAC code (cycle 118 after reset) comes before "
                                     "the AD5791's control frame is written")


def test_a_backend_without_a_top_level_is_refused(hardware, monkeypatch):
    """The front refuses a backend that only runs the core, with the reason."""
    import fbagen.cosim.front as front
    from fbagen.errors import DesignError

    class CoreOnly:
        def run(self, core, env, period_cycles, clock_hz):
            raise AssertionError("not reached")

    cfg, fd = hardware
    monkeypatch.setattr(front, "get_backend", lambda backend: CoreOnly())
    with pytest.raises(DesignError) as exc:
        cosimulate_top(cfg, fd, cfg.scenario("square_2g5"), samples=2, backend=Backend.ICARUS)
    assert str(exc.value) == ("backend 'icarus' runs the core only, not the top level (leave "
                              "out --top, or use 'amaranth' or 'verilator' or 'icarus')")
