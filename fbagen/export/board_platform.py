"""The board's Amaranth platform for ``fbagen_top``: its pins, clock, reset and constraints.

:func:`board_platform` adds fbagen's resources (the converters on their
connectors, the UART, the LEDs; ``uart_rx`` for a runtime-coefficient top)
to the board's amaranth-boards platform, with :class:`_FbagenChecks` mixed in
on a Xilinx board (the timing gate of :func:`timing_gate_tcl` before the
bitstream, the MMCM when ``hdl.clock_hz`` is not the oscillator, the SPI pin
constraints of :mod:`fbagen.export.io_timing`) or
:class:`~fbagen.export.ecp5_build.FbagenLatticeChecks` on an ECP5 board.
:func:`pin_table` lists every pin of ``fbagen_top`` with its FPGA ball. The
ports of ``fbagen_top`` (:data:`TOP_PORTS`, :data:`RUNTIME_PORTS`) are named here.
"""

from __future__ import annotations

from dataclasses import dataclass

from amaranth.build import Attrs, Pins, Resource, Subsignal
from amaranth.vendor import XilinxPlatform

from ..board_clock import MmcmParams
from ..boards import (ADC_SIGNALS, DAC_SIGNALS, INPUT_SIGNALS, Board, Family, PlatformPin,
                      board_mmcm, board_pll, check_clock)
from ..config import HdlConfig
from ..hdl.parts import AD4003, AdcTiming
from .clocking import MMCM_CELL, MmcmClockDomain
from .ecp5_build import FbagenLatticeChecks
from .io_timing import SpiIoTiming, io_constraints, spi_io_timing

__all__ = ["DESIGN_NAME", "TOP_PORTS", "RUNTIME_PORTS", "AXI_TIED", "SYS_CLOCK", "UART_RX",
           "PinRow", "timing_gate_tcl", "sys_clock", "board_platform", "pin_table"]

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
#: The name the XDC gives the MMCM's output clock (when there is an MMCM).
SYS_CLOCK = "fbagen_sys"
#: The command channel's input resource (a runtime-coefficient top).
UART_RX = "fbagen_uart_rx"
#: Widths of the tied AXI4-Lite inputs wider than one bit.
AXI_WIDTHS = {"s_axi_awaddr": 12, "s_axi_awprot": 3, "s_axi_wdata": 32, "s_axi_wstrb": 4,
               "s_axi_araddr": 12, "s_axi_arprot": 3}
#: The one-pin platform outputs: top port -> (Board attribute, resource name).
PLATFORM_OUTPUTS = {"uart_tx": ("uart_tx", "fbagen_uart_tx"),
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
    for attr, name in PLATFORM_OUTPUTS.values():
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
    for port, (attr, res) in PLATFORM_OUTPUTS.items():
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
