"""SpiDacWriter against the AD5791 model: init frame, codes, exact latency, violations."""

import dataclasses
import re

import numpy as np
import pytest
from amaranth.hdl import Fragment

from fbagen.cosim.bfm import Ad5791Model, ProtocolError, controller_code, simulate
from fbagen.hdl.parts import (
    AD5791,
    AD5791_INIT_CONTROL,
    Ad5791Register,
    DacTiming,
    ad5791_frame,
)
from fbagen.hdl.spi_dac import SpiDacWriter

CLOCK = 100e6
TIMING = DacTiming.for_clock(AD5791(), CLOCK, 25e6)


def run_writer(writer, codes: dict, n_cycles: int):
    """Drive ``valid``/``data`` at the cycles of ``codes``; ``(model, trace)``."""
    model = Ad5791Model(AD5791(), CLOCK)
    trace = {"ready": [], "ldac_fall": [], "overrun": 0, "clamped_at_init": None}
    prev = [1]

    def per_cycle(ctx, c):
        pins = [ctx.get(getattr(writer, p))
                for p in ("sync_n", "sclk", "sdin", "ldac_n", "clr_n", "reset_n")]
        if prev[0] and not pins[3]:
            trace["ldac_fall"].append(c)
        prev[0] = pins[3]
        model.step(*pins)
        if c == 0:
            trace["clamped_at_init"] = (model.clamped, model.output)
        if ctx.get(writer.ready):
            trace["ready"].append(c)
        ctx.set(writer.valid, c in codes)
        ctx.set(writer.data, codes.get(c, 0))
        trace["overrun"] = ctx.get(writer.overrun)

    simulate(writer, n_cycles, per_cycle, clock_hz=CLOCK)
    return model, trace


def test_timing_for_100_mhz_and_25_mhz_sclk():
    assert TIMING == DacTiming(lead=2, sclk_high=2, sclk_low=2, sync_high=5, ldac_delay=2,
                               ldac_low=1)
    assert TIMING.sclk_hz(CLOCK) == 25e6
    writer = SpiDacWriter(timing=TIMING)
    Fragment.get(writer, None)
    assert (writer.latency, writer.init_cycles, writer.interval) == (99, 102, 102)
    assert writer.control_frame == 0x200022 == ad5791_frame(Ad5791Register.CONTROL,
                                                             AD5791_INIT_CONTROL)


def test_sclk_above_the_datasheet_maximum_names_t1():
    with pytest.raises(ValueError) as e:
        DacTiming.for_clock(AD5791(), CLOCK, 50e6)
    assert str(e.value) == "sclk_hz = 50 MHz is above the AD5791 maximum: t1 needs >= 40 ns (25 MHz)"


def test_check_names_the_violated_symbol():
    with pytest.raises(ValueError) as e:
        dataclasses.replace(TIMING, ldac_delay=1).check(AD5791(), CLOCK)
    assert str(e.value) == ("DacTiming.ldac_delay = 1 cycles (10 ns) violates AD5791 t11: needs "
                            ">= 11 ns (2 cycles at 100 MHz)")


@pytest.mark.parametrize("kwargs,exc,message", [
    (dict(timing=None), TypeError, "timing must be a DacTiming, not NoneType"),
    (dict(bits=21), ValueError, "bits must be an integer from 2 to 20, not 21"),
    (dict(control=-1), ValueError, "control must be a 20-bit unsigned integer, not -1"),
])
def test_constructor_messages(kwargs, exc, message):
    with pytest.raises(exc) as e:
        SpiDacWriter(**{"timing": TIMING, **kwargs})
    assert str(e.value) == message


def test_init_frame_then_random_codes_at_exact_cycles():
    writer = SpiDacWriter(timing=TIMING)
    rng = np.random.default_rng(3)
    codes = [524287, -524288, 0, -1] + [int(c) for c in rng.integers(-524288, 524288, 6)]
    at = {writer.init_cycles + k * writer.interval: code for k, code in enumerate(codes)}
    model, trace = run_writer(writer, at, max(at) + writer.latency + 10)
    assert trace["clamped_at_init"] == (True, 0)
    assert model.frames[0][1] == writer.control_frame
    assert [w for _, w in model.frames[1:]] == [ad5791_frame(Ad5791Register.DAC, c) for c in codes]
    assert model.control == AD5791_INIT_CONTROL and not model.clamped
    np.testing.assert_array_equal([code for _, code in model.updates], codes)
    assert [c for c, _ in model.updates] == [v + writer.latency for v in at] == trace["ldac_fall"]
    assert model.output == codes[-1]
    assert trace["ready"][0] == writer.init_cycles and not trace["overrun"]


def test_valid_while_not_ready_is_dropped_and_sets_overrun():
    writer = SpiDacWriter(timing=TIMING)
    v = writer.init_cycles
    model, trace = run_writer(writer, {5: 111, v: 222, v + 10: 333}, v + writer.interval + 5)
    assert model.updates == [(v + writer.latency, 222)]
    assert trace["overrun"] == 1


def test_narrow_codes_are_left_justified():
    writer = SpiDacWriter(timing=TIMING, bits=18)
    v = writer.init_cycles
    model, _ = run_writer(writer, {v: -3}, v + writer.latency + 2)
    assert model.updates == [(v + writer.latency, -3 << 2)]


@pytest.mark.parametrize("bits", range(2, 21))
def test_every_width_is_left_justified_and_decodes_back(bits):
    """An N-bit code is the AD5791 code ``code << (20 - N)``: same full scale, coarser LSB."""
    writer = SpiDacWriter(timing=TIMING, bits=bits)
    lo, hi = -(1 << (bits - 1)), (1 << (bits - 1)) - 1
    codes = sorted({lo, hi, -1, 0, 1 if bits > 1 else 0, lo + 1})
    at = {writer.init_cycles + k * writer.interval: c for k, c in enumerate(codes)}
    model, _ = run_writer(writer, at, max(at) + writer.latency + 2)
    got = [code for _, code in model.updates]
    np.testing.assert_array_equal(got, [c << (20 - bits) for c in codes])
    assert got[0] == -(1 << 19)         # the most negative code is -full scale for any width
    back = [controller_code(AD5791(), g, bits, k) for k, g in enumerate(got)]
    np.testing.assert_array_equal(back, codes)


def test_a_code_that_is_not_left_justified_is_refused():
    assert controller_code(AD5791(), -16, 16, 0) == -1
    with pytest.raises(ProtocolError) as e:
        controller_code(AD5791(), 176 + 1, 16, 7)
    assert str(e.value) == ("AD5791 data violated: code 177 of sample 7 is not a 16-bit code "
                            "left-justified in 20 bits (DB3..DB0 must be 0)")


@pytest.mark.parametrize("change,message", [
    (dict(sclk_low=1), "AD5791 t3 violated: SCLK low for 10 ns, needs >= 15 ns"),
    (dict(sclk_high=1), "AD5791 t1 violated: SCLK cycle of 30 ns, needs >= 40 ns"),
    (dict(sync_high=1),
     "AD5791 t6 violated: SYNC high for 40 ns between frames, needs >= 48 ns"),
    (dict(ldac_delay=1),
     "AD5791 t11 violated: LDAC falling edge 10 ns after the SYNC rising edge, needs >= 11 ns"),
])
def test_broken_timing_raises_protocol_error(change, message):
    writer = SpiDacWriter(timing=dataclasses.replace(TIMING, **change))
    v = writer.init_cycles
    with pytest.raises(ProtocolError, match=f"^{re.escape(message)}$"):
        run_writer(writer, {v: 0x5A5A5}, v + writer.latency + 5)
