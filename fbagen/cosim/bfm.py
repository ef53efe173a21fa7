"""Bus-functional models of the converters and the telemetry UART, one step per clock cycle.

Plain Python (the C++ and Verilog versions follow this file). Each model is
stepped once per clock cycle with the values the DUT drives on its pins in
that cycle; the pins are registered, so "the value in cycle ``c``" is well
defined. An edge "in cycle ``c``" means the pin differs from its value in
cycle ``c - 1``; the time between edges in cycles ``a`` and ``b`` is
``(b - a)`` clock periods. A datasheet time ``t`` ns needs
``cycles(t, clock_hz) = ceil(t * clock_hz / 1e9)`` cycles
(:func:`fbagen.hdl.parts.cycles`). A violation raises :class:`ProtocolError`
whose message names the part and the datasheet symbol and gives the measured
and the required ns.

The shared check runner is :mod:`fbagen.cosim.bfm_base`; the telemetry UART's
receiver and decoder are :mod:`fbagen.cosim.telemetry_bfm` (both named here too).
"""

from __future__ import annotations

from collections.abc import Callable

from amaranth.sim import Simulator

from ..hdl.parts import (AD4003, AD5791, AD5791_POWER_ON_CONTROL, Ad5791Control, Ad5791Register,
                         cycles)
from .bfm_base import ProtocolError, _g, _Timed  # noqa: F401 -- _g: the cocotb models copy it
from .telemetry_bfm import TelemetryFrame, UartRxModel, decode_telemetry

__all__ = [
    "Ad4003Model",
    "Ad5791Model",
    "ProtocolError",
    "TelemetryFrame",
    "UartRxModel",
    "controller_code",
    "decode_telemetry",
    "simulate",
]


class Ad4003Model(_Timed):
    """The AD4003 in 3-wire CS mode without busy indicator (SDI tied high).

    Parameters
    ----------
    part : AD4003
    clock_hz : float
    sample : callable, optional
        ``sample(cycle) -> int``: the code converted at the CNV rising edge in
        ``cycle`` (signed, within ``part.bits``). Default: always 0.

    The host is assumed to capture SDO in the cycle of each SCK rising edge
    (as :class:`~fbagen.hdl.spi_adc.SpiAdcReader` does). ``step`` returns SDO
    for the cycle: the MSB from ``cycles(tEN)`` cycles after the CNV falling
    edge, each next bit from ``cycles(tDSDO)`` cycles after an SCK falling
    edge; before that, and while the old bit's hold time cannot be guaranteed,
    it returns the *complement* of the coming bit, so a host that samples early
    reads wrong data. High impedance (CNV high, after the last bit) reads 0.

    Attributes
    ----------
    conversions : list of (int, int)
        ``(cycle of the CNV rising edge, code)`` of every conversion.
    reads : list of int
        Number of SCK pulses of each finished read.
    """

    def __init__(self, part: AD4003, clock_hz: float,
                 sample: Callable[[int], int] | None = None):
        if not isinstance(part, AD4003):
            raise TypeError(f"part must be an AD4003, not {type(part).__name__}")
        super().__init__(part, clock_hz)
        self.sample = sample if sample is not None else (lambda cycle: 0)
        self.conversions: list[tuple[int, int]] = []
        self.reads: list[int] = []
        self._prev = (0, 0)
        self._rise = self._fall = None        # CNV edges of the current conversion
        self._code = 0
        self._reading = False
        self._pulses = 0                      # SCK rising edges of this read
        self._index = 0                       # bit on SDO (SCK falling edges so far)
        self._valid_from = 0
        self._sck_rise = self._sck_fall = None

    def _bit(self, index: int) -> int:
        return (self._code >> (self.part.bits - 1 - index)) & 1

    def step(self, cnv: int, sck: int) -> int:
        """Advance one cycle with the pins ``cnv``, ``sck``; return ``sdo`` for this cycle."""
        c, p = self.cycle, self.part
        cnv, sck = int(bool(cnv)), int(bool(sck))
        pcnv, psck = self._prev
        if cnv and not pcnv:
            self._cnv_rise(c)
        if pcnv and not cnv:
            self._cnv_fall(c)
        if sck != psck:
            self._sck_edge(c, rising=bool(sck))
        self._prev = (cnv, sck)
        self.cycle += 1
        if not (self._reading and self._index < p.bits):
            return 0
        bit = self._bit(self._index)
        return bit if c >= self._valid_from else 1 - bit

    def _cnv_rise(self, c: int) -> None:
        p = self.part
        if self._rise is not None:
            self._at("cnv_rise", c)
            if self._sck_fall is not None and self._sck_fall > self._rise:
                self._at("cnv_rise_after_read", c)
            self._end_read()
        code = int(self.sample(c))
        lo, hi = -(1 << (p.bits - 1)), (1 << (p.bits - 1)) - 1
        if not lo <= code <= hi:
            raise ValueError(f"sample({c}) must be an integer in [{lo}, {hi}], not {code}")
        self._rise, self._fall, self._code = c, None, code & ((1 << p.bits) - 1)
        self.conversions.append((c, code))

    def _end_read(self) -> None:
        if self._pulses != self.part.bits:
            self._fail("adc_short_read", pulses=self._pulses, rise=self._rise,
                       bits=self.part.bits)
        self.reads.append(self._pulses)

    def _cnv_fall(self, c: int) -> None:
        p = self.part
        self._at("cnv_fall", c)
        self._fall, self._reading, self._pulses, self._index = c, True, 0, 0
        self._valid_from = c + cycles(p.t_en_max_ns, self.clock_hz)

    def _sck_edge(self, c: int, rising: bool) -> None:
        p = self.part
        if self._rise is None:
            return                              # no conversion yet: SDO is high impedance
        if self._fall is None:                  # CNV still high: the conversion runs
            self._at("sck_edge_converting", c)
            return
        if rising:
            self._sck_rising(c)
        else:
            self._at("sck_fall", c)
            self._sck_fall = c
            self._index += 1
            self._valid_from = c + cycles(p.t_dsdo_max_ns, self.clock_hz)

    def _sck_rising(self, c: int) -> None:
        p = self.part
        if self._pulses == 0:
            self._at("sck_rise_first", c)
        else:
            self._at("sck_rise_next", c)
        self._pulses += 1
        if self._pulses > p.bits:
            self._fail("adc_long_read", pulses=self._pulses, rise=self._rise, bits=p.bits)
        self._sck_rise = c


def _signed(value: int, bits: int) -> int:
    return value - (1 << bits) if value >> (bits - 1) & 1 else value


class Ad5791Model(_Timed):
    """The AD5791 write path: 24-bit frames, control register, LDAC, CLR and RESET.

    Parameters
    ----------
    part : AD5791
    clock_hz : float

    ``step(sync_n, sclk, sdin, ldac_n, clr_n, reset_n)`` per cycle. A bit is
    latched at each SCLK falling edge while SYNC is low: the SDIN value of the
    cycle before the edge. SDIN must have been stable ``cycles(t8)`` cycles at
    the edge (a change in the edge's own cycle is 0 ns of setup) and must not
    change for ``cycles(t9)`` cycles from the edge. A frame is executed at the
    SYNC rising edge and must have exactly 24 falling edges.

    Power-on (and RESET low) state, as the datasheet's "Power-On to 0 V": the
    control register is 0x00000E (OPGND, DACTRI, RBUF): the DAC is tristated and
    its output clamped to AGND via ~6 kOhm, 0 V, which :attr:`output` reports as
    code 0; the DAC register is 0x80000 (the most negative two's-complement
    code, VREFN). A DAC-register write (or LDAC) before a control write has
    cleared OPGND and DACTRI is a :class:`ProtocolError`. A DAC-register write
    takes effect at the next LDAC falling edge (or at SYNC rising if LDAC is
    already low); CLR low loads the clearcode register (default 0).

    Attributes
    ----------
    updates : list of (int, int)
        ``(cycle of the LDAC falling edge, signed code)`` of every output update.
    frames : list of (int, int)
        ``(cycle of the SYNC rising edge, 24-bit word)`` of every frame.
    control : int
        The control register.
    """

    def __init__(self, part: AD5791, clock_hz: float):
        if not isinstance(part, AD5791):
            raise TypeError(f"part must be an AD5791, not {type(part).__name__}")
        super().__init__(part, clock_hz)
        self.updates: list[tuple[int, int]] = []
        self.frames: list[tuple[int, int]] = []
        self._prev = (1, 1, 0, 1, 1, 1)
        self._sync_rise = self._sync_fall = None
        self._in_frame = False
        self._falls = 0
        self._word = 0
        self._sclk_fall = self._sclk_rise = None
        self._sdin_change = -(1 << 30)
        self._ldac_fall = None
        self._power_on()

    def _power_on(self) -> None:
        self.control = AD5791_POWER_ON_CONTROL
        self.dac_register = 0x80000       # written value (two's complement: VREFN)
        self.clearcode = 0
        self._dac = 0x80000               # the value the output shows when not clamped

    # ------------------------------------------------------------ state
    @property
    def clamped(self) -> bool:
        """True while OPGND or DACTRI is set: the output is clamped to AGND (0 V)."""
        return bool(self.control & (Ad5791Control.OPGND | Ad5791Control.DACTRI))

    def _code(self, raw: int) -> int:
        """A 20-bit register value as a signed code (offset binary shifted to midscale 0)."""
        if self.control & Ad5791Control.BIN2SC:
            return raw - (1 << (self.part.bits - 1))
        return _signed(raw, self.part.bits)

    @property
    def output(self) -> int:
        """The signed code the output shows now; 0 (0 V) while clamped."""
        return 0 if self.clamped else self._code(self._dac)

    # ------------------------------------------------------------ stepping
    def step(self, sync_n: int, sclk: int, sdin: int, ldac_n: int = 1, clr_n: int = 1,
             reset_n: int = 1) -> None:
        """Advance one cycle with the pin values the DUT drives in it."""
        c = self.cycle
        now = tuple(int(bool(v)) for v in (sync_n, sclk, sdin, ldac_n, clr_n, reset_n))
        psync, psclk, psdin, pldac, pclr, _ = self._prev
        sync_n, sclk, sdin, ldac_n, clr_n, reset_n = now
        self._prev = now
        self.cycle += 1
        if not reset_n:
            self._power_on()
            self._in_frame = False
            return
        if sdin != psdin:
            self._sdin_changed(c)
        if psync and not sync_n:
            self._sync_falling(c)
        if psclk and not sclk and self._in_frame:
            self._sclk_falling(c, psdin)
        if sclk and not psclk:
            self._sclk_rising(c)
        if sync_n and not psync and self._in_frame:
            self._sync_rising(c, ldac_n)
        if pldac and not ldac_n:
            self._ldac_falling(c)
        if ldac_n and not pldac:
            self._at("ldac_rise", c)
        if pclr and not clr_n:
            self._dac = self.clearcode
            self._record(c)

    def _sdin_changed(self, c: int) -> None:
        if self._falls:
            self._at("sdin_change_in_frame", c)
        self._sdin_change = c

    def _sync_falling(self, c: int) -> None:
        self._at("sync_fall", c)
        self._in_frame, self._falls, self._word, self._sync_fall = True, 0, 0, c

    def _sclk_falling(self, c: int, bit: int) -> None:
        p = self.part
        self._at("sclk_fall_first" if self._falls == 0 else "sclk_fall_next", c)
        self._at("sclk_fall", c)
        self._falls += 1
        if self._falls > p.frame_bits:
            self._fail("dac_long_frame", falls=self._falls, frame_bits=p.frame_bits)
        self._word = (self._word << 1) | bit
        self._sclk_fall = c

    def _sclk_rising(self, c: int) -> None:
        if self._falls:
            self._at("sclk_rise_in_frame", c)
        self._sclk_rise = c

    def _sync_rising(self, c: int, ldac_n: int) -> None:
        p = self.part
        if self._falls:
            self._at("sync_rise_in_frame", c)
        if self._falls != p.frame_bits:
            self._fail("dac_short_frame", falls=self._falls, frame_bits=p.frame_bits)
        self._in_frame, self._sync_rise = False, c
        self._falls = 0
        self.frames.append((c, self._word))
        self._execute(c, self._word, ldac_low=not ldac_n)

    def _execute(self, c: int, word: int, ldac_low: bool) -> None:
        if word >> 23:
            return                              # a read: nothing changes on the write path
        reg, data = (word >> 20) & 0x7, word & 0xFFFFF
        if reg == Ad5791Register.DAC:
            if self.clamped:
                self._fail("dac_clamped_write", cycle=c)
            self.dac_register = data
            if ldac_low:
                self._load(c)
        elif reg == Ad5791Register.CONTROL:
            self.control = data & 0x3FE
        elif reg == Ad5791Register.CLEARCODE:
            self.clearcode = data
        elif reg == Ad5791Register.SOFTWARE_CONTROL:
            if data & 4:
                self._power_on()
            elif data & 2:
                self._dac = self.clearcode
                self._record(c)
            elif data & 1:
                self._load(c)

    def _ldac_falling(self, c: int) -> None:
        if self._in_frame:
            self._fail("dac_ldac_in_frame", cycle=c)
        self._at("ldac_fall", c)
        self._ldac_fall = c
        if self.clamped:
            self._fail("dac_clamped_ldac", cycle=c)
        self._load(c)

    def _load(self, c: int) -> None:
        self._dac = self.dac_register
        self._record(c)

    def _record(self, c: int) -> None:
        self.updates.append((c, self._code(self._dac)))


def controller_code(part: AD5791, code: int, bits: int, sample: int) -> int:
    """The controller's ``bits``-bit code that the AD5791 output ``code`` (signed) stands for.

    A controller narrower than the part writes its code left-justified in the
    part's 20-bit DAC register (same full scale, one controller LSB is
    ``2 ** (20 - bits)`` part LSBs, :class:`~fbagen.hdl.spi_dac.SpiDacWriter`),
    so the part's low ``20 - bits`` bits must be 0; the code is then
    ``code >> (20 - bits)``. ``sample`` is the update's index, for the message.
    """
    shift = part.bits - bits
    if shift < 0:
        raise ValueError(f"bits must be at most {part.bits}, not {bits}")
    if code & ((1 << shift) - 1):
        raise ProtocolError(f"{part.name} data violated: code {code} of sample {sample} is "
                            f"not a {bits}-bit code left-justified in "
                            f"{part.bits} bits (DB{shift - 1}..DB0 must be 0)")
    return code >> shift


def simulate(dut, n_cycles: int, per_cycle: Callable, *, clock_hz: float = 100e6) -> None:
    """Run ``dut`` in the Amaranth simulator for ``n_cycles`` cycles.

    ``per_cycle(ctx, cycle)`` is called in every cycle, after the registers of
    that cycle have settled and before the clock edge that ends it: it reads
    the DUT's pins with ``ctx.get``, steps the models, and sets the DUT's
    inputs for this cycle with ``ctx.set``. Cycle 0 is the first cycle after
    reset.
    """

    async def testbench(ctx):
        for c in range(n_cycles):
            per_cycle(ctx, c)
            await ctx.tick()

    sim = Simulator(dut)
    sim.add_clock(1.0 / clock_hz)
    sim.add_testbench(testbench)
    sim.run()
