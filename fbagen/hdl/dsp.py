"""Products split the way :func:`fbagen.fixed.cost.mul_plan` chooses, so Yosys maps each to tiles.

:func:`product_leaves` gives a product as the registered leaves of
:func:`fbagen.fixed.cost.leaf_plan` (for the pipelined cores): their sum is the
product, exactly.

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

from ..fixed.cost import Chunk, Leaf, MulPlan, Multiplier, leaf_plan, mul_plan, odd_part, \
    signed_width
from . import arith
from .arith import Bounded

__all__ = ["as_signed", "chunked_product", "mul_const", "product_leaves"]


def as_signed(a: Bounded) -> tuple[Value, int]:
    """``a``'s value as a signed Amaranth value, and its width."""
    v = a.value
    if v.shape().signed:
        return v, len(v)
    return Cat(v, Const(0, 1)).as_signed(), len(v) + 1


def chunked_product(v: Value, plan: MulPlan | tuple[Chunk, ...], b: Value | int) -> Value:
    """``v * b`` as the sum of ``plan``'s chunk products (``v`` signed, ``plan.data_bits`` wide).

    ``b`` is a constant or a signed value (the serial lane's coefficient
    register). A zero-extended chunk times a negative constant ``c`` is built
    as ``-(chunk * |c|)``, an unsigned product: Amaranth emits a signed product
    with a zero-extended operand as an unsigned one of the sign-extended,
    full-width constant, which Yosys would split again (even through a signed
    signal: its own ``opt`` sees through it).
    """
    parts = []
    for ch in (plan.chunks if isinstance(plan, MulPlan) else plan):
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


def _chunk_range(lo: int, hi: int, ch: Chunk) -> tuple[int, int]:
    """The interval of chunk ``ch`` of a value in ``[lo, hi]``."""
    if ch.signed:
        return lo >> ch.lo, hi >> ch.lo
    return 0, (1 << ch.width) - 1


def _coef_chunk(b: Value | int, ch: Chunk) -> Value | int:
    if isinstance(b, int):
        return b >> ch.lo if ch.signed else (b >> ch.lo) & ((1 << ch.width) - 1)
    bits = b[ch.lo:ch.lo + ch.width] if not ch.signed else b[ch.lo:]
    return bits.as_signed() if ch.signed else bits


def product_leaves(a: Bounded, b: Bounded, multiplier: Multiplier, *,
                   register: bool = False) -> list[tuple[Bounded, bool]]:
    """``a * b`` as the leaves of :func:`~fbagen.fixed.cost.leaf_plan`, each aligned (exact).

    ``b`` is a constant (``lo == hi``: its odd part is multiplied, its trailing
    zeros are a shift) or, with ``register``, a register of any code in
    ``[lo, hi]``. Each leaf is ``(value, negated)``: the product is the sum of
    the values, each negated where flagged. A zero-extended data chunk times a
    negative constant chunk is its unsigned magnitude product, negated: the
    negation is the adder tree's (a subtraction), not an adder after the
    multiplier, so the multiplier's output register is the tile's. Every product
    has a leaf that is not negated (its sign-extended top chunk). A product of
    one leaf has the product's exact interval, the others their chunks'.
    """
    corners = (a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi)
    exact = (min(corners), max(corners))
    if not register and b.lo == b.hi:
        odd, k = odd_part(b.lo)
        if abs(odd) <= 1:
            return [(mul_const(a, b.lo), False)]
        bv, b_width = odd, signed_width(odd)
        b_lo = b_hi = odd
    else:
        (bv, b_width), k = as_signed(b), 0
        b_lo, b_hi = b.lo, b.hi
    v, width = as_signed(a)
    out = [_leaf(v, a, leaf, bv, (b_lo, b_hi), k)
           for leaf in leaf_plan(width, max(b_width, 3), multiplier)]
    if len(out) == 1:
        (value, neg), = out
        return [(Bounded(value.value, *exact), False)] if not neg else out
    return out


def _leaf(v: Value, a: Bounded, leaf: Leaf, b: Value | int, b_rng: tuple[int, int], k: int
          ) -> tuple[Bounded, bool]:
    """One leaf ``(data chunk x coefficient chunk) << (their positions + k)``, and whether
    it is negated."""
    if leaf.coef is None:
        cb, c_rng, c_lo = b, b_rng, 0
    else:
        cb, c_lo = _coef_chunk(b, leaf.coef), leaf.coef.lo
        c_rng = (cb, cb) if isinstance(cb, int) else \
            ((b_rng[0] >> c_lo, b_rng[1] >> c_lo) if leaf.coef.signed
             else (0, (1 << leaf.coef.width) - 1))
    if isinstance(cb, int) and cb == 0:
        return arith.const(0), False
    ch = leaf.data
    neg = isinstance(cb, int) and cb < 0 and not ch.signed
    if neg:
        cb, c_rng = -cb, (-cb, -cb)
    d_lo, d_hi = _chunk_range(a.lo, a.hi, ch)
    cs = (d_lo * c_rng[0], d_lo * c_rng[1], d_hi * c_rng[0], d_hi * c_rng[1])
    p = chunked_product(v, (ch,), cb)          # aligned at the chunk's position
    shift = c_lo + k
    return Bounded(p << shift if shift else p, min(cs) << (ch.lo + shift),
                   max(cs) << (ch.lo + shift)), neg
