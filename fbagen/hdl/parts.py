"""The converter parts: datasheet limits in ns, and their cycle-level timing for one clock.

Plain data, no Amaranth. Two datasheets are modelled:

* **AD4003** -- Analog Devices, "18-Bit, 2 MSPS/1 MSPS/500 kSPS, Easy Drive,
  Differential SAR ADCs AD4003/AD4007/AD4011", Rev. C (2019), the "Timing
  Specifications" table (symbols tCONV, tCYC, ...). Used in the 3-wire CS
  mode without busy indicator (SDI tied high): CNV rising samples and starts the
  conversion, CNV is held high for the whole (maximum) conversion time, CNV low
  enables SDO with the MSB, and each SCK falling edge shifts out the next bit.
* **AD5791** -- Analog Devices, "1 ppm 20-Bit, +/-1 LSB INL, Voltage Output DAC
  AD5791", Rev. D: Table 4 "Timing Characteristics" (t1 .. t13); Table 9
  "Hardware Control Pins Truth Table" (LDAC, CLR, RESET); Table 10 "DAC
  Register" (R/W = 0, address 001, 20 data bits); the control-register table
  and its function table (layout as in the AD5781 Rev. D sister datasheet,
  bit positions and register addresses as in Analog Devices' no-OS driver
  ``ad5791.h``); the "Power-On to 0 V" and "DAC Output State" sections.

Conservative values throughout: the maximum of every delay and the minimum
of every pulse width, from the slowest interface-supply column (VIO / IOVCC
1.71 V upwards). Where the text of the datasheet was not available to check a
number, its comment says "(not confirmed from the datasheet text available
here)"; ``UNCONFIRMED`` lists those fields.

The cycle-level timings (:class:`AdcTiming`, :class:`DacTiming`) count clock
cycles of the registered pins. A time of ``t`` ns needs ``cycles(t, clock_hz)
= ceil(t * clock_hz / 1e9)`` cycles: every wait is rounded up.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, fields

from .check_table import timing_check

__all__ = [
    "AD4003",
    "AD5791",
    "AD5791_INIT_CONTROL",
    "UNCONFIRMED",
    "Ad5791Control",
    "Ad5791Register",
    "AdcTiming",
    "DacTiming",
    "ad5791_frame",
    "cycles",
    "ns",
]


def cycles(t_ns: float, clock_hz: float) -> int:
    """Clock cycles needed to cover ``t_ns`` nanoseconds: ``ceil(t_ns * clock_hz / 1e9)``.

    The product is rounded to 9 decimals first, so 12.0 ns at 100 MHz is 2
    cycles and 10.0 ns is exactly 1 (no floating-point ulp pushes it to 2).
    """
    return math.ceil(round(t_ns * clock_hz / 1e9, 9))


def ns(n_cycles: int, clock_hz: float) -> float:
    """The duration of ``n_cycles`` clock cycles in ns."""
    return n_cycles * 1e9 / clock_hz


def _fmt(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True)
class AD4003:
    """AD4003 18-bit 2 MSPS SAR ADC: timing limits in ns (Rev. C, "Timing Specifications").

    Every field ending in ``_min_ns`` is a minimum the host must respect, every
    ``_max_ns`` a maximum delay of the part the host must wait for.
    """

    name: str = "AD4003"
    #: Resolution; two's-complement output code (the AD4003 is fully differential).
    bits: int = 18
    #: tCONV, conversion time, CNV rising edge to data available, **max**. 320 ns as in the
    #: Analog Devices Linux driver drivers/iio/adc/ad4000.c, ``ad4000_t_spec = {.t_conv_ns =
    #: 320, .t_quiet2_ns = 60}``, "same timing specifications for all of AD4000..AD4010,
    #: ADAQ4001, ADAQ4003" (not confirmed from the datasheet text available here).
    t_conv_max_ns: float = 320.0
    #: tCYC, time between conversions, min: 500 ns (2 MSPS, "Throughput: 2 MSPS" on page 1).
    t_cyc_min_ns: float = 500.0
    #: tCNVH, CNV pulse width (CS mode), min (not confirmed from the datasheet text available here).
    t_cnvh_min_ns: float = 10.0
    #: tACQ, acquisition time, min. Informative only: the part starts acquiring before tCONV
    #: ends, so tCYC >= 500 ns covers it (not confirmed from the datasheet text available here).
    t_acq_min_ns: float = 290.0
    #: tSCK, SCK period (CS mode), min, VIO >= 1.71 V column (9.8 ns above 2.7 V): the Linux
    #: devicetree binding adi,ad4000.yaml gives spi-max-frequency 81300813 Hz for VIO > 1.7 V
    #: and 102040816 Hz above 2.7 V (not confirmed from the datasheet text available here).
    t_sck_min_ns: float = 12.3
    #: tSCKL, SCK low time, min (not confirmed from the datasheet text available here).
    t_sckl_min_ns: float = 3.0
    #: tSCKH, SCK high time, min (not confirmed from the datasheet text available here).
    t_sckh_min_ns: float = 3.0
    #: tHSDO, SCK falling edge to data remains valid, min
    #: (not confirmed from the datasheet text available here).
    t_hsdo_min_ns: float = 1.5
    #: tDSDO, SCK falling edge to data valid delay, **max**, VIO >= 1.71 V column
    #: (not confirmed from the datasheet text available here).
    t_dsdo_max_ns: float = 10.5
    #: tEN, CNV low to SDO MSB valid (CS mode), **max**, VIO >= 1.71 V column
    #: (not confirmed from the datasheet text available here).
    t_en_max_ns: float = 13.0
    #: tDIS, CNV high or last SCK falling edge to SDO high impedance, **max**
    #: (not confirmed from the datasheet text available here).
    t_dis_max_ns: float = 20.0
    #: tQUIET1, quiet time from the CNV rising edge during which SCK must not toggle, min.
    #: 190 ns as ``AD4000_TQUIET1_NS`` of earlier versions of the Linux driver (removed from
    #: mainline as unused); implied by tCONV here (the host reads after the conversion)
    #: (not confirmed from the datasheet text available here).
    t_quiet1_min_ns: float = 190.0
    #: tQUIET2, last SCK falling edge to the next CNV rising edge, min. 60 ns as the Linux
    #: driver's ``ad4000_t_spec.t_quiet2_ns`` (not confirmed from the datasheet text available
    #: here).
    t_quiet2_min_ns: float = 60.0

    @property
    def sck_max_hz(self) -> float:
        """Fastest SCK the part accepts: ``1 / tSCK``."""
        return 1e9 / self.t_sck_min_ns


class Ad5791Register(enum.IntEnum):
    """AD5791 register addresses, frame bits DB22..DB20 (as ``AD5791_REG_*`` of no-OS ad5791.h)."""

    NOP = 0
    DAC = 1
    CONTROL = 2
    CLEARCODE = 3
    SOFTWARE_CONTROL = 4


class Ad5791Control(enum.IntFlag):
    """AD5791 control-register bits (Rev. D control-register function table).

    Power-on value: ``RBUF | OPGND | DACTRI`` (0x00000E): the DAC is tristated and its
    output clamped to AGND through ~6 kOhm until the control register clears OPGND and
    DACTRI ("Power-On to 0 V"). BIN/2sC = 0 selects two's-complement DAC-register coding,
    1 offset binary. The 4-bit LIN COMP field sits at DB9..DB6 (0000 for reference spans up
    to 10 V, 1100 for 20 V); DB0 and DB23..DB11 of the data are reserved (zero).
    """

    RBUF = 1 << 1     #: 1: internal amplifier A1 off (unity-gain external buffer), default
    OPGND = 1 << 2    #: 1: output clamped to ground via ~6 kOhm, DAC tristated (default)
    DACTRI = 1 << 3   #: 1: DAC in tristate (default)
    BIN2SC = 1 << 4   #: 0: two's complement (default), 1: offset binary
    SDODIS = 1 << 5   #: 1: SDO pin disabled


#: Bit position of the LIN COMP field in the control register.
LIN_COMP_SHIFT = 6
#: Power-on value of the control register.
AD5791_POWER_ON_CONTROL = int(Ad5791Control.RBUF | Ad5791Control.OPGND | Ad5791Control.DACTRI)
#: What :class:`~fbagen.hdl.spi_dac.SpiDacWriter` writes after reset: clamp and tristate off,
#: two's-complement coding, SDO off (never read back), RBUF = 1 (external unity-gain buffer,
#: the power-on configuration), LIN COMP = 0000 (reference span <= 10 V). Value 0x000022.
AD5791_INIT_CONTROL = int(Ad5791Control.RBUF | Ad5791Control.SDODIS)


def ad5791_frame(register: Ad5791Register, data: int, *, read: bool = False) -> int:
    """The 24-bit AD5791 input-shift-register word (Rev. D, Table 10 for the DAC register), MSB first.

    DB23 is R/W (0 write), DB22..DB20 the register address, DB19..DB0 the data.
    ``data`` is taken modulo 2**20, so a negative DAC code gives its two's complement.
    """
    return (int(read) << 23) | (int(register) << 20) | (int(data) & 0xFFFFF)


@dataclass(frozen=True)
class AD5791:
    """AD5791 20-bit DAC: serial-interface limits in ns (Rev. D, Table 4, IOVCC 1.71 V to 3.3 V).

    Every value is a minimum (the AD5791 has no maximum on the write path).
    Data is latched on SCLK **falling** edges while SYNC is low; a write frame is
    :attr:`frame_bits` bits. With LDAC high during the write, the DAC output takes
    the new DAC-register value at the LDAC **falling** edge.
    """

    name: str = "AD5791"
    bits: int = 20
    frame_bits: int = 24
    #: t1, SCLK cycle time (write), min; 28 ns for IOVCC 3.3 V to 5.5 V. Page 1 of Rev. C and
    #: Rev. D says "35 MHz Schmitt triggered digital interface" (28.6 ns), page 19 of Rev. D
    #: "up to 50 MHz": the conservative figure is kept (not confirmed from the datasheet text
    #: available here).
    t1_sclk_cycle_min_ns: float = 40.0
    #: t2, SCLK high time (not confirmed from the datasheet text available here).
    t2_sclk_high_min_ns: float = 15.0
    #: t3, SCLK low time (not confirmed from the datasheet text available here).
    t3_sclk_low_min_ns: float = 15.0
    #: t4, SYNC falling edge to SCLK falling edge setup time
    #: (not confirmed from the datasheet text available here).
    t4_sync_setup_min_ns: float = 5.0
    #: t5, SCLK falling edge (24th) to SYNC rising edge hold time
    #: (not confirmed from the datasheet text available here).
    t5_sync_hold_min_ns: float = 2.0
    #: t6, minimum SYNC high time (not confirmed from the datasheet text available here).
    t6_sync_high_min_ns: float = 48.0
    #: t7, SYNC rising edge to next SCLK falling edge ignore (informative: the writer never
    #: toggles SCLK while SYNC is high) (not confirmed from the datasheet text available here).
    t7_sync_ignore_min_ns: float = 8.0
    #: t8, data (SDIN) setup time before the SCLK falling edge
    #: (not confirmed from the datasheet text available here).
    t8_data_setup_min_ns: float = 9.0
    #: t9, data (SDIN) hold time after the SCLK falling edge
    #: (not confirmed from the datasheet text available here).
    t9_data_hold_min_ns: float = 12.0
    #: t10, LDAC pulse width low (not confirmed from the datasheet text available here).
    t10_ldac_low_min_ns: float = 5.0
    #: t11, SYNC rising edge to LDAC falling edge (not confirmed from the datasheet text
    #: available here).
    t11_sync_to_ldac_min_ns: float = 11.0
    #: t12, SYNC rising edge to output update with LDAC tied low (informative; the writer pulses
    #: LDAC) (not confirmed from the datasheet text available here).
    t12_sync_to_update_ns: float = 11.0
    #: t13, CLR pulse width low (informative; CLR is held high)
    #: (not confirmed from the datasheet text available here).
    t13_clr_low_min_ns: float = 10.0

    @property
    def sclk_max_hz(self) -> float:
        """Fastest SCLK the part accepts: ``1 / t1``."""
        return 1e9 / self.t1_sclk_cycle_min_ns


#: ``(part class, field)`` of every value not checked against datasheet text.
UNCONFIRMED: tuple[tuple[str, str], ...] = tuple(
    [("AD4003", f) for f in ("t_conv_max_ns", "t_cnvh_min_ns", "t_acq_min_ns", "t_sck_min_ns",
                              "t_sckl_min_ns", "t_sckh_min_ns", "t_hsdo_min_ns", "t_dsdo_max_ns",
                              "t_en_max_ns", "t_dis_max_ns", "t_quiet1_min_ns", "t_quiet2_min_ns")]
    + [("AD5791", f.name) for f in fields(AD5791) if f.name.startswith("t")])


def _positive_int(owner: str, name: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{owner}.{name} must be a positive integer, not {value!r}")


def _check_clock(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise ValueError(f"{name} must be a positive number, not {value!r}")
    return float(value)


def _need(owner: str, field_name: str, got: int, part_name: str, symbol: str,
          need_ns: float, clock_hz: float) -> None:
    """Raise unless ``got`` cycles last at least ``need_ns``."""
    n = cycles(need_ns, clock_hz)
    if got < n:
        raise ValueError(f"{owner}.{field_name} = {got} cycles ({_fmt(ns(got, clock_hz))} ns) "
                         f"violates {part_name} {symbol}: needs >= {_fmt(need_ns)} ns "
                         f"({n} cycles at {_fmt(clock_hz / 1e6)} MHz)")


def _half_period(clock_hz: float, f_hz: float) -> int:
    """``n = ceil(clock / (2 f))``: the SPI clock is ``clock / (2 n)``, never above ``f``."""
    return max(1, math.ceil(round(clock_hz / (2 * f_hz), 9)))


@dataclass(frozen=True)
class AdcTiming:
    """The AD4003 read sequence in clock cycles (see :class:`~fbagen.hdl.spi_adc.SpiAdcReader`).

    Attributes
    ----------
    conv : int
        Cycles CNV is high (tCONV max, tCNVH).
    en : int
        Cycles from the CNV falling edge to the first SCK rising edge (tEN); the
        reader captures SDO in the cycle of each SCK rising edge.
    sck_high, sck_low : int
        SCK high and low cycles (tSCKH; tSCKL and tDSDO: the next bit must be valid
        at the rising edge); ``sck_high + sck_low`` is the SCK period (tSCK).
    quiet : int
        Cycles from the last SCK falling edge to the next CNV rising edge (tQUIET2).
    cycle : int
        Fewest cycles between two CNV rising edges (tCYC).
    """

    conv: int
    en: int
    sck_high: int
    sck_low: int
    quiet: int
    cycle: int

    def __post_init__(self):
        for f in fields(self):
            _positive_int("AdcTiming", f.name, getattr(self, f.name))

    @classmethod
    def for_clock(cls, part: AD4003, clock_hz: float, sck_hz: float) -> AdcTiming:
        """The fastest timing with SCK at most ``sck_hz`` that meets the datasheet.

        SCK is ``clock_hz / (2 n)`` with ``n = ceil(clock_hz / (2 sck_hz))``; a
        phase is longer when a datasheet minimum needs it. Raises ValueError
        naming tSCK when ``sck_hz`` is above the part's maximum.
        """
        _check_part(part, AD4003)
        clock_hz = _check_clock("clock_hz", clock_hz)
        sck_hz = _check_clock("sck_hz", sck_hz)
        if sck_hz > part.sck_max_hz * (1 + 1e-12):
            raise ValueError(f"sck_hz = {_fmt(sck_hz / 1e6)} MHz is above the {part.name} "
                             f"maximum: tSCK needs >= {_fmt(part.t_sck_min_ns)} ns "
                             f"({_fmt(part.sck_max_hz / 1e6)} MHz)")
        c = lambda t: cycles(t, clock_hz)
        n = _half_period(clock_hz, sck_hz)
        high = max(n, c(part.t_sckh_min_ns))
        low = max(n, c(part.t_sckl_min_ns), c(part.t_dsdo_max_ns))
        if high + low < c(part.t_sck_min_ns):
            high = c(part.t_sck_min_ns) - low
        t = cls(conv=max(c(part.t_conv_max_ns), c(part.t_cnvh_min_ns), 1),
                en=max(c(part.t_en_max_ns), 1), sck_high=high, sck_low=low,
                quiet=max(c(part.t_quiet2_min_ns), 1), cycle=max(c(part.t_cyc_min_ns), 1))
        t.check(part, clock_hz)
        return t

    def check(self, part: AD4003, clock_hz: float) -> None:
        """Raise ValueError naming the first AD4003 symbol this timing violates."""
        _check_part(part, AD4003)
        clock_hz = _check_clock("clock_hz", clock_hz)
        _run_checks(self, _ADC_CHECKED, part, clock_hz)

    def sck_hz(self, clock_hz: float) -> float:
        """The SCK frequency of this timing."""
        return clock_hz / (self.sck_high + self.sck_low)


@dataclass(frozen=True)
class DacTiming:
    """The AD5791 write frame in clock cycles (see :class:`~fbagen.hdl.spi_dac.SpiDacWriter`).

    SCLK idles high. SDIN changes only at SYNC falling and at SCLK rising edges.

    Attributes
    ----------
    lead : int
        Cycles from the SYNC falling edge (MSB on SDIN) to the first SCLK falling
        edge (t4; t8 for the MSB).
    sclk_high, sclk_low : int
        SCLK high cycles (t2; t8: SDIN changes at the rising edge) and low cycles
        (t3; t9: SDIN holds until the rising edge; t5: SYNC rises with SCLK,
        ``sclk_low`` cycles after the 24th falling edge). Their sum is t1.
    sync_high : int
        Cycles from SYNC rising to ``ready`` at least (t6); the next frame's SYNC
        falls in the cycle after an accepted ``valid``, so SYNC stays high at
        least ``sync_high + 1`` cycles.
    ldac_delay : int
        Cycles from the SYNC rising edge to the LDAC falling edge (t11).
    ldac_low : int
        Cycles LDAC is low (t10).
    """

    lead: int
    sclk_high: int
    sclk_low: int
    sync_high: int
    ldac_delay: int
    ldac_low: int

    def __post_init__(self):
        for f in fields(self):
            _positive_int("DacTiming", f.name, getattr(self, f.name))

    @classmethod
    def for_clock(cls, part: AD5791, clock_hz: float, sclk_hz: float) -> DacTiming:
        """The fastest timing with SCLK at most ``sclk_hz`` that meets the datasheet.

        Raises ValueError naming t1 when ``sclk_hz`` is above the part's maximum.
        """
        _check_part(part, AD5791)
        clock_hz = _check_clock("clock_hz", clock_hz)
        sclk_hz = _check_clock("sclk_hz", sclk_hz)
        if sclk_hz > part.sclk_max_hz * (1 + 1e-12):
            raise ValueError(f"sclk_hz = {_fmt(sclk_hz / 1e6)} MHz is above the {part.name} "
                             f"maximum: t1 needs >= {_fmt(part.t1_sclk_cycle_min_ns)} ns "
                             f"({_fmt(part.sclk_max_hz / 1e6)} MHz)")
        c = lambda t: cycles(t, clock_hz)
        n = _half_period(clock_hz, sclk_hz)
        high = max(n, c(part.t2_sclk_high_min_ns), c(part.t8_data_setup_min_ns))
        low = max(n, c(part.t3_sclk_low_min_ns), c(part.t9_data_hold_min_ns),
                  c(part.t5_sync_hold_min_ns))
        if high + low < c(part.t1_sclk_cycle_min_ns):
            high = c(part.t1_sclk_cycle_min_ns) - low
        t = cls(lead=max(n, c(part.t4_sync_setup_min_ns), c(part.t8_data_setup_min_ns)),
                sclk_high=high, sclk_low=low, sync_high=max(c(part.t6_sync_high_min_ns), 1),
                ldac_delay=max(c(part.t11_sync_to_ldac_min_ns), 1),
                ldac_low=max(c(part.t10_ldac_low_min_ns), 1))
        t.check(part, clock_hz)
        return t

    def check(self, part: AD5791, clock_hz: float) -> None:
        """Raise ValueError naming the first AD5791 symbol this timing violates."""
        _check_part(part, AD5791)
        clock_hz = _check_clock("clock_hz", clock_hz)
        _run_checks(self, _DAC_CHECKED, part, clock_hz)

    def sclk_hz(self, clock_hz: float) -> float:
        """The SCLK frequency of this timing."""
        return clock_hz / (self.sclk_high + self.sclk_low)


#: What :meth:`AdcTiming.check` checks, in order: ``(field or sum of fields, timing check
#: key)``; the symbol and the limit are the table's (:data:`~fbagen.hdl.checks.TIMING_CHECKS`).
_ADC_CHECKED: tuple[tuple[str, str], ...] = (
    ("conv", "adc_conv"), ("conv", "adc_cnvh"), ("en", "adc_en"), ("sck_high", "adc_sckh"),
    ("sck_low", "adc_sckl"), ("sck_low", "adc_dsdo"), ("quiet", "adc_quiet2"),
    ("cycle", "adc_cyc"), ("sck_high + sck_low", "adc_sck"))
#: What :meth:`DacTiming.check` checks, in order, as :data:`_ADC_CHECKED`.
_DAC_CHECKED: tuple[tuple[str, str], ...] = (
    ("lead", "dac_t4"), ("lead", "dac_t8"), ("sclk_high", "dac_t2"), ("sclk_high", "dac_t8"),
    ("sclk_low", "dac_t3"), ("sclk_low", "dac_t9"), ("sclk_low", "dac_t5"),
    ("sync_high", "dac_t6"), ("ldac_delay", "dac_t11"), ("ldac_low", "dac_t10"),
    ("sclk_high + sclk_low", "dac_t1"))


def _run_checks(timing, checked, part, clock_hz: float) -> None:
    """Raise ValueError at the first of ``checked`` that ``timing`` violates."""
    owner = type(timing).__name__
    for fname, key in checked:
        c = timing_check(key)
        got = sum(getattr(timing, f) for f in fname.split(" + "))
        _need(owner, fname, got, part.name, c.symbol, getattr(part, c.limit), clock_hz)


def _check_part(part, cls) -> None:
    if not isinstance(part, cls):
        raise TypeError(f"part must be an {cls.__name__}, not {type(part).__name__}")
