"""Exact integer arithmetic in Amaranth, with the value range of every expression.

A :class:`Bounded` pairs an Amaranth value with the interval ``[lo, hi]`` its
integer value is guaranteed to lie in. Amaranth widens every ``+`` and ``*``,
so a combinational expression is always exact; the interval decides the width
of each register the generator creates (:func:`register`), so a register is
exactly as wide as the values it can hold, and never truncates.

:func:`shift_round` and :func:`overflow` are the hardware translations of
:func:`fbagen.fixed.qformat.shift_round` and
:func:`fbagen.fixed.qformat.overflow`, member for member of
:class:`~fbagen.fixed.qformat.Rounding` and
:class:`~fbagen.fixed.qformat.Overflow`; ``tests/hdl`` checks them against the
Python definitions exhaustively on small widths.
"""

from __future__ import annotations

from dataclasses import dataclass

from amaranth.hdl import Cat, Const, Mux, Shape, Signal, Value, signed, unsigned

from ..fixed import qformat
from ..fixed.qformat import Overflow, QFormat, Rounding

__all__ = ["Bounded", "shape_for", "const", "from_format", "add", "sub", "mul_const", "shl",
           "shift_round", "overflow", "register", "hull", "tree_sum"]


def shape_for(lo: int, hi: int) -> Shape:
    """The narrowest shape holding every integer in ``[lo, hi]`` (unsigned if ``lo >= 0``)."""
    if lo > hi:
        raise ValueError(f"empty interval [{lo}, {hi}]")
    if lo >= 0:
        return unsigned(max(hi.bit_length(), 1))
    return signed(max((-lo - 1).bit_length(), hi.bit_length()) + 1)


@dataclass(frozen=True)
class Bounded:
    """An Amaranth value whose integer value lies in ``[lo, hi]``."""

    value: Value
    lo: int
    hi: int

    @property
    def shape(self) -> Shape:
        """The narrowest shape that holds the interval."""
        return shape_for(self.lo, self.hi)


def hull(*items: Bounded | tuple[int, int]) -> tuple[int, int]:
    """The smallest interval containing every given interval."""
    pairs = [(b.lo, b.hi) if isinstance(b, Bounded) else b for b in items]
    return min(p[0] for p in pairs), max(p[1] for p in pairs)


def const(v: int) -> Bounded:
    """An integer constant."""
    return Bounded(Const(v, shape_for(v, v)), v, v)


def from_format(value: Value, fmt: QFormat) -> Bounded:
    """A value known to hold a code of ``fmt``."""
    return Bounded(value, fmt.min_code, fmt.max_code)


def add(a: Bounded, b: Bounded) -> Bounded:
    """``a + b``."""
    return Bounded(a.value + b.value, a.lo + b.lo, a.hi + b.hi)


def sub(a: Bounded, b: Bounded) -> Bounded:
    """``a - b``."""
    return Bounded(a.value - b.value, a.lo - b.hi, a.hi - b.lo)


def shl(a: Bounded, k: int) -> Bounded:
    """``a << k`` (exact), ``k >= 0``."""
    if k == 0:
        return a
    return Bounded(a.value << k, a.lo << k, a.hi << k)


def mul_const(a: Bounded, c: int) -> Bounded:
    """``c * a``: wiring (and a negation) for ``c = +-2**k``, a constant multiplier otherwise."""
    lo, hi = sorted((c * a.lo, c * a.hi))
    if c == 0:
        return const(0)
    mag = abs(c)
    if mag & (mag - 1) == 0:
        k = mag.bit_length() - 1
        v = a.value << k if k else a.value
        return Bounded(v if c > 0 else -v, lo, hi)
    return Bounded(a.value * Const(c, shape_for(c, c)), lo, hi)


def _extend(v: Value, width: int) -> Value:
    """``v`` sign- or zero-extended to at least ``width`` bits."""
    if len(v) >= width:
        return v
    return v + Const(0, signed(width) if v.shape().signed else unsigned(width))  # exact, widens


def shift_round(a: Bounded, shift: int, rounding: Rounding) -> Bounded:
    """:func:`fbagen.fixed.qformat.shift_round` in hardware (``shift <= 0``: exact left shift)."""
    lo = qformat.shift_round(a.lo, shift, rounding)
    hi = qformat.shift_round(a.hi, shift, rounding)
    if shift <= 0:
        return Bounded(shl(a, -shift).value, lo, hi)
    v = a.value
    if rounding is Rounding.FLOOR:
        return Bounded(v >> shift, lo, hi)
    half = 1 << (shift - 1)
    q = (v + Const(half, unsigned(shift))) >> shift
    if rounding is Rounding.HALF_UP:
        return Bounded(q, lo, hi)
    # Convergent: a tie is "the dropped bits equal half"; then an odd q is made even.
    # q - (tie & q[0]) clears bit 0 of an odd q: a gate on that bit, not a subtractor.
    low = _extend(v, shift)[:shift]
    tie = low == half
    even = Cat(q[0] & ~tie, q[1:])
    return Bounded(even.as_signed() if q.shape().signed else even, lo, hi)


def overflow(a: Bounded, fmt: QFormat, mode: Overflow) -> tuple[Bounded, Value]:
    """:func:`fbagen.fixed.qformat.overflow` in hardware: ``(code in fmt, hit)``.

    No comparator is built where the interval already fits the format (the
    hit is then the constant 0).
    """
    lo, hi = fmt.min_code, fmt.max_code
    over = a.hi > hi
    under = a.lo < lo
    if not (over or under):
        return a, Const(0, 1)
    v = a.value
    if mode is Overflow.SATURATE and fmt.signed and len(v) >= fmt.width:
        # A signed w-bit format: the code fits when bits w-1 and up are all equal
        # (a sign-extension check, no comparator), and the saturated code is the
        # sign bit over its complement.
        w = fmt.width
        sign = v[-1] if v.shape().signed else Const(0, 1)
        top = v[w - 1:]
        fits = (top == 0) | (top == (1 << len(top)) - 1) if v.shape().signed else top == 0
        sat = Cat(*([~sign] * (w - 1)), sign)
        out = Mux(fits, v[:w], sat).as_signed()
        return Bounded(out, max(a.lo, lo) if a.lo <= hi else hi,
                       min(a.hi, hi) if a.hi >= lo else lo), ~fits
    is_hi = v > Const(hi, shape_for(hi, hi)) if over else Const(0, 1)
    is_lo = v < Const(lo, shape_for(lo, lo)) if under else Const(0, 1)
    hit = is_hi | is_lo
    if mode is Overflow.SATURATE:
        out = Mux(is_hi, Const(hi, shape_for(hi, hi)), Mux(is_lo, Const(lo, shape_for(lo, lo)), v))
        return Bounded(out, max(a.lo, lo) if a.lo <= hi else hi,
                       min(a.hi, hi) if a.hi >= lo else lo), hit
    wrapped = _extend(v, fmt.width)[:fmt.width]
    wrapped = wrapped.as_signed() if fmt.signed else wrapped
    return Bounded(wrapped, lo, hi), hit


def register(m, a: Bounded, name: str, enable: Value | None = None, domain: str = "sync"
             ) -> Bounded:
    """A register of exactly the width of ``a``'s interval, loaded with ``a`` (when ``enable``)."""
    sig = Signal(a.shape, name=name)
    stmt = sig.eq(a.value)
    if enable is None:
        m.d[domain] += stmt
    else:
        with m.If(enable):
            m.d[domain] += stmt
    return Bounded(sig, a.lo, a.hi)


def tree_sum(values: list) -> Value:
    """The sum of Amaranth values as a balanced tree (depth ``log2 n``, not ``n``)."""
    values = list(values)
    if not values:
        return Const(0, 1)
    while len(values) > 1:
        values = [values[i] + values[i + 1] if i + 1 < len(values) else values[i]
                  for i in range(0, len(values), 2)]
    return values[0]
