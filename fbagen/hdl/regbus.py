"""The internal register port: how a bus front end (AXI4-Lite, the UART command channel) reaches the coefficient bank.

One access at a time. A master raises ``we`` or ``re`` for exactly one
cycle with ``addr`` (a byte address of :mod:`fbagen.fixed.coefbank`'s map)
and, for a write, ``wdata``. In a later cycle (the bank answers in the next
one) ``ack`` is high for one cycle with ``result`` (a
:class:`fbagen.hdl.protocol.Result` code: ``OK``, ``BUSY``, ``RANGE`` or
``READ_ONLY``) and, for a read, ``rdata``. A master does not start another
access before the ``ack``. A rejected access changes nothing but the bank's
REJECTS counter.
"""

from __future__ import annotations

from amaranth.hdl import unsigned
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from ..fixed.coefbank import ADDRESS_BITS, DATA_BITS

__all__ = ["RESULT_BITS", "RegisterSignature"]

#: Width of the ``result`` code (:class:`fbagen.hdl.protocol.Result` fits it).
RESULT_BITS = 3


class RegisterSignature(wiring.Signature):
    """The register port, from the master's side (``Out`` goes to the bank).

    Members
    -------
    addr : Out(ADDRESS_BITS)
    wdata : Out(DATA_BITS)
    we, re : Out(1)
        One-cycle request strobes (never both).
    rdata : In(DATA_BITS)
    result : In(RESULT_BITS)
    ack : In(1)
    """

    def __init__(self):
        super().__init__({
            "addr": Out(unsigned(ADDRESS_BITS)),
            "wdata": Out(unsigned(DATA_BITS)),
            "we": Out(1),
            "re": Out(1),
            "rdata": In(unsigned(DATA_BITS)),
            "result": In(unsigned(RESULT_BITS)),
            "ack": In(1),
        })
