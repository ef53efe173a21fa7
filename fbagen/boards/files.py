"""Board files: finding them, and validating one into a :class:`~fbagen.boards.model.Board`.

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
from pathlib import Path

from amaranth.build import Pins
from amaranth.vendor import LatticePlatform, XilinxPlatform

from ..config.table import Table, printable, read_toml, show
from ..errors import ConfigError
from ..resources import data_dir
from .model import (ADC_SIGNALS, DAC_SIGNALS, Analog, Board, ConnectorWiring, Family, IoStandard,
                    IoStyle, Part, PlatformPin, Slew)

__all__ = ["boards_dir", "available_boards", "load_board", "family_of", "have_part",
           "platform_iostandard", "MAX_TRACE_DELAY_NS"]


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

