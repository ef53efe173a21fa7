"""A cycle-stepped AXI4-Lite master: the bus-functional model that drives an ``s_axi_*`` slave.

Like the converter models of :mod:`fbagen.cosim.bfm` it is stepped once per
clock cycle with the slave's outputs of that cycle (which depend on
registers only) and returns the master's inputs for the same cycle; a
handshake happens at the edge that ends a cycle with ``valid`` and ``ready``
both high. One transaction at a time, in the order queued; ``bready`` and
``rready`` are always high.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

__all__ = ["AxiWrite", "AxiRead", "AxiResponse", "AxiLiteMaster", "SLAVE_OUTPUTS",
           "MASTER_OUTPUTS"]

#: The slave's outputs the model reads each cycle.
SLAVE_OUTPUTS = ("s_axi_awready", "s_axi_wready", "s_axi_bresp", "s_axi_bvalid",
                 "s_axi_arready", "s_axi_rdata", "s_axi_rresp", "s_axi_rvalid")
#: The master's outputs (the slave's inputs) :meth:`AxiLiteMaster.step` returns.
MASTER_OUTPUTS = ("s_axi_awaddr", "s_axi_awprot", "s_axi_awvalid", "s_axi_wdata",
                  "s_axi_wstrb", "s_axi_wvalid", "s_axi_bready", "s_axi_araddr",
                  "s_axi_arprot", "s_axi_arvalid", "s_axi_rready")


@dataclass(frozen=True)
class AxiWrite:
    """A write of ``data`` to ``addr``; ``at`` is the earliest cycle it starts.

    ``aw_delay`` and ``w_delay`` are the cycles after the start at which the
    address and the data are first offered (so either can come first).
    """

    addr: int
    data: int
    strb: int = 0xF
    at: int = 0
    aw_delay: int = 0
    w_delay: int = 0


@dataclass(frozen=True)
class AxiRead:
    """A read of ``addr``; ``at`` is the earliest cycle it starts."""

    addr: int
    at: int = 0


@dataclass(frozen=True)
class AxiResponse:
    """What came back: ``data`` is the read data (the written word for a write)."""

    write: bool
    addr: int
    data: int
    resp: int
    cycle: int     # the cycle of the B or R handshake


class AxiLiteMaster:
    """Drives a queue of :class:`AxiWrite` / :class:`AxiRead` transactions, one at a time."""

    def __init__(self, transactions=()):
        self._queue = deque(transactions)
        self._cur = None
        self._start = 0
        self._aw = self._w = self._ar = False
        #: Every completed transaction, in order.
        self.responses: list[AxiResponse] = []

    def queue(self, txn) -> None:
        """Add a transaction at the end of the queue."""
        self._queue.append(txn)

    @property
    def idle(self) -> bool:
        """No transaction in flight and none queued."""
        return self._cur is None and not self._queue

    def step(self, cycle: int, pins: dict[str, int]) -> dict[str, int]:
        """One cycle: ``pins`` holds :data:`SLAVE_OUTPUTS`; return :data:`MASTER_OUTPUTS`."""
        out = dict.fromkeys(MASTER_OUTPUTS, 0)
        out["s_axi_bready"] = out["s_axi_rready"] = 1
        if self._cur is None and self._queue and cycle >= self._queue[0].at:
            self._cur, self._start = self._queue.popleft(), cycle
            self._aw = self._w = self._ar = False
        cur = self._cur
        if isinstance(cur, AxiWrite):
            t = cycle - self._start
            if not self._aw and t >= cur.aw_delay:
                out.update(s_axi_awvalid=1, s_axi_awaddr=cur.addr)
                self._aw = bool(pins["s_axi_awready"])
            if not self._w and t >= cur.w_delay:
                out.update(s_axi_wvalid=1, s_axi_wdata=cur.data & 0xFFFF_FFFF,
                           s_axi_wstrb=cur.strb)
                self._w = bool(pins["s_axi_wready"])
            if pins["s_axi_bvalid"]:
                self.responses.append(AxiResponse(True, cur.addr, cur.data & 0xFFFF_FFFF,
                                                  pins["s_axi_bresp"], cycle))
                self._cur = None
        elif isinstance(cur, AxiRead):
            if not self._ar:
                out.update(s_axi_arvalid=1, s_axi_araddr=cur.addr)
                self._ar = bool(pins["s_axi_arready"])
            if pins["s_axi_rvalid"]:
                self.responses.append(AxiResponse(False, cur.addr, pins["s_axi_rdata"],
                                                  pins["s_axi_rresp"], cycle))
                self._cur = None
        return out
