"""A delay chain of the serial core in distributed RAM, not in a chain of registers.

The chains are found by :func:`fbagen.fixed.chains.delay_chains`. At the
commit the head's value is written at the write pointer, which then steps
on; member ``i`` (1 is the first) is the word ``i`` rows behind it. The
lane's operand multiplexer has one input for the whole chain, whose read
row the cycle chooses, and the chain's registers go (Yosys maps the RAM to
RAM32M LUTRAM).

A RAM is not cleared by ``rst``. A fill counter (reset to 0, counting the
commits up to the chain's length) makes every word not written since the
reset read as 0, which is the registers' reset value: the chain is, bit for
bit, the registers it replaces.
"""

from __future__ import annotations

from amaranth.hdl import Mux, Signal, Value, unsigned
from amaranth.lib.memory import Memory

from ..fixed.chains import DelayChain
from . import arith
from .arith import Bounded

__all__ = ["ChainRam"]


class ChainRam:
    """The RAM of one chain in module ``m``, written when ``commit`` is high.

    ``env`` holds the datapath's node registers (the head is read from it, and
    the members' intervals, which the words keep).
    """

    def __init__(self, m, chain: DelayChain, env: dict, commit: Value, name: str):
        self.chain = chain
        self.lo = min(env[x].lo for x in chain.members)
        self.hi = max(env[x].hi for x in chain.members)
        self._shape = arith.shape_for(self.lo, self.hi)
        self._m, self._name = m, name
        self.mem = Memory(shape=self._shape, depth=chain.depth, init=[])
        m.submodules[name] = self.mem
        self.wptr = Signal(range(chain.depth), name=f"{name}_wptr")
        self.fill = Signal(range(len(chain.members) + 1), name=f"{name}_fill")
        w = self.mem.write_port()
        m.d.comb += [w.addr.eq(self.wptr), w.data.eq(env[chain.head].value), w.en.eq(commit)]
        with m.If(commit):
            m.d.sync += self.wptr.eq(self.wptr + 1)
            with m.If(self.fill != len(chain.members)):
                m.d.sync += self.fill.eq(self.fill + 1)

    def row_signal(self, lane: int) -> Signal:
        """A signal for the member a lane reads (1-based; the lane's cycle ROM drives it)."""
        return Signal(unsigned(len(self.chain.members).bit_length()),
                      name=f"{self._name}_row{lane}")

    def reader(self, lane: int, row: Value) -> Bounded:
        """A read port for ``lane``: member ``row`` (1-based), 0 if not written since ``rst``.

        ``row`` is the member the lane reads in the *next* cycle (its cycle ROM's
        value a cycle ahead): the address and the fill test are registered, so
        the read is one LUTRAM access. The write pointer and the fill move only
        at the commit, after every read of the sample.
        """
        m = self._m
        r = self.mem.read_port(domain="comb")
        addr = Signal.like(self.wptr, name=f"{self._name}_addr{lane}")
        valid = Signal(name=f"{self._name}_valid{lane}")
        m.d.sync += [addr.eq(self.wptr - row), valid.eq(row <= self.fill)]
        m.d.comb += r.addr.eq(addr)
        out = Signal(self._shape, name=f"{self._name}_rd{lane}")
        m.d.comb += out.eq(Mux(valid, r.data, 0))
        return Bounded(out, self.lo, self.hi)
