"""The board's system clock: the oscillator itself, or an MMCME2 / EHXPLLL that makes it.

The verified top runs at ``hdl.clock_hz``. When that is the board oscillator,
the board wrapper uses Amaranth's own clock domain (IBUF, a BUFGCTRL gated by
STARTUPE2 EOS). Otherwise :func:`mmcm_for` finds integer MMCME2 settings,
``f_out = f_in * M / (D * O)``, within the 7-series limits of the slowest
speed grade fbagen targets (Artix-7 -1 and -1L, DS181 "MMCM Switching
Characteristics"), and :class:`MmcmClockDomain` builds the ``sync`` domain
from it: IBUF, MMCME2_BASE with its feedback through a BUFG (the insertion
delay compensated), the output through a BUFGCTRL gated by EOS, and the reset
held until the MMCM locks.

On an ECP5 board :func:`~fbagen.board_clock.pll_for` finds the EHXPLLL
dividers and :class:`Ecp5PllClockDomain` builds the domain: the oscillator
straight into CLKI (Amaranth's input buffer), CLKOP fed back to CLKFB (the
output's phase is the input's), CLKOP on the global clock network (nextpnr
promotes it), and the reset held until LOCK.
"""

from __future__ import annotations

from amaranth.hdl import C, ClockDomain, ClockSignal, Elaboratable, Instance, Module, Signal
from amaranth.lib import io
from amaranth.lib.cdc import ResetSynchronizer

from ..board_clock import MmcmParams, PllParams

__all__ = ["MmcmClockDomain", "MMCM_CELL", "Ecp5PllClockDomain", "Ecp5ClockDomain",
           "PLL_CELL"]

#: Hierarchical name of the MMCM in the board wrapper (Amaranth names the domain's
#: module ``cd_sync``); the XDC names its output clock through it.
MMCM_CELL = "cd_sync/mmcm"
#: Hierarchical name of the EHXPLLL in the board wrapper.
PLL_CELL = "cd_sync/pll"


class MmcmClockDomain(Elaboratable):
    """The ``sync`` domain at ``params.f_out_hz`` from the platform's default clock.

    ``rst`` of the domain is the platform's reset button or a not-locked MMCM,
    through a reset synchroniser (asynchronous assertion, synchronous release).
    """

    def __init__(self, *, params: MmcmParams):
        self.params = params

    def elaborate(self, platform) -> Module:
        m = Module()
        p = self.params
        clk_io = platform.request(platform.default_clk, dir="-")
        m.submodules.clk_buf = clk_buf = io.Buffer("i", clk_io)
        feedback, fb_buf = Signal(name="mmcm_clkfbout"), Signal(name="mmcm_clkfbin")
        clk_out, locked = Signal(name="mmcm_clkout0"), Signal(name="mmcm_locked")
        m.submodules.mmcm = Instance(
            "MMCME2_BASE",
            p_BANDWIDTH="OPTIMIZED", p_STARTUP_WAIT="FALSE",
            p_CLKIN1_PERIOD=round(1e9 / p.f_in_hz, 3), p_REF_JITTER1=0.010,
            p_DIVCLK_DIVIDE=p.divclk, p_CLKFBOUT_MULT_F=float(p.mult),
            p_CLKFBOUT_PHASE=0.0, p_CLKOUT0_DIVIDE_F=float(p.outdiv),
            p_CLKOUT0_PHASE=0.0, p_CLKOUT0_DUTY_CYCLE=0.5,
            i_CLKIN1=clk_buf.i, i_CLKFBIN=fb_buf, o_CLKFBOUT=feedback,
            o_CLKOUT0=clk_out, o_LOCKED=locked, i_RST=C(0, 1), i_PWRDWN=C(0, 1))
        m.submodules.fb_bufg = Instance("BUFG", i_I=feedback, o_O=fb_buf)
        ready = Signal(name="startup_eos")
        m.submodules.startup = Instance("STARTUPE2", o_EOS=ready)
        m.domains.sync = ClockDomain("sync")
        # As Amaranth's own domain: a BUFGCTRL used as BUFGCE, enabled at the end of
        # configuration (GWE release; Xilinx AR 44174).
        m.submodules.bufg = Instance(
            "BUFGCTRL", p_SIM_DEVICE="7SERIES",
            i_I0=clk_out, i_S0=C(1, 1), i_CE0=ready, i_IGNORE0=C(0, 1),
            i_I1=C(1, 1), i_S1=C(0, 1), i_CE1=C(0, 1), i_IGNORE1=C(1, 1),
            o_O=ClockSignal("sync"))
        _reset(m, platform, locked)
        return m


def _reset(m: Module, platform, locked) -> None:
    """``rst`` of ``sync``: the reset button or a not-locked PLL, through a synchroniser."""
    rst = ~locked
    if platform.default_rst is not None:
        rst_io = platform.request(platform.default_rst, dir="-")
        m.submodules.rst_buf = rst_buf = io.Buffer("i", rst_io)
        rst = rst | rst_buf.i
    m.submodules.reset_sync = ResetSynchronizer(rst, domain="sync")


class Ecp5PllClockDomain(Elaboratable):
    """The ``sync`` domain at ``params.f_out_hz`` from an ECP5 board's default clock.

    An EHXPLLL with its feedback from CLKOP (``FEEDBK_PATH = "CLKOP"``), the
    settings and loop-filter attributes Project Trellis's ``ecppll`` writes
    (CLKOP_CPHASE is Lattice's zero-phase value, ``CLKOP_DIV - 1``: with CLKOP as
    the feedback the loop cancels it either way). ``rst`` of the domain is the
    platform's reset button or a not-locked PLL, through a reset synchroniser
    (asynchronous assertion, synchronous release).
    """

    def __init__(self, *, params: PllParams):
        if not isinstance(params, PllParams):
            raise TypeError(f"params must be a PllParams, not {params!r}")
        params.check()
        self.params = params

    def elaborate(self, platform) -> Module:
        m = Module()
        p = self.params
        clk_io = platform.request(platform.default_clk, dir="-")
        m.submodules.clk_buf = clk_buf = io.Buffer("i", clk_io)
        clk_out, locked = Signal(name="pll_clkop"), Signal(name="pll_lock")
        m.submodules.pll = Instance(
            "EHXPLLL",
            a_FREQUENCY_PIN_CLKI=f"{p.f_in_hz / 1e6:g}",
            a_FREQUENCY_PIN_CLKOP=f"{p.f_out_hz / 1e6:g}",
            a_ICP_CURRENT="12", a_LPF_RESISTOR="8", a_MFG_ENABLE_FILTEROPAMP="1",
            a_MFG_GMCREF_SEL="2",
            p_PLLRST_ENA="DISABLED", p_INTFB_WAKE="DISABLED", p_STDBY_ENABLE="DISABLED",
            p_DPHASE_SOURCE="DISABLED", p_OUTDIVIDER_MUXA="DIVA",
            p_CLKI_DIV=p.clki_div, p_CLKFB_DIV=p.clkfb_div, p_CLKOP_DIV=p.clkop_div,
            p_CLKOP_ENABLE="ENABLED", p_CLKOP_CPHASE=p.clkop_div - 1, p_CLKOP_FPHASE=0,
            p_FEEDBK_PATH="CLKOP",
            i_RST=C(0, 1), i_STDBY=C(0, 1), i_CLKI=clk_buf.i, i_CLKFB=clk_out,
            i_PHASESEL0=C(0, 1), i_PHASESEL1=C(0, 1), i_PHASEDIR=C(1, 1),
            i_PHASESTEP=C(1, 1), i_PHASELOADREG=C(1, 1), i_PLLWAKESYNC=C(0, 1),
            i_ENCLKOP=C(0, 1), o_CLKOP=clk_out, o_LOCK=locked)
        m.domains.sync = ClockDomain("sync")
        m.d.comb += ClockSignal("sync").eq(clk_out)
        _reset(m, platform, locked)
        return m


class Ecp5ClockDomain(Elaboratable):
    """The ``sync`` domain at the oscillator of an ECP5 board (no PLL), with a reset.

    Amaranth's own Lattice domain is reset-less (its reset is the GSR net), but
    ``fbagen_top`` takes ``rst`` as a port: here it is the reset button through a
    reset synchroniser, whose flip-flops power up asserted (PUR), so the design
    starts in reset and leaves it on a clock edge.
    """

    def elaborate(self, platform) -> Module:
        m = Module()
        clk_io = platform.request(platform.default_clk, dir="-")
        m.submodules.clk_buf = clk_buf = io.Buffer("i", clk_io)
        m.domains.sync = ClockDomain("sync")
        m.d.comb += ClockSignal("sync").eq(clk_buf.i)
        _reset(m, platform, C(1, 1))
        return m
