"""Board files: which FPGA board, which part, and where the converters plug in.

A board file (``boards/<name>.toml``; the format is in ``boards/README.md``)
names an amaranth-boards platform class, the part it expects, the clock and
reset resources, the pins of the AD4003 ADC and the AD5791 DAC on connectors
(Pmod pin numbers, or header pin names such as the ULX3S's ``"0+"``, resolved
to FPGA pins by amaranth-boards), the UART TX and the two LEDs, and the I/O
standard. Pin names of the FPGA live only in amaranth-boards; the board file
holds connector pins. The platform's :class:`Family` decides what applies: a
Xilinx 7-series board gets an MMCME2 and Vivado's IOSTANDARD/DRIVE/SLEW, an
ECP5 board the EHXPLLL and the Lattice platform's IO_TYPE/DRIVE/SLEWRATE.

:func:`load_board` validates everything it can before any HDL is built; every
error names the file and the key: ``arty_a7_35.toml: adc.cnv must be ...,
not ...``. A board is found by name in the board directory
(:func:`boards_dir`: ``fbagen/_data/boards`` in a wheel, ``boards/`` in the
repository) or given as a path to a ``.toml`` file.
"""

from __future__ import annotations

import enum
import importlib
import math
from dataclasses import dataclass
from pathlib import Path

from amaranth.build import Pins
from amaranth.vendor import LatticePlatform, XilinxPlatform

from .board_clock import (MMCM_LIMITS, PLL_LIMITS, MmcmParams, PllParams, mmcm_for,
                          nearest_clocks, nearest_pll_clocks, pll_for)
from .config.table import Table, printable, read_toml, show
from .errors import ConfigError, DesignError
from .fixed.cost import Multiplier
from .resources import data_dir

__all__ = ["Family", "IoStandard", "Slew", "Part", "PlatformPin", "ConnectorWiring", "IoStyle", "Analog",
           "Board", "ADC_SIGNALS", "DAC_SIGNALS", "boards_dir", "available_boards",
           "load_board", "check_clock", "board_mmcm", "board_pll"]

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

def boards_dir() -> Path:
    """The directory of the shipped board files."""
    return data_dir("boards")


def available_boards() -> tuple[str, ...]:
    """Names of the shipped boards, sorted."""
    return tuple(sorted(p.stem for p in boards_dir().glob("*.toml")))


# -- validation -----------------------------------------------------------------------------

class _Reader(Table):
    """A board file's table: the design file's reader (:class:`~fbagen.config.table.Table`),
    every message after the file's name, with the board's own kinds of value."""

    def sub(self, key: str, allowed: tuple[str, ...]) -> "_Reader":
        value = self.get(key)
        if not isinstance(value, dict):
            raise self.error(key, "a table", value)
        sub = _Reader(value, self.key(key), self.origin)
        sub.only(allowed)
        return sub

    def text(self, key: str) -> str:
        value = self.get(key)
        if not isinstance(value, str) or not value:
            raise self.error(key, "a non-empty string", value)
        return value

    def enum(self, key: str, cls: type[enum.Enum]):
        value = self.get(key)
        names = [m.value for m in cls]
        if value not in names:
            raise self.error(key, " or ".join(f'"{n}"' for n in names), value)
        return cls(value)

    def frequency(self, key: str) -> float:
        value = self.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or value <= 0:
            raise self.error(key, "a positive number (Hz)", value)
        return float(value)

    def platform_pin(self, key: str, platform_cls: type) -> PlatformPin:
        value = self.get(key)
        ok = isinstance(value, list) and len(value) in (2, 3) and isinstance(value[0], str) \
            and isinstance(value[1], int) and not isinstance(value[1], bool) \
            and (len(value) == 2 or isinstance(value[2], str))
        if not ok:
            raise self.error(key, '[resource, number] or [resource, number, subsignal] of '
                                  'the platform, e.g. ["led", 0]', value)
        pin = PlatformPin(*value)
        resources = {(r.name, r.number): r for r in platform_cls.resources}
        res = resources.get((pin.resource, pin.number))
        if res is None:
            raise self.fail(key, f"= {show(value)} is not a resource of "
                                 f"{platform_cls.__name__}")
        subs = {s.name: s for s in res.ios if hasattr(s, "ios")}
        if pin.subsignal is not None and pin.subsignal not in subs:
            raise self.fail(key, f"= {show(value)}: resource {pin.resource}#{pin.number} of "
                                 f"{platform_cls.__name__} has no subsignal "
                                 f"{pin.subsignal!r} (it has: {', '.join(subs) or 'none'})")
        return pin


def _platform(r: _Reader) -> tuple[str, type]:
    spec = r.text("platform")
    module, sep, cls = spec.partition(":")
    if not sep or not all(m.isidentifier() for m in module.split(".")) \
            or not cls.isidentifier():
        raise r.error("platform", 'an amaranth-boards platform class "module:Class"', spec)
    try:
        platform_cls = getattr(importlib.import_module(module), cls)
    except (ImportError, AttributeError) as exc:
        raise r.fail("platform", f'= {show(spec)} cannot be imported: '
                                 f'{printable(str(exc))}') from None
    if not (isinstance(platform_cls, type) and issubclass(platform_cls, XilinxPlatform)) \
            and family_of(platform_cls) is None:
        raise r.error("platform", "a Xilinx 7-series or Lattice ECP5 platform class "
                                  "(amaranth.vendor.XilinxPlatform, LatticePlatform)", spec)
    return spec, platform_cls


def family_of(platform_cls: type) -> Family | None:
    """The :class:`Family` of an amaranth-boards platform class, None if fbagen has none."""
    if issubclass(platform_cls, XilinxPlatform):
        return Family.XILINX_7
    if issubclass(platform_cls, LatticePlatform) \
            and str(getattr(platform_cls, "device", "")).startswith(("LFE5U", "LFE5UM")):
        return Family.LATTICE_ECP5
    return None


def _part(r: _Reader, platform_cls: type) -> Part:
    t = r.sub("part", ("device", "package", "speed"))
    part = Part(t.text("device"), t.text("package"), t.text("speed"), family_of(platform_cls))
    for key in ("device", "package", "speed"):
        have = getattr(platform_cls, key)
        if getattr(part, key) != have:
            raise t.fail(key, f'= {show(getattr(part, key))} does not match the platform\'s '
                              f'"{have}" ({platform_cls.__name__}, part '
                              f'{have_part(platform_cls)})')
    return part


def have_part(platform_cls: type) -> str:
    """The part name of a platform class (:attr:`Part.name`)."""
    return Part(platform_cls.device, platform_cls.package, platform_cls.speed,
                family_of(platform_cls)).name


def _default_pin(t: _Reader, platform_cls: type) -> PlatformPin:
    """A clock or reset resource: Amaranth requests the default clock and reset as number 0."""
    pin = t.platform_pin("resource", platform_cls)
    if pin.number != 0 or pin.subsignal is not None:
        raise t.error("resource", '[name, 0] (Amaranth requests the default clock and reset '
                                  'as resource number 0)', [pin.resource, pin.number])
    return pin


def _clock(r: _Reader, platform_cls: type) -> tuple[PlatformPin, float]:
    t = r.sub("clock", ("resource", "frequency_hz"))
    pin = _default_pin(t, platform_cls)
    hz = t.frequency("frequency_hz")
    res = {(x.name, x.number): x for x in platform_cls.resources}[pin.resource, pin.number]
    if res.clock is None:
        raise t.fail("resource", f"= {pin} has no clock constraint in "
                                 f"{platform_cls.__name__}")
    if res.clock.frequency != hz:
        raise t.fail("frequency_hz", f"= {hz:g} does not match {pin}'s clock constraint "
                                     f"{res.clock.frequency:g} Hz in {platform_cls.__name__}")
    return pin, hz


def _io(r: _Reader, family: Family) -> IoStyle:
    t = r.sub("io", ("standard", "drive_ma", "slew"))
    std = t.enum("standard", IoStandard)
    drive = t.integer("drive_ma")
    drives = std.drives_for(family)
    if drive not in drives:
        which = "ECP5 " if family is Family.LATTICE_ECP5 else ""
        raise t.error("drive_ma", f"one of {', '.join(map(str, drives))} "
                                  f"(the {which}{std.value} DRIVE values)", drive)
    return IoStyle(std, drive, t.enum("slew", Slew))


def _wiring(r: _Reader, key: str, signals: tuple[str, ...], platform_cls: type,
            used: dict) -> ConnectorWiring:
    t = r.sub(key, ("connector", "label", *signals))
    label = t.text("label") if t.has("label") else None
    conn = t.get("connector")
    if not (isinstance(conn, list) and len(conn) == 2 and isinstance(conn[0], str)
            and isinstance(conn[1], int) and not isinstance(conn[1], bool)):
        raise t.error("connector", '[name, number] of a platform connector, e.g. ["pmod", 0]',
                      conn)
    conns = {(c.name, c.number): c for c in platform_cls.connectors}
    connector = conns.get((conn[0], conn[1]))
    if connector is None:
        names = ", ".join(f"{n}#{k}" for n, k in conns)
        raise t.fail("connector", f"= {show(conn)} is not a connector of "
                                  f"{platform_cls.__name__} (it has: {names})")
    numbered = all(p.isdigit() for p in connector.mapping)
    if numbered:
        signal_pins = sorted(int(p) for p in connector.mapping)
        what = f"a signal pin number of {conn[0]}#{conn[1]} ({_ranges(signal_pins)})"
    else:
        signal_pins = list(connector.mapping)
        what = (f'a pin of {conn[0]}#{conn[1]} as the platform names it ("'
                f'{signal_pins[0]}", "{signal_pins[1]}", ... "{signal_pins[-1]}")')
    pins = []
    for sig in signals:
        n = t.get(sig)
        kind = int if numbered else str
        if isinstance(n, bool) or not isinstance(n, kind) or n not in signal_pins:
            raise t.error(sig, what, n)
        where = (conn[0], conn[1], n)
        if where in used:
            raise t.fail(sig, f"= {n}: {conn[0]}#{conn[1]} pin {n} is already {used[where]}")
        used[where] = f"{key}.{sig}"
        pins.append((sig, n))
    return ConnectorWiring((conn[0], conn[1]), tuple(pins), label)


def _ranges(numbers: list[int]) -> str:
    """``[1, 2, 3, 4, 7, 8]`` -> ``"1-4, 7-8"``."""
    out, start = [], None
    for i, n in enumerate(numbers):
        if start is None:
            start = n
        if i + 1 == len(numbers) or numbers[i + 1] != n + 1:
            out.append(f"{start}-{n}" if n != start else f"{n}")
            start = None
    return ", ".join(out)


def _single_pin(r: _Reader, key: str, platform_cls: type, dirs: tuple[str, ...],
                what: str) -> PlatformPin:
    """A one-pin platform resource (or subsignal) of direction ``dirs``."""
    pin = r.platform_pin(key, platform_cls)
    pins = _pins_of(platform_cls, pin)
    if pins is None or len(pins.names) != 1 or pins.dir not in dirs:
        raise r.fail(key, f"= {pin} must be a single {what} pin of {platform_cls.__name__}")
    return pin


def _output_pin(r: _Reader, key: str, platform_cls: type, io: IoStyle) -> PlatformPin:
    """A one-pin platform output (UART TX, an LED) in the board's I/O standard."""
    return _styled_pin(r, key, platform_cls, io, ("o", "io"), "output")


def _input_pin(r: _Reader, key: str, platform_cls: type, io: IoStyle) -> PlatformPin:
    """A one-pin platform input (UART RX) in the board's I/O standard."""
    return _styled_pin(r, key, platform_cls, io, ("i", "io"), "input")


def _styled_pin(r: _Reader, key: str, platform_cls: type, io: IoStyle, dirs: tuple[str, ...],
                what: str) -> PlatformPin:
    pin = _single_pin(r, key, platform_cls, dirs, what)
    std = platform_iostandard(platform_cls, pin)
    if std is not None and std != io.standard.value:
        attr = family_of(platform_cls).io_type_key
        raise r.fail(key, f'= {pin} is {attr} "{std}" in {platform_cls.__name__}, not '
                          f'io.standard "{io.standard.value}"')
    return pin


def platform_iostandard(platform_cls: type, pin: PlatformPin) -> str | None:
    """The I/O standard the platform gives a resource (or subsignal), if any: its
    ``IOSTANDARD`` (Xilinx) or ``IO_TYPE`` (Lattice)."""
    res = {(x.name, x.number): x for x in platform_cls.resources}[pin.resource, pin.number]
    attrs = dict(res.attrs)
    if pin.subsignal is not None:
        attrs.update(next(s for s in res.ios if getattr(s, "name", None) == pin.subsignal).attrs)
    return attrs.get(family_of(platform_cls).io_type_key)


def _pins_of(platform_cls: type, pin: PlatformPin):
    """The ``Pins`` of a platform resource (or subsignal), or None if it is not one."""
    res = {(x.name, x.number): x for x in platform_cls.resources}[pin.resource, pin.number]
    node = res
    if pin.subsignal is not None:
        node = next(s for s in res.ios if getattr(s, "name", None) == pin.subsignal)
    ios = [x for x in node.ios if not hasattr(x, "ios")]
    return ios[0] if len(ios) == 1 and isinstance(ios[0], Pins) else None


_TOP_KEYS = ("description", "platform", "part", "clock", "reset", "io", "adc", "dac", "uart",
             "leds", "timing", "analog")
#: Largest ``[timing] trace_delay_ns`` accepted (a 1 m cable is about 5 ns).
MAX_TRACE_DELAY_NS = 10.0


def _parse(path: Path) -> Board:
    data = read_toml(path, f"board file {path.name!r}")
    r = _Reader(data, "", f"{path.name}: ")
    r.only(_TOP_KEYS)
    description = r.text("description")
    spec, platform_cls = _platform(r)
    part = _part(r, platform_cls)
    clock, clock_hz = _clock(r, platform_cls)
    rt = r.sub("reset", ("resource",))
    _default_pin(rt, platform_cls)
    reset = _single_pin(rt, "resource", platform_cls, ("i",), "input")
    io = _io(r, part.family)
    used: dict = {}
    adc = _wiring(r, "adc", ADC_SIGNALS, platform_cls, used)
    dac = _wiring(r, "dac", DAC_SIGNALS, platform_cls, used)
    ut = r.sub("uart", ("tx", "rx"))
    uart_tx = _output_pin(ut, "tx", platform_cls, io)
    uart_rx = _input_pin(ut, "rx", platform_cls, io) if ut.has("rx") else None
    leds = r.sub("leds", ("led_sat", "led_run"))
    led_sat = _output_pin(leds, "led_sat", platform_cls, io)
    led_run = _output_pin(leds, "led_run", platform_cls, io)
    if led_sat == led_run:
        raise leds.fail("led_run", f"= {led_run} is the same LED as leds.led_sat")
    tt = r.sub("timing", ("trace_delay_ns",))
    trace = tt.get("trace_delay_ns")
    if isinstance(trace, bool) or not isinstance(trace, (int, float)) \
            or not 0 <= trace <= MAX_TRACE_DELAY_NS:
        raise tt.error("trace_delay_ns", f"a number of ns from 0 to {MAX_TRACE_DELAY_NS:g}",
                       trace)
    at = r.sub("analog", ("adc_reference", "dac_reference", "coil_driver"))
    analog = Analog(at.text("adc_reference"), at.text("dac_reference"),
                    at.text("coil_driver"))
    return Board(path.stem, path, description, spec, part, clock, clock_hz, reset, io, adc, dac,
                 uart_tx, led_sat, led_run, float(trace), analog, uart_rx)


def load_board(name_or_path: str | Path) -> Board:
    """A board by name (``"arty_a7_35"``) or by the path of its ``.toml`` file.

    Raises
    ------
    ConfigError
        If the board is unknown (the message lists the available ones) or its
        file is invalid (the message names the file and the key).
    """
    text = str(name_or_path)
    if text.endswith(".toml"):
        path = Path(text)
        if not path.is_file():
            raise ConfigError(f"board file {text!r} does not exist")
    else:
        path = boards_dir() / f"{text}.toml"
        if not text.replace("_", "").isalnum() or not path.is_file():
            raise ConfigError(f"unknown board {text!r} (available: "
                              f"{', '.join(available_boards())}; or give a path to a "
                              f".toml board file)")
    return _parse(path)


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
