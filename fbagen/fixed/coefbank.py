"""The runtime coefficient set of a datapath, and the register map that holds it.

With ``hdl.coefficients = "runtime"`` every :class:`~fbagen.fixed.datapath.Dot`
coefficient is a register, but for the structural ones of a difference
state's update. A *slot* is one coefficient: the ``term``-th term
of the ``op``-th operation, with the signed width of that operation's
coefficient port (``coef_bits``) and its fixed exponent (``coef_frac``). The
slots are numbered in operation order, then term order; that numbering is
the register order. A coefficient *set* is the tuple of integer codes, one
per slot. The fractions and widths are fixed in the hardware: only the codes
can change at runtime.

Register map (byte addresses, 32-bit registers, little-endian; the same on
AXI4-Lite and on the UART command channel)::

    0x000  MAGIC          RO  0x46424147 ("FBAG")
    0x004  VERSION        RO  MAP_VERSION | n_slots << 16
    0x008  CONTROL        WO  bit 0: COMMIT (the shadow set becomes active at the next sample)
    0x00C  STATUS         RO  bit 0: a commit is pending
    0x010  COMMITS        RO  commits done since reset
    0x014  REJECTS        RO  rejected writes and command frames since reset
    0x018  ACTIVE_ID      RO  the identifier of the active set
    0x01C  SHADOW_ID      RW  the identifier of the shadow set (committed with it)
    0x020  COMMIT_SAMPLE  RO  the sample (counted from 0 at reset) the last commit took effect at
    0x024  SAMPLE         RO  samples since reset
    0x400 + 4 i  SHADOW[i]  RW  slot i of the shadow set (sign-extended on read)
    0x800 + 4 i  ACTIVE[i]  RO  slot i of the active set (sign-extended on read)

A write to a read-only register, an address that is not in the map, or a
write of SHADOW, SHADOW_ID or CONTROL while a commit is pending is rejected:
it changes nothing and REJECTS counts it. The set identifier is chosen by the
host (:func:`set_id` is the convention: the CRC-32 of the set's words); the
readback of the ACTIVE words is what verifies a set.
"""

from __future__ import annotations

import dataclasses
import enum
import zlib
from dataclasses import dataclass

from .datapath import Datapath, Dot

__all__ = ["Slot", "Register", "MAGIC", "MAP_VERSION", "SHADOW_BASE", "ACTIVE_BASE",
           "MAX_SLOTS", "ADDRESS_BITS", "WRITABLE", "COMMIT_BIT", "DATA_BITS", "coefficient_slots", "structural_dots", "coefficients",
           "with_coefficients", "set_words", "set_id", "shadow_address", "active_address"]

#: The MAGIC register's value.
MAGIC = 0x46424147
#: Version of this register map (the low half of VERSION).
MAP_VERSION = 1
#: Byte address of SHADOW[0] and of ACTIVE[0].
SHADOW_BASE = 0x400
ACTIVE_BASE = 0x800
#: Slots the map has room for.
MAX_SLOTS = (ACTIVE_BASE - SHADOW_BASE) // 4
#: Width of a byte address and of a register.
ADDRESS_BITS = 12
DATA_BITS = 32


class Register(enum.IntEnum):
    """Byte addresses of the control registers."""

    MAGIC = 0x000
    VERSION = 0x004
    CONTROL = 0x008
    STATUS = 0x00C
    COMMITS = 0x010
    REJECTS = 0x014
    ACTIVE_ID = 0x018
    SHADOW_ID = 0x01C
    COMMIT_SAMPLE = 0x020
    SAMPLE = 0x024


#: The registers a bus may write (every other control register is read-only).
WRITABLE = frozenset({Register.CONTROL, Register.SHADOW_ID})
#: CONTROL's commit bit.
COMMIT_BIT = 0


@dataclass(frozen=True)
class Slot:
    """One runtime coefficient: term ``term`` of operation ``op`` (an index into ``ops``)."""

    index: int
    op: int
    term: int
    dst: str
    src: str
    bits: int
    coef_frac: int

    @property
    def min_code(self) -> int:
        """The most negative code of the slot's signed width."""
        return -(1 << (self.bits - 1))

    @property
    def max_code(self) -> int:
        """The most positive code of the slot's signed width."""
        return (1 << (self.bits - 1)) - 1


def coefficient_slots(dp: Datapath) -> tuple[Slot, ...]:
    """The slots of ``dp``, in register order (operation order, then term order).

    Not the update of a difference state (:attr:`Datapath.differences`): its
    ±1 coefficients are structure, not tuning (the state must stay the
    difference of its two states), so they stay constants.
    """
    structural = structural_dots(dp)
    out = []
    for k, op in enumerate(dp.ops):
        if isinstance(op, Dot) and op.dst not in structural:
            for t, (src, cf) in enumerate(zip(op.srcs, op.coef_fracs)):
                out.append(Slot(len(out), k, t, op.dst, src, op.coef_bits, cf))
    if len(out) > MAX_SLOTS:
        raise ValueError(f"the datapath must have at most {MAX_SLOTS} coefficients, "
                         f"not {len(out)}")
    return tuple(out)


def structural_dots(dp: Datapath) -> frozenset[str]:
    """The destinations of the Dots whose coefficients are structure: the difference states' updates."""
    updates = dict(dp.updates)
    return frozenset(updates[d] for d, _, _ in dp.differences)


def coefficients(dp: Datapath) -> tuple[int, ...]:
    """The set ``dp`` carries: its coefficient codes in slot order."""
    return tuple(dp.ops[s.op].coefs[s.term] for s in coefficient_slots(dp))


def with_coefficients(dp: Datapath, values) -> Datapath:
    """``dp`` with the coefficient codes ``values`` (slot order); every format is kept.

    Raises
    ------
    ValueError
        If ``values`` has the wrong length, or a code does not fit its slot's width.
    """
    slots = coefficient_slots(dp)
    values = tuple(int(v) for v in values)
    if len(values) != len(slots):
        raise ValueError(f"a coefficient set must have {len(slots)} codes, not {len(values)}")
    for s, v in zip(slots, values):
        if not s.min_code <= v <= s.max_code:
            raise ValueError(f"coefficient {s.index} ({s.dst} <- {s.src}) must fit "
                             f"{s.bits} signed bits, not {v}")
    ops = list(dp.ops)
    for s, v in zip(slots, values):
        op = ops[s.op]
        coefs = list(op.coefs)
        coefs[s.term] = v
        ops[s.op] = dataclasses.replace(op, coefs=tuple(coefs), float_coefs=())
    return dataclasses.replace(dp, ops=tuple(ops))


def set_words(values) -> tuple[int, ...]:
    """The 32-bit register words of a set (two's complement, sign-extended)."""
    return tuple(int(v) & 0xFFFF_FFFF for v in values)


def set_id(values) -> int:
    """The conventional identifier of a set: CRC-32 (IEEE) of its words, little-endian."""
    data = b"".join(w.to_bytes(4, "little") for w in set_words(values))
    return zlib.crc32(data) & 0xFFFF_FFFF


def shadow_address(index: int) -> int:
    """Byte address of SHADOW[index]."""
    return SHADOW_BASE + 4 * index


def active_address(index: int) -> int:
    """Byte address of ACTIVE[index]."""
    return ACTIVE_BASE + 4 * index
