"""An AXI4-Lite slave that turns bus reads and writes into accesses of the internal register port.

:class:`AxiLiteSlave` is the master of a
:class:`~fbagen.hdl.regbus.RegisterSignature` port (the coefficient bank on
the other side). Its ports carry Xilinx's names (``s_axi_awaddr`` ...
``s_axi_rready``) so Vivado's IP packager infers the interface; it runs on
the core clock and the core's synchronous reset (there is no separate
``s_axi_aclk``/``s_axi_aresetn``).

Contract:

* Write address and write data are accepted in either order (or together);
  ``awready``/``wready`` are high while the slave has room for that channel's
  beat, i.e. from reset and from the cycle after each write response has been
  taken. Once both are in, the write goes to the register port; the response
  comes on B with ``OKAY`` (0) for :attr:`~fbagen.hdl.protocol.Result.OK`
  and ``SLVERR`` (2) for every other result (busy, out of range, read-only).
* **Partial writes are refused**: a write whose ``wstrb`` is not ``0b1111``
  never reaches the register port; it answers ``SLVERR`` and pulses
  :attr:`reject` (the bank's REJECTS counts it when the top wires ``reject``
  into the core). The registers are whole 32-bit words (a coefficient is
  written in one beat), so a byte lane write has no meaning here.
* Reads: ``arready`` is high while no read is held; the read goes to the
  register port, ``rdata`` and ``rresp`` (``OKAY``/``SLVERR``) come on R.
* One register access at a time: when a write and a read are both ready in
  the same cycle, the one that did not go last goes first (no starvation).
* ``awprot``/``arprot`` are accepted and ignored; the byte address is the low
  :data:`~fbagen.fixed.coefbank.ADDRESS_BITS` bits of ``awaddr``/``araddr``.
"""

from __future__ import annotations

import enum

from amaranth.hdl import Module, Mux, Signal, unsigned
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from ..fixed.coefbank import ADDRESS_BITS, DATA_BITS
from .protocol import Result
from .regbus import RegisterSignature

__all__ = ["Resp", "AxiLiteSlave", "FULL_STROBE"]

#: ``wstrb`` of a whole-word write (the only kind accepted).
FULL_STROBE = (1 << (DATA_BITS // 8)) - 1


class Resp(enum.IntEnum):
    """AXI response codes used here."""

    OKAY = 0
    SLVERR = 2


class AxiLiteSlave(wiring.Component):
    """AXI4-Lite slave (32-bit data, 12-bit byte addresses) on the ``sync`` domain.

    Attributes
    ----------
    s_axi_awaddr, s_axi_awprot, s_axi_awvalid : In
    s_axi_awready : Out(1)
    s_axi_wdata, s_axi_wstrb, s_axi_wvalid : In
    s_axi_wready : Out(1)
    s_axi_bresp, s_axi_bvalid : Out
    s_axi_bready : In(1)
    s_axi_araddr, s_axi_arprot, s_axi_arvalid : In
    s_axi_arready : Out(1)
    s_axi_rdata, s_axi_rresp, s_axi_rvalid : Out
    s_axi_rready : In(1)
    reg : Out(RegisterSignature())
        The register port (this slave is its master).
    reject : Out(1)
        One-cycle strobe: a partial write was refused without reaching ``reg``.
    """

    def __init__(self):
        super().__init__({
            "s_axi_awaddr": In(unsigned(ADDRESS_BITS)),
            "s_axi_awprot": In(3),
            "s_axi_awvalid": In(1),
            "s_axi_awready": Out(1),
            "s_axi_wdata": In(unsigned(DATA_BITS)),
            "s_axi_wstrb": In(DATA_BITS // 8),
            "s_axi_wvalid": In(1),
            "s_axi_wready": Out(1),
            "s_axi_bresp": Out(2),
            "s_axi_bvalid": Out(1),
            "s_axi_bready": In(1),
            "s_axi_araddr": In(unsigned(ADDRESS_BITS)),
            "s_axi_arprot": In(3),
            "s_axi_arvalid": In(1),
            "s_axi_arready": Out(1),
            "s_axi_rdata": Out(unsigned(DATA_BITS)),
            "s_axi_rresp": Out(2),
            "s_axi_rvalid": Out(1),
            "s_axi_rready": In(1),
            "reg": Out(RegisterSignature()),
            "reject": Out(1),
        })

    def elaborate(self, platform) -> Module:
        m = Module()
        aw_have = Signal(name="aw_have")
        w_have = Signal(name="w_have")
        ar_have = Signal(name="ar_have")
        awaddr = Signal(ADDRESS_BITS, name="awaddr_q")
        wdata = Signal(DATA_BITS, name="wdata_q")
        wstrb = Signal(DATA_BITS // 8, name="wstrb_q")
        araddr = Signal(ADDRESS_BITS, name="araddr_q")
        last_write = Signal(name="last_was_write")   # the arbitration between W and R
        reg = self.reg

        m.d.comb += [self.s_axi_awready.eq(~aw_have), self.s_axi_wready.eq(~w_have),
                     self.s_axi_arready.eq(~ar_have)]
        with m.If(self.s_axi_awvalid & ~aw_have):
            m.d.sync += [aw_have.eq(1), awaddr.eq(self.s_axi_awaddr)]
        with m.If(self.s_axi_wvalid & ~w_have):
            m.d.sync += [w_have.eq(1), wdata.eq(self.s_axi_wdata), wstrb.eq(self.s_axi_wstrb)]
        with m.If(self.s_axi_arvalid & ~ar_have):
            m.d.sync += [ar_have.eq(1), araddr.eq(self.s_axi_araddr)]

        m.d.sync += [reg.we.eq(0), reg.re.eq(0), self.reject.eq(0)]
        write_ready = aw_have & w_have & ~self.s_axi_bvalid
        read_ready = ar_have & ~self.s_axi_rvalid
        with m.FSM(name="axi_lite_fsm"):
            with m.State("IDLE"):
                with m.If(write_ready & (~read_ready | ~last_write)):
                    m.d.sync += last_write.eq(1)
                    with m.If(wstrb == FULL_STROBE):
                        m.d.sync += [reg.we.eq(1), reg.addr.eq(awaddr), reg.wdata.eq(wdata)]
                        m.next = "WRITE"
                    with m.Else():
                        m.d.sync += [self.reject.eq(1), self.s_axi_bvalid.eq(1),
                                     self.s_axi_bresp.eq(Resp.SLVERR)]
                with m.Elif(read_ready):
                    m.d.sync += [last_write.eq(0), reg.re.eq(1), reg.addr.eq(araddr)]
                    m.next = "READ"
            with m.State("WRITE"):
                with m.If(reg.ack):
                    m.d.sync += [self.s_axi_bvalid.eq(1),
                                 self.s_axi_bresp.eq(_resp(reg.result))]
                    m.next = "IDLE"
            with m.State("READ"):
                with m.If(reg.ack):
                    m.d.sync += [self.s_axi_rvalid.eq(1), self.s_axi_rdata.eq(reg.rdata),
                                 self.s_axi_rresp.eq(_resp(reg.result))]
                    m.next = "IDLE"

        with m.If(self.s_axi_bvalid & self.s_axi_bready):
            m.d.sync += [self.s_axi_bvalid.eq(0), aw_have.eq(0), w_have.eq(0)]
        with m.If(self.s_axi_rvalid & self.s_axi_rready):
            m.d.sync += [self.s_axi_rvalid.eq(0), ar_have.eq(0)]
        return m


def _resp(result):
    """OKAY for Result.OK, SLVERR otherwise."""
    return Mux(result == Result.OK, Resp.OKAY, Resp.SLVERR)
