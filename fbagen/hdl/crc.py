"""The protocol's CRC-8 as combinational logic: one XOR tree per CRC bit, from ``crc8`` itself.

:func:`~fbagen.hdl.protocol.crc8` has initial value 0 and no final XOR, so it
is linear over GF(2): the CRC of a message is the XOR of the CRCs of its set
bits taken alone. :func:`crc8_of` builds that XOR from the Python function
itself, so the HDL and the host cannot disagree.
"""

from __future__ import annotations

import functools

from amaranth.hdl import Cat, Const, Value

from .protocol import crc8

__all__ = ["crc8_of"]


@functools.lru_cache(maxsize=None)
def _columns(nbytes: int) -> tuple[int, ...]:
    """``crc8`` of the message with only bit ``i`` set (bit ``i % 8`` of byte ``i // 8``)."""
    return tuple(crc8((1 << i).to_bytes(nbytes, "little")) for i in range(8 * nbytes))


def crc8_of(value: Value) -> Value:
    """The 8-bit :func:`crc8` of ``value``'s bytes, little-endian (whole bytes only)."""
    n = len(value)
    if n == 0 or n % 8:
        raise ValueError(f"the CRC input must be a whole number of bytes, not {n} bits")
    cols = _columns(n // 8)
    bits = []
    for j in range(8):
        taps = [value[i] for i in range(n) if cols[i] >> j & 1]
        bits.append(Cat(*taps).xor() if taps else Const(0, 1))
    return Cat(*bits)
