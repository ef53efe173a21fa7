"""SpiAdcReader against the AD4003 model: codes, exact cycles, datasheet violations."""

import dataclasses
import re

import numpy as np
import pytest
from amaranth.hdl import Fragment, signed

from fbagen.cosim.bfm import Ad4003Model, ProtocolError, simulate
from fbagen.hdl import parts
from fbagen.hdl.checks import TIMING_CHECKS
from fbagen.hdl.parts import AD4003, AdcTiming
from fbagen.hdl.spi_adc import SpiAdcReader

CLOCK = 100e6
TIMING = AdcTiming.for_clock(AD4003(), CLOCK, 25e6)


def run_reader(reader, codes, starts, n_cycles, part=None):
    """Step the reader and the model; ``(model, [(valid cycle, data)], [cnv rise cycles])``."""
    it = iter(codes)
    model = Ad4003Model(part or AD4003(), CLOCK, sample=lambda cycle: next(it))
    got, rises, prev = [], [], [0]

    def per_cycle(ctx, c):
        cnv = ctx.get(reader.cnv)
        if cnv and not prev[0]:
            rises.append(c)
        prev[0] = cnv
        ctx.set(reader.sdo, model.step(cnv, ctx.get(reader.sck)))
        ctx.set(reader.start, c in starts)
        if ctx.get(reader.valid):
            got.append((c, ctx.get(reader.data)))

    simulate(reader, n_cycles, per_cycle, clock_hz=CLOCK)
    return model, got, rises


def test_timing_for_100_mhz_and_25_mhz_sck():
    assert TIMING == AdcTiming(conv=32, en=2, sck_high=2, sck_low=2, quiet=6, cycle=50)
    assert TIMING.sck_hz(CLOCK) == 25e6
    reader = SpiAdcReader(timing=TIMING)
    Fragment.get(reader, None)
    assert (reader.cnv_cycle, reader.latency, reader.interval) == (1, 104, 110)


def test_sck_above_the_datasheet_maximum_names_tsck():
    with pytest.raises(ValueError) as e:
        AdcTiming.for_clock(AD4003(), 400e6, 100e6)
    assert str(e.value) == ("sck_hz = 100 MHz is above the AD4003 maximum: tSCK needs >= "
                            "12.3 ns (81.3008 MHz)")


def test_check_names_the_violated_symbol():
    with pytest.raises(ValueError) as e:
        dataclasses.replace(TIMING, conv=31).check(AD4003(), CLOCK)
    assert str(e.value) == ("AdcTiming.conv = 31 cycles (310 ns) violates AD4003 tCONV: needs "
                            ">= 320 ns (32 cycles at 100 MHz)")
    with pytest.raises(ValueError, match=r"AdcTiming\.quiet = 5 cycles .* AD4003 tQUIET2"):
        dataclasses.replace(TIMING, quiet=5).check(AD4003(), CLOCK)
    TIMING.check(AD4003(), CLOCK)


@pytest.mark.parametrize("kwargs,exc,message", [
    (dict(timing="fast"), TypeError, "timing must be an AdcTiming, not str"),
    (dict(bits=1), ValueError, "bits must be an integer >= 2, not 1"),
])
def test_constructor_messages(kwargs, exc, message):
    with pytest.raises(exc) as e:
        SpiAdcReader(**{"timing": TIMING, **kwargs})
    assert str(e.value) == message


def test_timing_fields_must_be_positive_integers():
    with pytest.raises(ValueError) as e:
        AdcTiming(conv=0, en=2, sck_high=2, sck_low=2, quiet=6, cycle=50)
    assert str(e.value) == "AdcTiming.conv must be a positive integer, not 0"


def test_random_codes_round_trip_with_exact_cycles():
    reader = SpiAdcReader(timing=TIMING)
    assert reader.data.shape() == signed(18)
    rng = np.random.default_rng(11)
    codes = [131071, -131072, 0, -1] + [int(c) for c in rng.integers(-131072, 131072, 8)]
    starts = [3 + k * reader.interval for k in range(len(codes))]
    model, got, rises = run_reader(reader, codes, starts, starts[-1] + reader.latency + 2)
    np.testing.assert_array_equal([d for _, d in got], codes)
    assert [c for c, _ in got] == [s + reader.latency for s in starts]
    assert rises == [s + reader.cnv_cycle for s in starts]
    assert [c for c, _ in model.conversions] == rises


def test_start_while_busy_is_ignored():
    reader = SpiAdcReader(timing=TIMING)
    starts = set(range(0, reader.interval + 1, 7)) | {reader.interval}
    _, got, rises = run_reader(reader, [100, 200], starts, reader.interval + 120)
    assert rises == [1, reader.interval + 1]
    assert got == [(reader.latency, 100), (reader.interval + reader.latency, 200)]


@pytest.mark.parametrize("change,message", [
    (dict(conv=10),
     "AD4003 tCONV violated: CNV falling edge 100 ns after the CNV rising edge, needs >= 320 ns"),
    (dict(en=1),
     "AD4003 tEN violated: first SCK rising edge 10 ns after the CNV falling edge, "
     "needs >= 13 ns"),
    (dict(sck_low=1),
     "AD4003 tDSDO violated: SCK rising edge (SDO capture) 10 ns after the SCK falling edge, "
     "needs >= 10.5 ns"),
    (dict(quiet=1),
     "AD4003 tQUIET2 violated: CNV rising edge 10 ns after the last SCK falling edge, "
     "needs >= 60 ns"),
])
def test_broken_timing_raises_protocol_error(change, message):
    reader = SpiAdcReader(timing=dataclasses.replace(TIMING, **change))
    starts = {0, reader.interval}
    with pytest.raises(ProtocolError, match=f"^{re.escape(message)}$"):
        run_reader(reader, [1, 2], starts, reader.interval + 20)


def test_short_frame_raises_protocol_error():
    reader = SpiAdcReader(timing=TIMING, bits=17)
    with pytest.raises(ProtocolError, match=re.escape(
            "AD4003 frame violated: 17 SCK pulses read the conversion of cycle 1, needs 18")):
        run_reader(reader, [1, 2], {0, reader.interval}, reader.interval + 5)


def test_one_cycle_sck_phases_round_trip():
    """The shortest legal phases at a slower clock: sck_high = sck_low = 1 at 40 MHz."""
    timing = AdcTiming.for_clock(AD4003(), 40e6, 20e6)
    assert (timing.sck_high, timing.sck_low) == (1, 1)
    reader = SpiAdcReader(timing=timing)
    it = iter([-77777, 4242])
    model = Ad4003Model(AD4003(), 40e6, sample=lambda c: next(it))
    got = []

    def per_cycle(ctx, c):
        ctx.set(reader.sdo, model.step(ctx.get(reader.cnv), ctx.get(reader.sck)))
        ctx.set(reader.start, c in (0, reader.interval))
        if ctx.get(reader.valid):
            got.append((c, ctx.get(reader.data)))

    simulate(reader, reader.interval + reader.latency + 2, per_cycle, clock_hz=40e6)
    assert got == [(reader.latency, -77777), (reader.interval + reader.latency, 4242)]


def test_a_slower_part_is_caught():
    """A part with a longer tEN than the timing was made for: the model names tEN."""
    part = dataclasses.replace(AD4003(), t_en_max_ns=30.0)   # needs 3 cycles, the reader waits 2
    reader = SpiAdcReader(timing=TIMING)
    with pytest.raises(ProtocolError, match="tEN violated"):
        run_reader(reader, [0x15555], {0}, reader.latency + 2, part=part)


def test_the_timings_check_every_limit_of_the_table_of_checks():
    """``AdcTiming.check`` and ``DacTiming.check`` read their symbols and limits from
    :data:`fbagen.hdl.checks.TIMING_CHECKS`: every limit of the table is checked."""
    for checked, part in ((parts._ADC_CHECKED, "AD4003"), (parts._DAC_CHECKED, "AD5791")):
        keys = {k for _, k in checked}
        table = [c for c in TIMING_CHECKS if c.part == part]
        assert keys <= {c.key for c in table}
        assert {c.limit for c in table} == {c.limit for c in table if c.key in keys}
