"""Fixed-point formats, and the one definition of rounding and overflow.

A value in :class:`QFormat` ``Q(i.f)`` is an integer code ``c`` standing for
``c * 2**-f``. Signed formats hold ``-2**(i+f-1) <= c < 2**(i+f-1)`` (two's
complement, ``i`` counts the sign bit); unsigned ones ``0 <= c < 2**(i+f)``.

:func:`shift_round` and :func:`overflow` are the only places in fbagen where
bits are dropped or a range is enforced. The bit-true model calls them on
Python integers or numpy ``int64`` arrays; the HDL generator translates the
same :class:`Rounding` and :class:`Overflow` members into logic.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..config.schema import Rounding

__all__ = ["Rounding", "Overflow", "QFormat", "shift_round", "overflow", "requantize"]


class Overflow(enum.Enum):
    """What happens to a code outside its format's range."""

    WRAP = "wrap"          #: two's-complement wrap-around (keep the low bits)
    SATURATE = "saturate"  #: clamp to the most negative / most positive code


@dataclass(frozen=True)
class QFormat:
    """A fixed-point format.

    Parameters
    ----------
    int_bits : int
        Integer bits, including the sign bit for signed formats; may be
        negative for small-valued nodes.
    frac_bits : int
        Fraction bits; may be negative for coarse nodes.
    signed : bool
    """

    int_bits: int
    frac_bits: int
    signed: bool = True

    def __post_init__(self):
        for name in ("int_bits", "frac_bits"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int):
                raise TypeError(f"{name} must be an integer, not {v!r}")
        if self.width < 1:
            raise ValueError(f"width (int_bits + frac_bits) must be at least 1, not {self.width}")
        # The code range, read by every overflow() of the bit-true interpreter (millions of
        # times a build): computed once, not per call.
        w = self.width
        lo, hi = (-(1 << (w - 1)), (1 << (w - 1)) - 1) if self.signed else (0, (1 << w) - 1)
        object.__setattr__(self, "_range", (lo, hi))

    @property
    def width(self) -> int:
        """Total number of bits."""
        return self.int_bits + self.frac_bits

    @property
    def min_code(self) -> int:
        """Most negative code."""
        return self._range[0]

    @property
    def max_code(self) -> int:
        """Most positive code."""
        return self._range[1]

    @property
    def lsb(self) -> Fraction:
        """The value of one code step, exactly."""
        return Fraction(2) ** -self.frac_bits

    def value(self, code: int) -> Fraction:
        """The exact rational value of a code."""
        return code * self.lsb

    def to_float(self, code):
        """The value of a code (or array of codes) as float."""
        return np.ldexp(np.asarray(code, dtype=np.float64), -self.frac_bits)

    def contains(self, code) -> bool:
        """Whether every code lies in range."""
        c = np.asarray(code, dtype=object) if not isinstance(code, (int, np.integer)) else code
        return bool(np.all((c >= self.min_code) & (c <= self.max_code)))

    def __str__(self) -> str:
        return f"{'s' if self.signed else 'u'}Q{self.int_bits}.{self.frac_bits}"


def shift_round(code, shift: int, rounding: Rounding):
    """Divide by ``2**shift`` and round; ``shift <= 0`` is an exact left shift.

    Works elementwise on Python ints and numpy integer arrays; ``>>`` is an
    arithmetic (floor) shift for both, exactly as in the generated HDL.
    """
    if shift <= 0:
        return code << -shift
    if rounding is Rounding.FLOOR:
        return code >> shift
    half = 1 << (shift - 1)
    if rounding is Rounding.HALF_UP:
        return (code + half) >> shift
    # Convergent: nearest, ties to even. A tie is "the dropped bits equal half".
    mask = (1 << shift) - 1
    q = (code + half) >> shift
    tie = (code & mask) == half
    return q - (tie & (q & 1))


def overflow(code, fmt: QFormat, mode: Overflow):
    """Bring ``code`` into ``fmt``'s range by wrapping or saturating.

    Returns
    -------
    code, hit
        The in-range code, and whether it was out of range (elementwise).
    """
    lo, hi = fmt._range
    if mode is Overflow.SATURATE and not isinstance(code, (int, np.integer)):
        clamped = np.minimum(np.maximum(code, lo), hi)   # (np.clip is slower on small arrays)
        return clamped, clamped != code
    hit = (code < lo) | (code > hi)
    if mode is Overflow.SATURATE:
        return (lo if code < lo else hi if code > hi else code), bool(hit)
    span = 1 << fmt.width
    return ((code - lo) % span) + lo, hit


def requantize(code, src: QFormat, dst: QFormat, rounding: Rounding, mode: Overflow):
    """Re-express a ``src`` code in ``dst``: shift with rounding, then overflow."""
    shifted = shift_round(code, src.frac_bits - dst.frac_bits, rounding)
    return overflow(shifted, dst, mode)
