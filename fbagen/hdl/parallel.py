"""Parallel dot products: one multiplier per coefficient, a pipelined adder tree.

Per Dot, in the cycles after its start (see :mod:`fbagen.hdl.schedule`):
the products ``c_i * src_i`` are registered (a ``+-2**k`` coefficient is a
shift, no multiplier; a wide product is split into DSP48E1-sized chunks by
:mod:`fbagen.hdl.dsp`; equal products of two Dots share one multiplier), the
aligned products are summed pairwise with a register after every tree level,
and the exact sum is rounded, offset by the base and saturated into the
destination register. The pipeline registers load every cycle; only the
destination register is enabled, in its scheduled cycle, which is valid
because every operand is stable from the Dot's start to the commit.

A runtime coefficient (``ctx.coefs``, the coefficient bank's active code) is
a multiplier of the data by the register, split into DSP48E1 tiles as a
constant of the slot's full width would be; no two Dots share it.
"""

from __future__ import annotations

from ..fixed.datapath import Dot
from ..fixed.cost import mul_plan
from . import arith, dsp
from .arith import Bounded

__all__ = ["build_parallel_dots"]


def build_parallel_dots(ctx) -> None:
    """Build every Dot of ``ctx.dp`` (a :class:`fbagen.hdl.core._Context`)."""
    m, dp = ctx.m, ctx.dp
    products: dict = {}

    def product(src: str, coef: int, slot: int | None = None):
        key = (src, coef) if slot is None else (src, "slot", slot)
        if key not in products:
            p = dsp.mul_const(ctx.env[src], coef) if slot is None else \
                _mul_register(ctx.env[src], ctx.coefs[slot])
            products[key] = arith.register(m, p, f"p_{src}_{len(products)}")
        return products[key]

    for k, op in enumerate(dp.ops):
        if not isinstance(op, Dot):
            continue
        tm = ctx.sch.ops[k]
        terms = ctx.terms(k, op)
        if not terms:
            ctx.finish_dot(k, op, arith.const(0), tm.start)
            continue
        level = [arith.shl(product(t.src, t.coef, t.slot), t.shift) for t in terms]
        depth = 0
        while len(level) > 1:
            depth += 1
            nxt = [arith.add(level[i], level[i + 1]) for i in range(0, len(level) - 1, 2)]
            if len(level) % 2:
                nxt.append(level[-1])
            level = [arith.register(m, v, f"s_{op.dst}_{depth}_{i}") for i, v in enumerate(nxt)]
        ctx.finish_dot(k, op, level[0], tm.ready - 1)


def _mul_register(a: Bounded, c: Bounded) -> Bounded:
    """``c * a`` for a coefficient register ``c`` (its interval: every code of its width)."""
    corners = (a.lo * c.lo, a.lo * c.hi, a.hi * c.lo, a.hi * c.hi)
    v, width = dsp.as_signed(a)
    cv, c_width = dsp.as_signed(c)
    return Bounded(dsp.chunked_product(v, mul_plan(width, max(c_width, 3)), cv),
                   min(corners), max(corners))
