"""The register arbiter: two masters that start at once on a register file both get answers."""

from amaranth.hdl import Module
from amaranth.lib import wiring

from fbagen.cosim.bfm import simulate
from fbagen.hdl.protocol import Result
from fbagen.hdl.regarbiter import RegisterArbiter

from regfile_support import RO_VALUE, RegFile, watch


class Master:
    """Issues its accesses ``(we, addr, wdata)`` one at a time, waiting for each ack."""

    def __init__(self, port, accesses, start=0):
        self.port, self.todo, self.start = port, list(accesses), start
        self.waiting, self.answers = False, []

    def step(self, ctx, c):
        p = self.port
        if self.waiting and ctx.get(p.ack):
            self.answers.append((ctx.get(p.result), ctx.get(p.rdata)))
            self.waiting = False
        go = not self.waiting and self.todo and c >= self.start
        ctx.set(p.we, 0)
        ctx.set(p.re, 0)
        if go:
            we, addr, wdata = self.todo.pop(0)
            ctx.set(p.we if we else p.re, 1)
            ctx.set(p.addr, addr)
            ctx.set(p.wdata, wdata)
            self.waiting = True


def test_two_masters_at_once():
    arb, rf = RegisterArbiter(), RegFile()
    m = Module()
    m.submodules.arb, m.submodules.rf = arb, rf
    wiring.connect(m, arb.bus, rf.reg)
    a = Master(arb.m0, [(1, 0x0, 10), (0, 0x0, 0), (1, 0x8, 1)], start=2)
    b = Master(arb.m1, [(1, 0x4, 20), (0, 0x4, 0), (0, 0x8, 0)], start=2)
    log = []

    def per_cycle(ctx, c):
        watch(ctx, arb.bus, log)
        a.step(ctx, c)
        b.step(ctx, c)

    simulate(m, 60, per_cycle)
    assert [r for r, _ in a.answers] == [Result.OK, Result.OK, Result.READ_ONLY]
    assert a.answers[1][1] == 10
    assert [r for r, _ in b.answers] == [Result.OK] * 3
    assert [d for _, d in b.answers][1:] == [20, RO_VALUE]
    assert [entry[2] for entry in log] == [0x0, 0x4, 0x0, 0x4, 0x8, 0x8]
