"""Products split the way :func:`fbagen.fixed.cost.mul_plan` chooses, so Yosys maps each to tiles.

``c * a`` is built as ``sum_j (c * chunk_j) << lo_j``, where ``chunk_j`` are
bit fields of ``a`` (zero-extended low chunks, a sign-extended top chunk): an
exact identity, so the product is bit-for-bit the bit-true model's. Each
chunk product is one ``$mul`` of port-sized operands (one DSP48E1 tile), or
for a chunk of at most :data:`~fbagen.fixed.cost.LUT_CHUNK_BITS` bits a sum of
gated copies of ``c`` in LUTs. A coefficient's trailing zeros are a shift;
``+-2**k`` needs no multiplier at all.
"""

from __future__ import annotations

from amaranth.hdl import Cat, Const, Mux, Value, signed, unsigned

from ..fixed.cost import MulPlan, mul_plan, odd_part, signed_width
from . import arith
from .arith import Bounded

__all__ = ["as_signed", "chunked_product", "mul_const"]


def as_signed(a: Bounded) -> tuple[Value, int]:
    """``a``'s value as a signed Amaranth value, and its width."""
    v = a.value
    if v.shape().signed:
        return v, len(v)
    return Cat(v, Const(0, 1)).as_signed(), len(v) + 1


def chunked_product(v: Value, plan: MulPlan, b: Value | int) -> Value:
    """``v * b`` as the sum of ``plan``'s chunk products (``v`` signed, ``plan.data_bits`` wide).

    ``b`` is a constant or a signed value (the serial lane's coefficient
    register). A zero-extended chunk times a negative constant ``c`` is built
    as ``-(chunk * |c|)``, an unsigned product: Amaranth emits a signed product
    with a zero-extended operand as an unsigned one of the sign-extended,
    full-width constant, which Yosys would split again.
    """
    parts = []
    for ch in plan.chunks:
        bits = v[ch.lo:ch.lo + ch.width]
        neg = False
        if isinstance(b, int) and not ch.signed:
            bb, neg = Const(abs(b), unsigned(max(abs(b).bit_length(), 1))), b < 0
        elif isinstance(b, int):
            bb = Const(b, signed(signed_width(b)))
        else:
            bb = b
        if ch.dsp:
            p = (bits.as_signed() if ch.signed else bits) * bb
        else:   # a few bits: gated copies of b, the sign bit's negative
            terms = []
            for i in range(ch.width):
                term = Mux(bits[i], bb << i if i else bb, 0)
                terms.append(-term if ch.signed and i == ch.width - 1 else term)
            p = arith.tree_sum(terms)
        parts.append((-p if neg else p, ch.lo))
    total = None
    for p, lo in parts:      # the negated chunks are subtracted, not negated
        q = p << lo if lo else p
        total = q if total is None else total + q
    return total


def mul_const(a: Bounded, c: int) -> Bounded:
    """``c * a`` with the DSP48E1 split of :func:`~fbagen.fixed.cost.mul_plan` (exact)."""
    odd, k = odd_part(int(c))
    if abs(odd) <= 1:
        return arith.mul_const(a, c)       # 0, or +-2**k: wiring
    lo, hi = sorted((c * a.lo, c * a.hi))
    v, width = as_signed(a)
    plan = mul_plan(width, signed_width(odd))
    p = chunked_product(v, plan, odd)
    return Bounded(p << k if k else p, lo, hi)
