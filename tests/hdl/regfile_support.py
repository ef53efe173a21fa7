"""A plain register file on the register port: the slave the bus front ends are tested against.

Registers (byte addresses): 0x000 and 0x004 read-write, 0x008 read-only
(0x1234_5678); anything else is out of range. ``ack`` one cycle after the
request, as the coefficient bank answers. It records every access it saw.
"""

from amaranth.hdl import Module, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In

from fbagen.hdl.protocol import Result
from fbagen.hdl.regbus import RegisterSignature

RO_VALUE = 0x1234_5678


class RegFile(wiring.Component):
    reg: In(RegisterSignature())

    def elaborate(self, platform):
        m = Module()
        r0, r1 = Signal(32, name="r0"), Signal(32, name="r1")
        p = self.reg
        m.d.sync += p.ack.eq(p.we | p.re)
        with m.If(p.we):
            with m.Switch(p.addr):
                with m.Case(0x000):
                    m.d.sync += [r0.eq(p.wdata), p.result.eq(Result.OK)]
                with m.Case(0x004):
                    m.d.sync += [r1.eq(p.wdata), p.result.eq(Result.OK)]
                with m.Case(0x008):
                    m.d.sync += p.result.eq(Result.READ_ONLY)
                with m.Default():
                    m.d.sync += p.result.eq(Result.RANGE)
        with m.If(p.re):
            m.d.sync += p.result.eq(Result.OK)
            with m.Switch(p.addr):
                with m.Case(0x000):
                    m.d.sync += p.rdata.eq(r0)
                with m.Case(0x004):
                    m.d.sync += p.rdata.eq(r1)
                with m.Case(0x008):
                    m.d.sync += p.rdata.eq(RO_VALUE)
                with m.Default():
                    m.d.sync += [p.rdata.eq(0), p.result.eq(Result.RANGE)]
        return m


def watch(ctx, port, log):
    """Append ``(we, re, addr, wdata)`` to ``log`` for a request in this cycle."""
    we, re = ctx.get(port.we), ctx.get(port.re)
    if we or re:
        log.append((we, re, ctx.get(port.addr), ctx.get(port.wdata) if we else 0))
