"""SPI pin timing for Vivado: input/output delays, multicycle paths and IOB packing in the XDC.

Every SPI register (SCK, CNV, SDO capture, SYNC, SCLK, SDIN, LDAC) is clocked
by the system clock, and SCK/SCLK are *registered data* (an FSM sets them,
with phases of whole cycles: :class:`~fbagen.hdl.parts.AdcTiming`,
:class:`~fbagen.hdl.parts.DacTiming`), not clock nets. So every constraint is
relative to the system clock. A generated clock on the SCK port (the usual
way for a forwarded, free-running SPI clock) would describe a divider that is
not there: STA would put SCK edges at fixed phases of the system clock, while
the FSM starts a frame at any cycle and stops SCK between frames.

What the cycle-level timing does not cover is the *absolute* delay of the
SDO read: SCK leaves an output register, travels to the AD4003, which drives
the next bit tDSDO after the falling edge, and the bit travels back to a
capture register ``sck_low + 1`` cycles after the edge that launched SCK
(the reader samples in the cycle after the rising edge; the MSB comes tEN
after CNV falls, ``en + 1`` cycles before its capture). That round trip is
split between two checks Vivado can do:

* ``set_output_delay -max (T - out_ns)`` on every SPI output: each reaches
  its pin at most ``out_ns`` after its clock edge (the same budget for all, so
  pin-to-pin skew stays well inside the datasheet margins of whole cycles);
* ``set_input_delay -max (out_ns + 2 trace + t_data)`` on SDO with a setup
  multicycle of ``sck_low + 1``: the pad-to-register path gets the rest,
  :data:`SDO_PAD_NS`.

``set_input_delay -min`` is tHSDO (the old bit holds that long after the next
SCK falling edge, which comes ``sck_low + sck_high`` cycles after the launch:
hold multicycle ``sck_low + sck_high - 1``). ``set_output_delay -min 0``: the
converters need no hold from the system clock, only pin-to-pin order, which
the common IOB-packed output registers give.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..boards import Board
from ..errors import DesignError
from ..hdl.parts import AD4003, AdcTiming

__all__ = ["SDO_PAD_NS", "SpiIoTiming", "spi_io_timing", "io_constraints"]

#: Budget of the SDO path from the pad to the capture register, ns: IBUF plus routing to a
#: fabric flip-flop, minus the clock's insertion delay at that flip-flop (about -1 ns on an
#: Artix-7 -1 with a BUFG clock; 1 ns keeps a margin).
SDO_PAD_NS = 1.0

#: The SPI output ports of the wrapper (``fbagen_board.xdc`` names), by converter signal.
ADC_OUTPUTS = ("cnv", "sck")
DAC_OUTPUTS = ("sync_n", "sclk", "sdin", "ldac_n")
#: DAC pins that are constant high after reset (a constant in synthesis: nothing to time).
DAC_STATIC = ("clr_n", "reset_n")


def _port(prefix: str, sig: str) -> str:
    return f"fbagen_{prefix}_0__{sig}__io"


@dataclass(frozen=True)
class SpiIoTiming:
    """The numbers of the XDC's SPI constraints, ns (see the module docstring).

    Attributes
    ----------
    period_ns : float
        System clock period T.
    trace_ns : float
        One-way board allowance (``[timing] trace_delay_ns``).
    capture_cycles : int
        Setup multicycle of SDO: ``sck_low + 1``.
    hold_cycles : int
        Hold multicycle of SDO: ``sck_low + sck_high - 1``.
    t_data_ns : float
        The later of tDSDO and the MSB's tEN referred to the same capture edge,
        ``tEN - (en - sck_low) T``.
    data_path : str
        Which of the two it is (``"tDSDO"`` or ``"tEN"``).
    out_ns : float
        Clock-to-pad budget of every SPI output.
    input_max_ns, input_min_ns, output_max_ns, output_min_ns : float
    """

    period_ns: float
    trace_ns: float
    capture_cycles: int
    hold_cycles: int
    t_data_ns: float
    data_path: str
    out_ns: float
    input_max_ns: float
    input_min_ns: float
    output_max_ns: float
    output_min_ns: float


def spi_io_timing(board: Board, clock_hz: float, adc: AdcTiming,
                  adc_part: AD4003 = AD4003()) -> SpiIoTiming:
    """The SPI constraints of ``board`` at ``clock_hz`` for the ADC reader's cycle timing.

    The DAC needs no number of its own: its datasheet limits are met in whole cycles
    (:meth:`~fbagen.hdl.parts.DacTiming.check`) and its pins share the output budget.

    Raises
    ------
    DesignError
        If the SDO round trip leaves no time for the FPGA's outputs (``out_ns <= 0``).
    """
    period = 1e9 / clock_hz
    tr = board.trace_delay_ns
    m = adc.sck_low + 1
    t_en = adc_part.t_en_max_ns - (adc.en - adc.sck_low) * period
    data_path, t_data = (("tEN", t_en) if t_en > adc_part.t_dsdo_max_ns
                         else ("tDSDO", adc_part.t_dsdo_max_ns))
    out = m * period - 2 * tr - t_data - SDO_PAD_NS
    if out <= 0:
        raise DesignError(
            f"the AD4003 SDO read does not fit at hdl.clock_hz = {clock_hz:g}: {m} cycles "
            f"({m * period:g} ns) from the SCK edge to the capture must cover {data_path} "
            f"{t_data:g} ns + 2 x trace_delay_ns {tr:g} ns + {SDO_PAD_NS:g} ns at the pad, "
            f"leaving {out:g} ns for the FPGA's outputs (board {board.name})")
    r = lambda x: round(x, 3)
    return SpiIoTiming(
        period_ns=r(period), trace_ns=tr, capture_cycles=m,
        hold_cycles=adc.sck_low + adc.sck_high - 1, t_data_ns=r(t_data), data_path=data_path,
        out_ns=r(out), input_max_ns=r(out + 2 * tr + t_data),
        input_min_ns=r(adc_part.t_hsdo_min_ns), output_max_ns=r(period - out),
        output_min_ns=0.0)


def _ports(names) -> str:
    return "[get_ports {" + " ".join(names) + "}]"


def io_constraints(board: Board, t: SpiIoTiming, clock: str, adc: AdcTiming,
                   clock_note: str) -> str:
    """The XDC text (``add_constraints``): SPI I/O delays, the SDO multicycle, IOB packing.

    ``clock`` is the TCL expression of the system clock (``[get_clocks ...]``).
    """
    outs = [_port("adc", s) for s in ADC_OUTPUTS] + [_port("dac", s) for s in DAC_OUTPUTS]
    sdo = _port("adc", "sdo")
    p = AD4003()
    f = lambda x: f"{x:.3f}"
    lines = [
        "# fbagen: SPI pin timing (fbagen/export/io_timing.py). Every constraint is relative",
        f"# to the system clock, {clock_note}, T = {f(t.period_ns)} ns: SCK and SCLK are",
        "# registered data of that clock (whole-cycle phases), not clocks; see the README.",
        f"# trace_delay_ns = {t.trace_ns:g} ns one way ({board.name}.toml [timing]).",
        f"# AD4003 SDO: captured sck_low + 1 = {t.capture_cycles} cycles "
        f"({f(t.capture_cycles * t.period_ns)} ns) after the edge that",
        f"#   makes SCK fall; tDSDO {p.t_dsdo_max_ns:g} ns max (SDO valid after SCK falls), "
        f"the MSB tEN {p.t_en_max_ns:g} ns after CNV",
        f"#   falls, en = {adc.en} cycles before its SCK rise: referred to the same edge "
        f"{f(p.t_en_max_ns - (adc.en - adc.sck_low) * t.period_ns)} ns; the later, "
        f"{t.data_path}, counts ({f(t.t_data_ns)} ns).",
        f"#   {f(t.capture_cycles * t.period_ns)} - {f(t.t_data_ns)} - 2 x {t.trace_ns:g} "
        f"(trace) - {SDO_PAD_NS:g} (pad to register) = {f(t.out_ns)} ns for the",
        "#   FPGA's clock to an output pin: every SPI output gets that budget.",
        f"set_output_delay -clock {clock} -max {f(t.output_max_ns)} {_ports(outs)}",
        f"set_output_delay -clock {clock} -min {f(t.output_min_ns)} {_ports(outs)}",
        f"# SDO input delay max: {f(t.out_ns)} (SCK out) + 2 x {t.trace_ns:g} + "
        f"{f(t.t_data_ns)} ({t.data_path}); min: tHSDO {p.t_hsdo_min_ns:g} ns",
        f"# (the bit holds that long after the next SCK fall, sck_low + sck_high = "
        f"{t.hold_cycles + 1} cycles after the launch).",
        f"set_input_delay -clock {clock} -max {f(t.input_max_ns)} {_ports([sdo])}",
        f"set_input_delay -clock {clock} -min {f(t.input_min_ns)} {_ports([sdo])}",
        f"set_multicycle_path -setup -from {_ports([sdo])} {t.capture_cycles}",
        f"set_multicycle_path -hold -from {_ports([sdo])} {t.hold_cycles}",
        "# The SPI outputs leave fbagen_top from registers: pack them into the IOB (equal",
        "# clock-to-pad delays). SDO is not packed: its bit goes to two registers (the shift",
        "# register and the last bit of the word). CLR and RESET are constant high after",
        "# reset (no register after synthesis): they get no delay and no IOB.",
        f"set_property IOB TRUE {_ports(outs)}",
    ]
    return "\n".join(lines)
