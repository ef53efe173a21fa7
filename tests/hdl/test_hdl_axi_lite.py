"""The AXI4-Lite slave against a plain register file, driven by the AXI master model."""

import pytest
from amaranth.hdl import Module
from amaranth.lib import wiring

from fbagen.cosim.axi_bfm import (SLAVE_OUTPUTS, AxiLiteMaster, AxiRead, AxiWrite)
from fbagen.cosim.bfm import simulate
from fbagen.hdl.axi_lite import AxiLiteSlave, Resp

from regfile_support import RO_VALUE, RegFile, watch

OKAY, SLVERR = Resp.OKAY, Resp.SLVERR
#: The master outputs of the read channels (AR, R).
READ_CHANNEL = {"s_axi_araddr", "s_axi_arprot", "s_axi_arvalid", "s_axi_rready"}


def run(transactions, cycles=None):
    """The slave on the register file; ``(responses, accesses, rejects)``."""
    slave, rf = AxiLiteSlave(), RegFile()
    m = Module()
    m.submodules.slave, m.submodules.rf = slave, rf
    wiring.connect(m, slave.reg, rf.reg)
    master = AxiLiteMaster(transactions)
    log, rejects = [], []

    def per_cycle(ctx, c):
        watch(ctx, slave.reg, log)
        if ctx.get(slave.reject):
            rejects.append(c)
        drive = master.step(c, {n: ctx.get(getattr(slave, n)) for n in SLAVE_OUTPUTS})
        for name, value in drive.items():
            ctx.set(getattr(slave, name), value)

    simulate(m, cycles or 20 * len(transactions) + 10, per_cycle)
    assert master.idle
    return master.responses, log, rejects


def test_writes_then_reads_back():
    resp, log, rejects = run([AxiWrite(0x0, 0xDEADBEEF), AxiWrite(0x4, 7),
                              AxiRead(0x0), AxiRead(0x4), AxiRead(0x8)])
    assert [(r.write, r.addr, r.data, r.resp) for r in resp] == [
        (True, 0, 0xDEADBEEF, OKAY), (True, 4, 7, OKAY), (False, 0, 0xDEADBEEF, OKAY),
        (False, 4, 7, OKAY), (False, 8, RO_VALUE, OKAY)]
    assert log == [(1, 0, 0, 0xDEADBEEF), (1, 0, 4, 7), (0, 1, 0, 0), (0, 1, 4, 0),
                   (0, 1, 8, 0)]
    assert rejects == []


@pytest.mark.parametrize("aw_delay,w_delay", [(0, 3), (3, 0), (2, 2)])
def test_address_and_data_in_either_order(aw_delay, w_delay):
    resp, log, _ = run([AxiWrite(0x4, 0x55AA, aw_delay=aw_delay, w_delay=w_delay),
                        AxiRead(0x4)])
    assert [(r.data, r.resp) for r in resp] == [(0x55AA, OKAY), (0x55AA, OKAY)]
    assert [entry[2:] for entry in log] == [(4, 0x55AA), (4, 0)]


def test_errors_answer_slverr():
    resp, log, rejects = run([AxiWrite(0x8, 1), AxiWrite(0x40, 1), AxiRead(0x40),
                              AxiRead(0x8)])
    assert [r.resp for r in resp] == [SLVERR, SLVERR, SLVERR, OKAY]
    assert len(log) == 4 and rejects == []


@pytest.mark.parametrize("strb", [0b0111, 0b0001, 0b0000])
def test_partial_write_is_refused_and_reaches_nothing(strb):
    resp, log, rejects = run([AxiWrite(0x0, 0x11), AxiWrite(0x0, 0x22, strb=strb),
                              AxiRead(0x0)])
    assert [(r.data, r.resp) for r in resp] == [(0x11, OKAY), (0x22, SLVERR), (0x11, OKAY)]
    assert [entry[:3] for entry in log] == [(1, 0, 0), (0, 1, 0)]
    assert len(rejects) == 1


def test_concurrent_writes_and_reads_alternate():
    """Writes and reads offered at once (two masters on the two channels) take turns."""
    slave, rf = AxiLiteSlave(), RegFile()
    m = Module()
    m.submodules.slave, m.submodules.rf = slave, rf
    wiring.connect(m, slave.reg, rf.reg)
    writer = AxiLiteMaster([AxiWrite(0x0, v) for v in (1, 2, 3)])
    reader = AxiLiteMaster([AxiRead(0x8) for _ in range(3)])
    log = []

    def per_cycle(ctx, c):
        watch(ctx, slave.reg, log)
        pins = {n: ctx.get(getattr(slave, n)) for n in SLAVE_OUTPUTS}
        w, r = writer.step(c, pins), reader.step(c, pins)
        for name in w:
            ctx.set(getattr(slave, name), r[name] if name in READ_CHANNEL else w[name])

    simulate(m, 80, per_cycle)
    assert writer.idle and reader.idle
    assert [we for we, *_ in log] == [1, 0, 1, 0, 1, 0]
    assert [r.data for r in reader.responses] == [RO_VALUE] * 3
