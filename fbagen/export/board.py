"""``fbagen generate CONFIG --board NAME -o DIR``: the Vivado build of one board.

The verified artifact is the plain top-level Verilog module ``fbagen_top``
(:mod:`fbagen.hdl.top`). The board build wraps it without changing it:
:class:`BoardWrapper` requests the board's pins from the amaranth-boards
platform and instantiates ``fbagen_top`` as a black box, and the platform
reads ``fbagen_top.v`` (``platform.add_file``), so the file Vivado compiles is
byte for byte the one that was simulated. The clock comes in through the
platform's default domain (IBUF, a BUFGCTRL gated by STARTUPE2 EOS), and the
board's reset button through the platform's reset synchroniser (asynchronous
assertion, synchronous release) into ``rst``. ``tlm_tdata``/``tlm_tvalid``
stay unconnected on a board (Vivado trims the logic behind them): they are for
integrating the core into a larger design (``vivado_core.tcl``).

Amaranth renders the Vivado batch flow (TCL: ``create_project``, then in that
project synth, opt, place, route with the batch commands, no ``launch_runs``;
the utilisation and timing reports, bitstream), the XDC and the build
scripts. fbagen adds, before ``write_bitstream``, a post-route utilisation
report and a timing gate: the build stops with an error (and writes no
bitstream) if the worst setup or hold slack is negative.

The files of ``DIR`` (:func:`board_files`): ``fbagen_top.v``, the platform's
``fbagen_board.{v,tcl,xdc}``, ``build_fbagen_board.{sh,bat,json}``,
``program_fbagen_board.tcl`` (JTAG), ``vivado_core.tcl`` (adds ``fbagen_top`` to an
existing Vivado project) and ``README.md`` (not Amaranth's placeholder
``fbagen_board.debug.v``). The XDC adds the SPI pin constraints of
:mod:`fbagen.export.io_timing`; a ``hdl.clock_hz`` other than the oscillator gets
an MMCM (:mod:`fbagen.export.clocking`). They are returned as ``{name: text}``;
:func:`fbagen.export.top.generate_board` adds the pipeline's Verilog and JSON.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from amaranth.build import Attrs, Pins, Resource, Subsignal
from amaranth.hdl import ClockSignal, Const, Elaboratable, Instance, Module, ResetSignal
from amaranth.lib import io
from amaranth.vendor import XilinxPlatform

from .. import __version__
from ..board_clock import MmcmParams
from ..boards import (ADC_SIGNALS, DAC_SIGNALS, INPUT_SIGNALS, Board, Family, PlatformPin,
                      board_mmcm, board_pll, check_clock)
from ..config import HdlConfig
from ..errors import FbagenError
from ..hdl.parts import AD4003, AdcTiming
from ..resources import render
from .atomic import MANIFEST
from .clocking import MMCM_CELL, MmcmClockDomain
from .ecp5_build import FbagenLatticeChecks, report_name
from .io_timing import SpiIoTiming, io_constraints, spi_io_timing

__all__ = ["DESIGN_NAME", "TOP_PORTS", "PinRow", "BoardWrapper", "board_platform",
           "pin_table", "board_plan", "core_tcl", "board_files",
           "timing_gate_tcl", "program_tcl", "PROGRAM_SCRIPT", "SYS_CLOCK", "DROPPED"]

#: The name of the platform design (``fbagen_board.tcl``, ``fbagen_board.bit``, ...).
DESIGN_NAME = "fbagen_board"
#: Ports of ``fbagen_top`` (the contract of :class:`fbagen.hdl.top.Top`): name -> direction.
TOP_PORTS: dict[str, str] = {
    "clk": "input", "rst": "input",
    "adc_cnv": "output", "adc_sck": "output", "adc_sdo": "input",
    "dac_sync_n": "output", "dac_sclk": "output", "dac_sdin": "output",
    "dac_ldac_n": "output", "dac_clr_n": "output", "dac_reset_n": "output",
    "uart_tx": "output", "tlm_tdata": "output", "tlm_tvalid": "output",
    "led_sat": "output", "led_run": "output",
}
#: The extra ports of a runtime-coefficient ``fbagen_top`` (:class:`fbagen.hdl.top.Top`): the
#: UART command channel and the AXI4-Lite slave (:mod:`fbagen.hdl.axi_lite`).
RUNTIME_PORTS: dict[str, str] = {
    "uart_rx": "input",
    **{f"s_axi_{n}": "input" for n in ("awaddr", "awprot", "awvalid", "wdata", "wstrb",
                                       "wvalid", "bready", "araddr", "arprot", "arvalid",
                                       "rready")},
    **{f"s_axi_{n}": "output" for n in ("awready", "wready", "bresp", "bvalid", "arready",
                                        "rdata", "rresp", "rvalid")},
}
#: The AXI4-Lite inputs a board ties off (no bus master on a bare board; the slave idles).
AXI_TIED = tuple(p for p, d in RUNTIME_PORTS.items() if p.startswith("s_axi_") and d == "input")
#: The programming script (``vivado -mode batch -source program_fbagen_board.tcl``).
PROGRAM_SCRIPT = f"program_{DESIGN_NAME}.tcl"
#: The name the XDC gives the MMCM's output clock (when there is an MMCM).
SYS_CLOCK = "fbagen_sys"
#: Files of Amaranth's plan fbagen does not ship: the debug Verilog is a placeholder
#: (Amaranth's Xilinx platform renders it for simulation of the wrapper; nothing reads it).
DROPPED = (f"{DESIGN_NAME}.debug.v",)
#: Ports left unconnected on a board (for integration into a larger design).
UNCONNECTED = ("tlm_tdata", "tlm_tvalid")
#: The command channel's input resource (a runtime-coefficient top).
UART_RX = "fbagen_uart_rx"
#: Widths of the tied AXI4-Lite inputs wider than one bit.
_AXI_WIDTHS = {"s_axi_awaddr": 12, "s_axi_awprot": 3, "s_axi_wdata": 32, "s_axi_wstrb": 4,
               "s_axi_araddr": 12, "s_axi_arprot": 3}
#: The one-pin platform outputs: top port -> (Board attribute, resource name).
_PLATFORM_OUTPUTS = {"uart_tx": ("uart_tx", "fbagen_uart_tx"),
                     "led_sat": ("led_sat", "fbagen_led_sat"),
                     "led_run": ("led_run", "fbagen_led_run")}


@dataclass(frozen=True)
class PinRow:
    """One board pin of ``fbagen_top``: where it goes, and its XDC port."""

    port: str              # fbagen_top port
    direction: str         # "in" / "out"
    location: str          # "JB (pmod#1) pin 4", "uart#0.tx", ...
    fpga_pin: str          # the package ball, from amaranth-boards
    xdc_port: str          # top-level port name in fbagen_board.xdc
    iostandard: str


# -- the platform ---------------------------------------------------------------------------

def timing_gate_tcl(name: str = DESIGN_NAME) -> str:
    """TCL run before ``write_bitstream``: a post-route utilisation report, one line
    ``fbagen timing: WNS … ns, TNS … ns, WHS … ns (met)`` in the log, then stop on
    negative worst setup or hold slack (no bitstream of a design that misses timing)."""
    return "\n".join([
        "# fbagen: post-route utilisation, and no bitstream unless timing is met",
        f"report_utilization -file {name}_utilization_route.rpt",
        "set fbagen_wns [get_property SLACK [get_timing_paths -delay_type max -max_paths 1]]",
        "set fbagen_whs [get_property SLACK [get_timing_paths -delay_type min -max_paths 1]]",
        'if {![string is double -strict $fbagen_wns] || ![string is double -strict $fbagen_whs]'
        ' || [string match -nocase *inf* "$fbagen_wns $fbagen_whs"]} {',
        '    error "fbagen: no constrained timing path (WNS = \'$fbagen_wns\', WHS = '
        '\'$fbagen_whs\'): is the clock constrained?"',
        "}",
        "set fbagen_tns 0.0",
        "foreach fbagen_p [get_timing_paths -delay_type max -max_paths 100000 -nworst 1"
        " -slack_lesser_than 0] {",
        "    set fbagen_s [get_property SLACK $fbagen_p]",
        "    if {$fbagen_s < 0} { set fbagen_tns [expr {$fbagen_tns + $fbagen_s}] }",
        "}",
        'puts [format "fbagen timing: WNS %.3f ns, TNS %.3f ns, WHS %.3f ns (%s)" $fbagen_wns'
        ' $fbagen_tns $fbagen_whs [expr {$fbagen_wns < 0 || $fbagen_whs < 0 ? "not met" : "met"}]]',
        "if {$fbagen_wns < 0 || $fbagen_whs < 0} {",
        f'    error "fbagen: timing not met (WNS $fbagen_wns ns, WHS $fbagen_whs ns); see '
        f'{name}_timing.rpt"',
        "}",
    ])


class _FbagenChecks(XilinxPlatform):
    """Prepends :func:`timing_gate_tcl` to the board's own ``script_before_bitstream``.

    Mixed in just above :class:`XilinxPlatform`, it sees the overrides a board
    class sets in its own ``toolchain_prepare`` (the Arty's and the Nexys's set
    ``script_before_bitstream``; passing it as a keyword would clash).
    """

    #: Set by :func:`board_platform`: the MMCM of the ``sync`` domain (None: the oscillator).
    fbagen_mmcm: MmcmParams | None = None
    #: Set by :func:`board_platform`: fbagen's XDC lines (``add_constraints``).
    fbagen_xdc: str = ""
    #: Set by :func:`board_platform`: the numbers of those lines.
    fbagen_timing: SpiIoTiming | None = None

    def toolchain_prepare(self, fragment, name, **kwargs):
        theirs = kwargs.get("script_before_bitstream")
        ours = timing_gate_tcl(name)
        kwargs["script_before_bitstream"] = ours if theirs is None else f"{ours}\n{theirs}"
        theirs = kwargs.get("add_constraints")
        if self.fbagen_xdc:
            kwargs["add_constraints"] = (self.fbagen_xdc if theirs is None
                                         else f"{theirs.strip()}\n{self.fbagen_xdc}")
        return super().toolchain_prepare(fragment, name, **kwargs)

    def create_missing_domain(self, name):
        if name == "sync" and self.fbagen_mmcm is not None:
            return MmcmClockDomain(params=self.fbagen_mmcm)
        return super().create_missing_domain(name)


def _io_type(board: Board, attrs: dict) -> str:
    """The I/O standard in a platform resource's attributes, else the board's."""
    return attrs.get(board.family.io_type_key, board.io.standard.value)


def _fpga_pin(platform, pin: PlatformPin) -> tuple[Pins, dict]:
    """The Pins and merged Attrs of a one-pin platform resource (or subsignal)."""
    res = platform.lookup(pin.resource, pin.number)
    attrs = dict(res.attrs)
    node = res
    if pin.subsignal is not None:
        node = next(s for s in res.ios if getattr(s, "name", None) == pin.subsignal)
        attrs.update(node.attrs)
    pins = next(x for x in node.ios if isinstance(x, Pins))
    return pins, attrs


def _resources(board: Board, platform) -> list[Resource]:
    """The converter, UART and LED resources fbagen adds to the platform."""
    io, fam = board.io, board.family
    out_attrs = Attrs(DRIVE=str(io.drive_ma), **{fam.slew_key: io.slew.value})

    def converter(name: str, wiring, signals) -> Resource:
        subs = []
        for sig in signals:
            d = "i" if sig in INPUT_SIGNALS else "o"
            extra = [] if d == "i" else [out_attrs]
            subs.append(Subsignal(sig, Pins(str(wiring.pin(sig)), dir=d,
                                            conn=wiring.connector), *extra))
        return Resource(name, 0, *subs, Attrs(**{fam.io_type_key: io.standard.value}))

    res = [converter("fbagen_adc", board.adc, ADC_SIGNALS),
           converter("fbagen_dac", board.dac, DAC_SIGNALS)]
    for attr, name in _PLATFORM_OUTPUTS.values():
        pins, attrs = _fpga_pin(platform, getattr(board, attr))
        ball = pins.map_names(platform._conn_pins, name)[0]
        res.append(Resource(name, 0, Pins(ball, dir="o", invert=pins.invert),
                            Attrs(**{fam.io_type_key: _io_type(board, attrs)}), out_attrs))
    return res


def _adc_timing(clock_hz: float, adc: AdcTiming | None) -> AdcTiming:
    """The ADC reader's cycle timing: as given, or that of :class:`HdlConfig`'s SCK."""
    return adc or AdcTiming.for_clock(AD4003(), clock_hz, HdlConfig().adc_sck_hz)


def sys_clock(board: Board, mmcm: MmcmParams | None) -> tuple[str, str, str]:
    """``(XDC lines that name it, TCL expression, description)`` of the system clock."""
    if mmcm is None:
        name = f"{board.clock.resource}_0__io"
        return "", f"[get_clocks {name}]", (f"{name} (the {board.clock_hz / 1e6:g} MHz "
                                             f"oscillator, {board.clock})")
    head = "\n".join([
        f"# fbagen: the system clock, {mmcm.f_out_hz / 1e6:g} MHz = "
        f"{mmcm.f_in_hz / 1e6:g} MHz x {mmcm.mult} / ({mmcm.divclk} x {mmcm.outdiv}) "
        f"(MMCME2 VCO {mmcm.vco_hz / 1e6:g} MHz);",
        "# Vivado derives it from the oscillator's create_clock; this names it.",
        f"create_generated_clock -name {SYS_CLOCK} [get_pins {MMCM_CELL}/CLKOUT0]",
    ])
    return head, f"[get_clocks {SYS_CLOCK}]", (f"{SYS_CLOCK} (MMCME2 output, "
                                               f"{mmcm.f_out_hz / 1e6:g} MHz)")


def board_platform(board: Board, clock_hz: float | None = None, *,
                   adc_timing: AdcTiming | None = None, runtime: bool = False):
    """The board's platform with fbagen's resources added, its default clock and reset set.

    The platform class gets :class:`_FbagenChecks` mixed in (the timing gate, the
    MMCM when ``clock_hz`` is not the board oscillator, the SPI pin constraints of
    :mod:`fbagen.export.io_timing` for ``adc_timing``, by default that of
    :class:`HdlConfig`'s SCK).

    An ECP5 board gets :class:`~fbagen.export.ecp5_build.FbagenLatticeChecks` instead
    (the EHXPLLL, nextpnr's report and seed; no pin timing: nextpnr checks none).

    Raises
    ------
    DesignError
        If no MMCME2 (EHXPLLL) makes ``clock_hz``, or the SDO read cannot fit.
    """
    clock_hz = board.clock_hz if clock_hz is None else clock_hz
    check_clock(board, clock_hz)
    adc = _adc_timing(clock_hz, adc_timing)
    timing = spi_io_timing(board, clock_hz, adc)
    base = board.platform_class()
    ecp5 = board.family is Family.LATTICE_ECP5
    mixin = FbagenLatticeChecks if ecp5 else _FbagenChecks
    cls = type(f"Fbagen{base.__name__}", (base, mixin), {})
    platform = cls(toolchain=board.family.toolchain)
    platform.fbagen_mmcm = board_mmcm(board, clock_hz)
    platform.fbagen_pll = board_pll(board, clock_hz)
    platform.fbagen_timing = timing
    if not ecp5:
        head, clock, note = sys_clock(board, platform.fbagen_mmcm)
        platform.fbagen_xdc = "\n".join(x for x in (head, io_constraints(board, timing, clock,
                                                                         adc, note)) if x)
    platform.default_clk = board.clock.resource
    platform.default_rst = board.reset.resource
    platform.add_resources(_resources(board, platform))
    if runtime:
        platform.add_resources([_uart_rx(board, platform)])
    if runtime and not ecp5:
        # The command line is asynchronous: uart_rx goes through a two-flop synchroniser.
        platform.fbagen_xdc += (f"\n# fbagen: {UART_RX} is asynchronous (a two-flop "
                                f"synchroniser in the command channel)\n"
                                f"set_false_path -from [get_ports {UART_RX}_0__io]")
    return platform


def _uart_rx(board: Board, platform) -> Resource:
    """The command channel's input pin, as its own one-pin resource."""
    pins, attrs = _fpga_pin(platform, board.uart_rx)
    ball = pins.map_names(platform._conn_pins, UART_RX)[0]
    return Resource(UART_RX, 0, Pins(ball, dir="i", invert=pins.invert),
                    Attrs(**{board.family.io_type_key: _io_type(board, attrs)}))


def pin_table(board: Board, platform=None, runtime: bool = False) -> tuple[PinRow, ...]:
    """Every board pin of ``fbagen_top``, in port order, with its FPGA ball (``uart_rx``
    too for a runtime-coefficient top)."""
    platform = platform or board_platform(board, runtime=runtime)
    std = board.io.standard.value
    rows = []
    for prefix, wiring, signals in (("adc", board.adc, ADC_SIGNALS),
                                    ("dac", board.dac, DAC_SIGNALS)):
        name, num = wiring.connector
        for sig in signals:
            ball = platform._conn_pins[f"{name}_{num}:{wiring.pin(sig)}"]
            rows.append(PinRow(f"{prefix}_{sig}", "in" if sig in INPUT_SIGNALS else "out",
                               f"{wiring.name} pin {wiring.pin(sig)}", ball,
                               f"fbagen_{prefix}_0__{sig}__io", std))
    for port, (attr, res) in _PLATFORM_OUTPUTS.items():
        pins, attrs = _fpga_pin(platform, getattr(board, attr))
        ball = pins.map_names(platform._conn_pins, res)[0]
        rows.append(PinRow(port, "out", str(getattr(board, attr)), ball, f"{res}_0__io",
                           _io_type(board, attrs)))
    for port, pin in (("clk", board.clock), ("rst", board.reset)):
        pins, attrs = _fpga_pin(platform, pin)
        ball = pins.map_names(platform._conn_pins, pin.resource)[0]
        rows.append(PinRow(port, "in", str(pin), ball, f"{pin.resource}_0__io",
                           _io_type(board, attrs)))
    if runtime:
        pins, attrs = _fpga_pin(platform, board.uart_rx)
        ball = pins.map_names(platform._conn_pins, UART_RX)[0]
        rows.append(PinRow("uart_rx", "in", str(board.uart_rx), ball, f"{UART_RX}_0__io",
                           _io_type(board, attrs)))
    order = [*TOP_PORTS, *RUNTIME_PORTS]
    return tuple(sorted(rows, key=lambda r: order.index(r.port)))


# -- the wrapper ----------------------------------------------------------------------------

class BoardWrapper(Elaboratable):
    """The board's pins around an ``Instance`` of the unchanged ``top_module``.

    Parameters
    ----------
    top_module : str
        The Verilog module to instantiate (its file is added to the platform
        by :func:`board_plan`).
    runtime : bool
        A runtime-coefficient top: ``uart_rx`` from the board's ``[uart] rx`` pin,
        and the AXI4-Lite inputs tied to 0 (:data:`AXI_TIED`; its outputs open).
    """

    def __init__(self, *, top_module: str = "fbagen_top", runtime: bool = False):
        self.top_module = top_module
        self.runtime = runtime

    def elaborate(self, platform) -> Module:
        m = Module()

        def buffer(name: str, port, direction: str):
            m.submodules[name] = buf = io.Buffer(direction, port)
            return buf.i if direction == "i" else buf.o

        adc = platform.request("fbagen_adc", 0, dir="-")
        dac = platform.request("fbagen_dac", 0, dir="-")
        ports = {"i_clk": ClockSignal("sync"), "i_rst": ResetSignal("sync")}
        for prefix, res, signals in (("adc", adc, ADC_SIGNALS), ("dac", dac, DAC_SIGNALS)):
            for sig in signals:
                d = "i" if sig in INPUT_SIGNALS else "o"
                ports[f"{d}_{prefix}_{sig}"] = buffer(f"{prefix}_{sig}", getattr(res, sig), d)
        for port, (_, res) in _PLATFORM_OUTPUTS.items():
            ports[f"o_{port}"] = buffer(port, platform.request(res, 0, dir="-"), "o")
        if self.runtime:
            ports["i_uart_rx"] = buffer("uart_rx", platform.request(UART_RX, 0, dir="-"), "i")
            ports.update({f"i_{p}": Const(0, _AXI_WIDTHS.get(p, 1)) for p in AXI_TIED})
        m.submodules.top = Instance(self.top_module, **ports)
        return m


def _check_ports(top_verilog: str, top_module: str) -> bool:
    """``top_module`` is in the text and has exactly the ports of :data:`TOP_PORTS` (and,
    for a runtime-coefficient top, of :data:`RUNTIME_PORTS`); True for a runtime top."""
    head = re.search(rf"^\s*module\s+{re.escape(top_module)}\s*\(([^)]*)\)\s*;", top_verilog,
                     re.M)
    if head is None:
        raise FbagenError(f"{top_module}.v: no module {top_module} in the Verilog")
    ports = {p.strip() for p in head.group(1).split(",") if p.strip()}
    runtime = "uart_rx" in ports
    want = {**TOP_PORTS, **RUNTIME_PORTS} if runtime else TOP_PORTS
    missing = sorted(set(want) - ports)
    extra = sorted(ports - set(want))
    if missing or extra:
        raise FbagenError(f"{top_module}.v: module {top_module} must have the ports "
                          f"{', '.join(want)}; missing: {', '.join(missing) or 'none'}, "
                          f"unexpected: {', '.join(extra) or 'none'}")
    return runtime


def board_plan(board: Board, top_verilog: str, top_module: str = "fbagen_top", *,
               clock_hz: float | None = None, adc_timing: AdcTiming | None = None):
    """Amaranth's Vivado build plan (``do_build=False``) of ``top_module`` on ``board``
    (arguments as :func:`board_platform`)."""
    runtime = _check_ports(top_verilog, top_module)
    if runtime and board.uart_rx is None:
        raise FbagenError(f"board {board.name!r} has no [uart] rx pin: a runtime-coefficient "
                          f"design needs it for the command channel (add rx = [resource, "
                          f"number, subsignal] to {board.path.name})")
    platform = board_platform(board, clock_hz, adc_timing=adc_timing, runtime=runtime)
    platform.add_file(f"{top_module}.v", top_verilog)
    return platform, platform.prepare(BoardWrapper(top_module=top_module, runtime=runtime),
                                      name=DESIGN_NAME, emit_src=False)


# -- our templates --------------------------------------------------------------------------

def _generator() -> str:
    return f"fbagen {__version__}"


def core_tcl(*, files: tuple[str, ...], top_module: str, part: str, clock_hz: float,
             axi: bool = False) -> str:
    """``vivado_core.tcl``: add ``files`` (Verilog, defining ``top_module``) to the open
    Vivado project, update the compile order, check the part and the clock constraint.

    ``axi`` (a runtime-coefficient top): also, when a block design is open, add
    ``top_module`` to it as a module reference whose ``s_axi`` AXI4-Lite interface
    is on ``clk`` (``ASSOCIATED_BUSIF``) with the active-high ``rst``."""
    for f in files:
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*\.v", f):
            raise ValueError(f"core file names must be Verilog identifiers + .v, not {f!r}")
    return render("vivado_core.tcl.j2",
        generator=_generator(), files=files, top_module=top_module, part=part,
        period_ns=f"{1e9 / clock_hz:.3f}", clock_mhz=f"{clock_hz / 1e6:g}", axi=axi)


def program_tcl(board: Board) -> str:
    """``program_fbagen_board.tcl``: load ``fbagen_board.bit`` into the board over JTAG."""
    device = board.part.device
    # The JTAG device name has no temperature grade: an xc7a35ti reads as xc7a35t.
    jtag = device[:-1] if device.endswith("ti") else device
    return render("program_board.tcl.j2",
        generator=_generator(), design=DESIGN_NAME, jtag_device=jtag, board=board)


def _wiring(board: Board, rows: tuple[PinRow, ...]) -> list[dict]:
    """The README's wiring table: converter pin, connector
    (:attr:`~fbagen.boards.ConnectorWiring.name`) and its pin, FPGA ball, direction, level."""
    names = {"cnv": "CNV", "sck": "SCK", "sdo": "SDO", "sync_n": "SYNC (active low)",
             "sclk": "SCLK", "sdin": "SDIN", "ldac_n": "LDAC (active low)",
             "clr_n": "CLR (active low)", "reset_n": "RESET (active low)"}
    by_port = {r.port: r for r in rows}
    out = []
    for prefix, part, wiring in (("adc", "AD4003", board.adc), ("dac", "AD5791", board.dac)):
        for sig, pin in wiring.pins:
            r = by_port[f"{prefix}_{sig}"]
            out.append({"part": part, "pin": names[sig], "connector": wiring.name,
                        "conn_pin": pin, "fpga_pin": r.fpga_pin,
                        "direction": "to FPGA" if r.direction == "in" else "from FPGA",
                        "level": r.iostandard})
    return out


def _readme(board: Board, rows: tuple[PinRow, ...], files: list[str], top_module: str,
            core_module: str | None, description: dict | None, testbenches: bool,
            platform=None, runtime: bool = False, built: bool = False) -> str:
    d = description or {}
    latency = d.get("latency") or {}
    mmcm, pll, timing = platform.fbagen_mmcm, platform.fbagen_pll, platform.fbagen_timing
    f_sys = (mmcm or pll).f_out_hz if (mmcm or pll) else board.clock_hz
    ecp5 = board.family is Family.LATTICE_ECP5
    return render("board_readme.md.j2",
        ecp5=ecp5, pll=pll, built=built, bitstream_note=d.get("resources_note") if ecp5 else None,
        pnr_timing=d.get("timing"), report=report_name(DESIGN_NAME),
        generator=_generator(), board=board, part=board.part.name, rows=rows,
        files=sorted(files), top_module=top_module, core_module=core_module,
        design=DESIGN_NAME, clock_mhz=f"{board.clock_hz / 1e6:g}", unconnected=UNCONNECTED,
        sys_mhz=f"{f_sys / 1e6:g}", mmcm=mmcm, timing=timing, wiring=_wiring(board, rows),
        volts={"LVCMOS33": "3.3", "LVCMOS25": "2.5", "LVCMOS18": "1.8"}[
            board.io.standard.value], program=PROGRAM_SCRIPT, sys_clock=SYS_CLOCK,
        drive_ma=board.io.drive_ma, slew=board.io.slew.value,
        latency_cycles=latency.get("cycles"), latency_ns=latency.get("ns"),
        resources=d.get("resources"), testbenches=testbenches, axi=runtime)


def board_files(board: Board, top_verilog: str, top_module: str = "fbagen_top", *,
                core_module: str | None = None, description: dict | None = None,
                also: tuple[str, ...] = (), clock_hz: float | None = None,
                adc_timing: AdcTiming | None = None,
                built: tuple[str, ...] = ()) -> dict[str, str | bytes]:
    """Every board file of the output directory (without the manifest).

    Parameters
    ----------
    board : Board
    top_verilog : str
        The Verilog of ``top_module`` (``fbagen_top``), written unchanged.
    top_module : str
    core_module : str, optional
        The controller core's module, if the caller also writes ``<core_module>.v``:
        ``vivado_core.tcl`` then adds that file (the core alone) to an existing
        project; without it, ``vivado_core.tcl`` adds ``<top_module>.v``.
    description : dict, optional
        The pipeline's JSON description; the README quotes its latency and resources.
    also : tuple of str
        Other files the caller writes into the directory (listed in the README;
        ``sim/...`` testbenches get a section on how to run them).
    clock_hz : float, optional
        ``hdl.clock_hz`` (default the board oscillator; otherwise an MMCM makes it).
    adc_timing : AdcTiming, optional
        The top's ADC cycle timing (``Top.adc.timing``), for the XDC's I/O
        constraints; by default that of :class:`HdlConfig`'s SCK.
    built : tuple of str
        An ECP5 board: the bitstream build's files the caller adds
        (:func:`fbagen.export.ecp5_build.products`; empty: not built). The README
        says which.

    An ECP5 board's files are Amaranth's Trellis plan (``fbagen_board.{il,ys,lpf}``,
    ``build_fbagen_board.{sh,bat,json}``) and the README: no Vivado TCL.

    Raises
    ------
    DesignError
        If no MMCM makes ``clock_hz``, or the SDO read cannot fit.
    FbagenError
        If ``top_verilog`` does not define ``top_module`` with the ports of
        :data:`TOP_PORTS`.
    """
    platform, plan = board_plan(board, top_verilog, top_module, clock_hz=clock_hz,
                                adc_timing=adc_timing)
    files: dict[str, str | bytes] = {k: v for k, v in plan.files.items() if k not in DROPPED}
    assert files[f"{top_module}.v"] == top_verilog
    runtime = _check_ports(top_verilog, top_module)
    if board.family is Family.XILINX_7:
        # A runtime design's buses are the top's: vivado_core.tcl adds the top, not the core.
        module = top_module if runtime else (core_module or top_module)
        f_sys = board.clock_hz if clock_hz is None else clock_hz
        files["vivado_core.tcl"] = core_tcl(files=(f"{module}.v",), top_module=module,
                                            part=board.part.name, clock_hz=f_sys, axi=runtime)
        files[PROGRAM_SCRIPT] = program_tcl(board)
    names = [*files, *built, "README.md", MANIFEST]
    if core_module is not None:
        names.append(f"{core_module}.v")
    if description is not None:
        names.append(f"{top_module}.json")
    names.extend(also)
    files["README.md"] = _readme(board, pin_table(board, platform, runtime), sorted(set(names)),
                                 top_module, core_module, description,
                                 any(n.startswith("sim/") for n in also), platform, runtime,
                                 bool(built))
    return files
