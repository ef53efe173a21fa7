"""A delay buffer of the serial core in distributed RAM, not in a chain of registers.

The datapath's delay buffer is a chain of state updates (``s1 <- head``,
``s2 <- s1``, ...). In the serial architecture its members are read one per
lane and cycle, so the buffer can be a small RAM (Xilinx LUTRAM): at the
commit the head's value is written at the write pointer, which then steps
on; member ``i`` is the word ``i`` rows behind it. The lane's operand
multiplexer then has one input for the whole buffer instead of one per
member, and the buffer's registers go.

A RAM is not cleared by ``rst``. A fill counter (reset to 0, counting the
commits up to the buffer's length) makes every word not written since the
reset read as 0, which is the registers' reset value: the buffer is, bit for
bit, the chain of registers it replaces.

A chain goes to RAM when its members are read only by the lanes (Dot terms)
and at least :data:`MIN_READ` of them are read: one read member saves no
multiplexer input, and the RAM and its fill logic cost LUTs the registers do
not.
"""

from __future__ import annotations

from dataclasses import dataclass

from amaranth.hdl import Mux, Signal, unsigned
from amaranth.lib.memory import Memory

from ..fixed.datapath import Datapath, Dot
from . import arith
from .arith import Bounded
from .schedule import op_sources

__all__ = ["DelayChain", "delay_chains", "MIN_READ"]

#: A chain with fewer members read by the lanes stays in registers.
MIN_READ = 3


@dataclass(frozen=True)
class DelayChain:
    """A chain of state updates ``members[0] <- head``, ``members[i] <- members[i - 1]``."""

    head: str
    members: tuple[str, ...]

    @property
    def key(self) -> str:
        """The name of the chain's lane operand (one multiplexer input)."""
        return f"{self.members[0]}_ram"

    def depth(self) -> int:
        """Rows of the RAM: the members, rounded up to a power of two."""
        return 1 << max(len(self.members) - 1, 1).bit_length()


def delay_chains(dp: Datapath, outputs: set) -> tuple[DelayChain, ...]:
    """The delay chains of ``dp`` whose members only the lanes read (see the module).

    ``outputs`` are nodes the core shows outside (ports, status): never in RAM.
    """
    upd = dict(dp.updates)
    states = set(upd)
    lane_reads, other_reads = set(), set(outputs)
    for op in dp.ops:
        if isinstance(op, Dot):
            lane_reads.update(op.srcs)
            if op.base is not None:
                other_reads.add(op.base)
        else:
            other_reads.update(op_sources(op))
    followers = {}
    for s, src in dp.updates:
        if src in states:
            followers.setdefault(src, []).append(s)
    chains = []
    for s, src in dp.updates:
        if src in states:           # not the first member of a chain
            continue
        members = [s]
        while len(followers.get(members[-1], ())) == 1:
            members.append(followers[members[-1]][0])
        read = [x for x in members if x in lane_reads]
        if (len(members) >= 2 and len(read) >= MIN_READ
                and not any(x in other_reads for x in members)
                and len({dp.fmt(x) for x in members}) == 1):
            chains.append(DelayChain(src, tuple(members)))
    return tuple(chains)


class ChainRam:
    """The RAM of one chain in module ``m``: one read port per lane, written at the commit."""

    def __init__(self, m, chain: DelayChain, env: dict, commit, name: str):
        self.chain = chain
        fmt_lo = min(env[x].lo for x in chain.members)
        fmt_hi = max(env[x].hi for x in chain.members)
        self.lo, self.hi = fmt_lo, fmt_hi
        shape = arith.shape_for(fmt_lo, fmt_hi)
        depth = chain.depth()
        self.mem = Memory(shape=shape, depth=depth, init=[])
        m.submodules[name] = self.mem
        self._m, self._shape = m, shape
        self.wptr = Signal(range(depth), name=f"{name}_wptr")
        self.fill = Signal(range(len(chain.members) + 1), name=f"{name}_fill")
        w = self.mem.write_port()
        m.d.comb += [w.addr.eq(self.wptr), w.data.eq(env[chain.head].value), w.en.eq(commit)]
        with m.If(commit):
            m.d.sync += self.wptr.eq(self.wptr + 1)
            with m.If(self.fill != len(chain.members)):
                m.d.sync += self.fill.eq(self.fill + 1)
        self._name = name

    def reader(self, lane: int, row) -> Bounded:
        """A read port for ``lane``: the member ``row`` (1 is the first) as a bounded value.

        ``row`` is a value of the cycle (the member read in it, 1-based).
        """
        m = self._m
        r = self.mem.read_port(domain="comb")
        m.d.comb += r.addr.eq(self.wptr - row)
        valid = row <= self.fill
        out = Signal(self._shape, name=f"{self._name}_rd{lane}")
        m.d.comb += out.eq(Mux(valid, r.data, 0))
        return Bounded(out, self.lo, self.hi)

    def row_signal(self, lane: int):
        """A signal for the 1-based member index a lane reads in a cycle."""
        return Signal(unsigned(len(self.chain.members).bit_length()),
                      name=f"{self._name}_row{lane}")
