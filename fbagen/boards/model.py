"""A validated board: its part, pins, I/O style and analog parts; its clock synthesiser check.

The types a board file becomes (:class:`Board` and its parts, the platform's
:class:`Family`), and :func:`check_clock`: whether the family's MMCME2 or
EHXPLLL makes ``hdl.clock_hz`` from the board oscillator. Reading the files is
:mod:`fbagen.boards.files`.
"""

from __future__ import annotations

import enum
import importlib
from dataclasses import dataclass
from pathlib import Path

from ..board_clock import (MMCM_LIMITS, PLL_LIMITS, MmcmParams, PllParams, mmcm_for,
                           nearest_clocks, nearest_pll_clocks, pll_for)
from ..errors import DesignError
from ..fixed.cost import Multiplier

__all__ = ["Family", "IoStandard", "Slew", "Part", "PlatformPin", "ConnectorWiring", "IoStyle",
           "Analog", "Board", "ADC_SIGNALS", "DAC_SIGNALS", "INPUT_SIGNALS", "check_clock",
           "board_mmcm", "board_pll"]

#: AD4003 pins the FPGA drives or reads (3-wire CS mode: SDI is tied high on the
#: converter board, so it is not wired to the FPGA). AD4003 data sheet Rev. B, Fig. 2.
ADC_SIGNALS: tuple[str, ...] = ("cnv", "sck", "sdo")
#: AD5791 pins the FPGA drives (SDO, the read-back, is not used). AD5791 data
#: sheet Rev. F, Table 5 (pin functions).
DAC_SIGNALS: tuple[str, ...] = ("sync_n", "sclk", "sdin", "ldac_n", "clr_n", "reset_n")
#: The inputs among them (the rest are FPGA outputs).
INPUT_SIGNALS = frozenset({"sdo"})


class Family(enum.Enum):
    """The FPGA family of a board's platform: what makes its clock and how its pins are set."""

    XILINX_7 = "xilinx_7"          #: Artix-7 etc.: MMCME2, XDC, Vivado TCL
    LATTICE_ECP5 = "lattice_ecp5"  #: ECP5: EHXPLLL, LPF, Yosys + nextpnr-ecp5 + ecppack

    @property
    def multiplier(self) -> Multiplier:
        """The family's hard multiplier, which the core splits its products for."""
        return Multiplier.DSP48E1 if self is Family.XILINX_7 else Multiplier.MULT18X18D

    @property
    def toolchain(self) -> str:
        """The Amaranth toolchain name of the family's platform."""
        return "Vivado" if self is Family.XILINX_7 else "Trellis"

    @property
    def io_type_key(self) -> str:
        """The platform's attribute for the I/O standard."""
        return "IOSTANDARD" if self is Family.XILINX_7 else "IO_TYPE"

    @property
    def slew_key(self) -> str:
        """The platform's attribute for the output slew rate."""
        return "SLEW" if self is Family.XILINX_7 else "SLEWRATE"

    @property
    def clock_maker(self) -> str:
        """What makes a clock other than the oscillator."""
        return "an MMCME2" if self is Family.XILINX_7 else "the ECP5 PLL (EHXPLLL)"


class IoStandard(enum.Enum):
    """The single-ended LVCMOS I/O standards that boards here use."""

    LVCMOS33 = "LVCMOS33"
    LVCMOS25 = "LVCMOS25"
    LVCMOS18 = "LVCMOS18"

    @property
    def drives_ma(self) -> tuple[int, ...]:
        """The allowed 7-series ``DRIVE`` values in mA (UG471 v1.10, SelectIO, LVCMOS DRIVE)."""
        return self.drives_for(Family.XILINX_7)

    def drives_for(self, family: Family) -> tuple[int, ...]:
        """The allowed ``DRIVE`` values in mA of ``family``: 7-series as :attr:`drives_ma`;
        ECP5 4, 8, 12, 16 for LVCMOS33/25/18 (FPGA-TN-02032, ECP5 sysI/O usage guide,
        "Programmable drive")."""
        if family is Family.LATTICE_ECP5:
            return (4, 8, 12, 16)
        return (2, 4, 6, 8, 12, 16) if self is IoStandard.LVCMOS18 else (4, 8, 12, 16)


class Slew(enum.Enum):
    """Output slew rate (the ``SLEW`` attribute)."""

    SLOW = "SLOW"
    FAST = "FAST"


@dataclass(frozen=True)
class Part:
    """A part as Amaranth's platform spells it (``device``, ``package``, ``speed``)."""

    device: str
    package: str
    speed: str
    family: Family = Family.XILINX_7

    @property
    def name(self) -> str:
        """The vendor's part name: Vivado's ``xc7a35ticsg324-1L``, Lattice's
        ``LFE5U-85F-6BG381`` (without the temperature grade)."""
        if self.family is Family.LATTICE_ECP5:
            return f"{self.device}-{self.speed}{self.package}"
        return f"{self.device}{self.package}-{self.speed}"


@dataclass(frozen=True)
class PlatformPin:
    """A resource of the platform (``("led", 0)``), optionally one subsignal (``"tx"``)."""

    resource: str
    number: int
    subsignal: str | None = None

    def __str__(self) -> str:
        sub = f".{self.subsignal}" if self.subsignal else ""
        return f"{self.resource}#{self.number}{sub}"


@dataclass(frozen=True)
class ConnectorWiring:
    """Signals on the pins of one connector: ``pins`` is ``((signal, pin), ...)``, a pin a
    number (a Pmod's 1-4, 7-10) or the platform's name (the ULX3S header's ``"0+"``).

    ``label`` is the board's own name of the connector (its silkscreen: the Arty's
    ``"JB"``), ``None`` when the board file gives none.
    """

    connector: tuple[str, int]
    pins: tuple[tuple[str, int | str], ...]
    label: str | None = None

    def pin(self, signal: str) -> int | str:
        """The connector pin of ``signal``."""
        return dict(self.pins)[signal]

    @property
    def name(self) -> str:
        """The connector as every generated file names it: the board's name with
        amaranth-boards' in parentheses (``"JB (pmod#1)"``), or amaranth-boards' alone."""
        platform = f"{self.connector[0]}#{self.connector[1]}"
        return f"{self.label} ({platform})" if self.label else platform


@dataclass(frozen=True)
class IoStyle:
    """I/O standard of every converter, UART and LED pin; drive and slew of the outputs."""

    standard: IoStandard
    drive_ma: int
    slew: Slew


@dataclass(frozen=True)
class Analog:
    """What the board file assumes around the converters (quoted in the board README)."""

    adc_reference: str
    dac_reference: str
    coil_driver: str


@dataclass(frozen=True)
class Board:
    """One validated board file.

    Attributes
    ----------
    name : str
        The file name without ``.toml``.
    path : Path
    description : str
    platform : str
        ``"module:Class"`` of the amaranth-boards platform.
    part : Part
        The part; equal to the platform's.
    family : Family
        The platform's FPGA family (``part.family``).
    clock : PlatformPin
    clock_hz : float
        The board oscillator; equal to the platform resource's clock constraint.
    reset : PlatformPin
        The reset button (its polarity is the platform's: ``PinsN`` when active low).
    io : IoStyle
    adc, dac : ConnectorWiring
    uart_tx, led_sat, led_run : PlatformPin
    uart_rx : PlatformPin or None
        ``[uart] rx``: the command channel's input (USB-UART, host to FPGA), which a
        runtime-coefficient design needs; None when the file has no ``rx``.
    trace_delay_ns : float
        ``[timing] trace_delay_ns``: one-way delay allowance of a converter signal
        between the FPGA pin and the converter pin (board traces, connector, cable).
    analog : Analog
    """

    name: str
    path: Path
    description: str
    platform: str
    part: Part
    clock: PlatformPin
    clock_hz: float
    reset: PlatformPin
    io: IoStyle
    adc: ConnectorWiring
    dac: ConnectorWiring
    uart_tx: PlatformPin
    led_sat: PlatformPin
    led_run: PlatformPin
    trace_delay_ns: float
    analog: Analog
    uart_rx: PlatformPin | None = None

    def platform_class(self) -> type:
        """The amaranth-boards platform class (imported)."""
        module, _, cls = self.platform.partition(":")
        return getattr(importlib.import_module(module), cls)

    @property
    def family(self) -> Family:
        return self.part.family

    def check_clock(self, clock_hz: float) -> None:
        """:func:`check_clock` of this board."""
        check_clock(self, clock_hz)

    def make_platform(self):
        """A fresh instance of the platform (Vivado or Trellis toolchain)."""
        return self.platform_class()(toolchain=self.family.toolchain)


# -- finding board files --------------------------------------------------------------------


def board_mmcm(board: Board, clock_hz: float) -> MmcmParams | None:
    """The MMCME2 that makes ``clock_hz`` from the board oscillator; None if ``clock_hz`` is
    the oscillator itself (no MMCM), if no MMCME2 setting makes it, or on an ECP5 board."""
    if clock_hz == board.clock_hz or board.family is not Family.XILINX_7:
        return None
    return mmcm_for(board.clock_hz, clock_hz)


def board_pll(board: Board, clock_hz: float) -> PllParams | None:
    """The EHXPLLL that makes ``clock_hz`` from the oscillator of an ECP5 board; None if
    ``clock_hz`` is the oscillator itself, if no setting makes it, or on a Xilinx board."""
    if clock_hz == board.clock_hz or board.family is not Family.LATTICE_ECP5:
        return None
    return pll_for(board.clock_hz, clock_hz)


def check_clock(board: Board, clock_hz: float) -> None:
    """``hdl.clock_hz`` must be the board oscillator or a frequency the family's clock
    synthesiser (MMCME2, EHXPLLL) makes from it.

    Cheap (no HDL): call it as soon as the board and the design file are loaded.

    Raises
    ------
    DesignError
        One line naming the nearest whole-MHz frequencies the MMCME2 or PLL can make.
    """
    if clock_hz == board.clock_hz or board_mmcm(board, clock_hz) is not None \
            or board_pll(board, clock_hz) is not None:
        return
    if board.family is Family.LATTICE_ECP5:
        _refuse_pll(board, clock_hz)
    lim = MMCM_LIMITS
    below, above = nearest_clocks(board.clock_hz, clock_hz)
    near = " or ".join(f"{f / 1e6:g} MHz" for f in (below, above) if f is not None)
    raise DesignError(f"hdl.clock_hz = {clock_hz:g} cannot be made from the "
                      f"{board.clock_hz / 1e6:g} MHz oscillator of board {board.name} by an "
                      f"MMCME2 (f x M / (D x O), integers, VCO {lim.vco_min_hz / 1e6:g}-"
                      f"{lim.vco_max_hz / 1e6:g} MHz, output up to {lim.out_max_hz / 1e6:g} "
                      f"MHz); the nearest it makes: {near}")


def _refuse_pll(board: Board, clock_hz: float) -> None:
    lim = PLL_LIMITS
    below, above = nearest_pll_clocks(board.clock_hz, clock_hz)
    near = " or ".join(f"{f / 1e6:g} MHz" for f in (below, above) if f is not None)
    raise DesignError(f"hdl.clock_hz = {clock_hz:g} cannot be made from the "
                      f"{board.clock_hz / 1e6:g} MHz oscillator of board {board.name} by the "
                      f"ECP5 PLL (f / CLKI_DIV x CLKFB_DIV, integers, PFD at least "
                      f"{lim.pfd_min_hz / 1e6:g} MHz, VCO {lim.vco_min_hz / 1e6:g}-"
                      f"{lim.vco_max_hz / 1e6:g} MHz, output up to {lim.out_max_hz / 1e6:g} "
                      f"MHz); the nearest it makes: {near}")
