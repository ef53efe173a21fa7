"""Per-term coefficient widths that save DSP48E1 tiles, every criterion still met.

The fixed-point stage first chooses the fewest fraction bits per node group
(the rounding-noise budget in both bands), the proved integer bits plus the
headroom policy, and one coefficient width ``W`` that meets the pole move,
the bandwidth change and the one-step error budget. With the resource model
of :mod:`fbagen.fixed.cost`, a term whose data word is a little wider than a
DSP48E1 port (a 26-bit delay-buffer slot) takes one tile with an 18-bit
coefficient and two with a 22-bit one. :func:`optimise_terms` lists the terms
for which a narrower coefficient drops a tile, narrows as many of them as the
criteria allow (smallest error contribution first, a bisection over that
order), and keeps ``W`` everywhere else. Fraction and integer bits are
already the fewest the criteria allow, and fewer bits never cost more, so the
result minimises tiles over the per-term widths, then LUT.

Every candidate is checked by the caller's ``evaluate``: the complete
quantisation (noise in both bands, pole move, bandwidth, the overflow proof
with its headroom), the one-step error budget and, when the design with one
width recovers from the over-range shock, the same shock recovery.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from .cost import mul_plan, odd_part, signed_width
from .datapath import Dot
from .design import FixedDesign

__all__ = ["Candidate", "narrowing_candidates", "optimise_terms"]


@dataclass(frozen=True)
class Candidate:
    """A term whose coefficient, narrowed to ``bits``, saves ``saved`` tiles."""

    dst: str
    src: str
    bits: int
    saved: int
    error: float       #: the narrowing's coefficient error times the source's bound (dst units)


def narrowing_candidates(fd: FixedDesign, min_bits: int = 8) -> list[Candidate]:
    """The terms of ``fd`` a narrower coefficient makes cheaper, least error first."""
    dp, out = fd.datapath, []
    for op in dp.ops:
        if not isinstance(op, Dot):
            continue
        for src, c, fv in zip(op.srcs, op.coefs, op.float_coefs or op.coefs):
            odd, _ = odd_part(int(c))
            if abs(odd) <= 1:
                continue
            wd, wc = dp.fmt(src).width, signed_width(odd)
            now = mul_plan(wd, wc).tiles
            for bits in range(wc - 1, min_bits - 1, -1):
                t = mul_plan(wd, bits).tiles
                if t < now:
                    err = abs(float(fv)) * 2.0 ** -(bits - 1) * fd.bounds.get(src, 1.0)
                    out.append(Candidate(op.dst, src, bits, now - t, err))
                    break
    return sorted(out, key=lambda c: c.error)


def optimise_terms(fd: FixedDesign, evaluate: Callable[[dict], object | None]
                   ) -> tuple[FixedDesign, object, list[Candidate]]:
    """Narrow the largest prefix of :func:`narrowing_candidates` that ``evaluate`` accepts.

    Parameters
    ----------
    fd : FixedDesign
        The design with one coefficient width.
    evaluate : callable
        ``evaluate({(dst, src): bits})`` returns ``(FixedDesign, extra)`` when
        every criterion holds with those widths, else ``None``.

    Returns
    -------
    fd, extra, narrowed
        The chosen design (``fd`` itself, ``extra=None``, when nothing could be
        narrowed), the accepted ``extra`` and the narrowed terms.
    """
    cands = narrowing_candidates(fd)
    if not cands:
        return fd, None, []

    def widths(k):
        return {(c.dst, c.src): c.bits for c in cands[:k]}

    best = (0, None)
    full = evaluate(widths(len(cands)))
    if full is not None:
        best = (len(cands), full)
    else:
        lo, hi = 0, len(cands)          # lo accepted (0: nothing narrowed), hi refused
        while hi - lo > 1:
            mid = (lo + hi) // 2
            r = evaluate(widths(mid))
            if r is not None:
                lo, best = mid, (mid, r)
            else:
                hi = mid
    k, res = best
    if res is None:
        return fd, None, []
    return res[0], res[1], cands[:k]
