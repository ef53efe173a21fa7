"""Two register-port masters (the AXI4-Lite slave and the UART command channel) onto one bank.

:class:`RegisterArbiter` takes each master's request into a holding
register the cycle after its strobe, forwards one request at a time to the
bank (in turns when both wait: the one not served last goes first) and
routes the bank's ``ack``, ``result`` and ``rdata`` back to that master in
the cycle the bank answers. Each master keeps the port's contract (one
access, then wait for ``ack``); the arbiter adds two cycles to an access.
"""

from __future__ import annotations

from amaranth.hdl import Module, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from ..fixed.coefbank import ADDRESS_BITS, DATA_BITS
from .regbus import RegisterSignature

__all__ = ["RegisterArbiter"]


class RegisterArbiter(wiring.Component):
    """Masters on ``m0`` and ``m1``, the bank on ``bus``.

    Attributes
    ----------
    m0, m1 : In(RegisterSignature())
        The masters' ports (``m0`` goes first when both start in one cycle).
    bus : Out(RegisterSignature())
        To the bank.
    """

    def __init__(self):
        super().__init__({"m0": In(RegisterSignature()), "m1": In(RegisterSignature()),
                          "bus": Out(RegisterSignature())})

    def elaborate(self, platform) -> Module:
        m = Module()
        ports = (self.m0, self.m1)
        held = []
        for i in range(len(ports)):
            h = {"pending": Signal(name=f"m{i}_pending"), "we": Signal(name=f"m{i}_we"),
                 "addr": Signal(ADDRESS_BITS, name=f"m{i}_addr"),
                 "wdata": Signal(DATA_BITS, name=f"m{i}_wdata")}
            held.append(h)
        owner = Signal(name="owner")
        last = Signal(init=1, name="last_served")
        busy = Signal(name="busy")
        bus = self.bus
        m.d.sync += [bus.we.eq(0), bus.re.eq(0)]

        def issue(i):
            h = held[i]
            m.d.sync += [bus.we.eq(h["we"]), bus.re.eq(~h["we"]), bus.addr.eq(h["addr"]),
                         bus.wdata.eq(h["wdata"]), owner.eq(i), last.eq(i), busy.eq(1)]

        with m.If(~busy):
            with m.If(held[0]["pending"] & (~held[1]["pending"] | last)):
                issue(0)
            with m.Elif(held[1]["pending"]):
                issue(1)
        with m.Elif(bus.ack):
            m.d.sync += busy.eq(0)
            with m.If(owner):
                m.d.sync += held[1]["pending"].eq(0)
            with m.Else():
                m.d.sync += held[0]["pending"].eq(0)
        for p, h in zip(ports, held):   # after the clear: a request in the ack cycle is kept
            with m.If(p.we | p.re):
                m.d.sync += [h["pending"].eq(1), h["we"].eq(p.we), h["addr"].eq(p.addr),
                             h["wdata"].eq(p.wdata)]
        for i, p in enumerate(ports):
            m.d.comb += [p.ack.eq(busy & bus.ack & (owner == i)), p.result.eq(bus.result),
                         p.rdata.eq(bus.rdata)]
        return m
