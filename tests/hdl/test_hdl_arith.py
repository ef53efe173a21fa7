"""The hardware rounding and overflow are qformat's, bit for bit (exhaustive on small widths)."""

import itertools
import random

import pytest
from amaranth.hdl import Module, Signal, signed, unsigned
from amaranth.sim import Simulator
from hypothesis import given, settings
from hypothesis import strategies as st

from fbagen.fixed import qformat
from fbagen.fixed.qformat import Overflow, QFormat, Rounding
from fbagen.hdl import arith, dsp


def _evaluate(inp: Signal, outputs: dict, values) -> dict:
    """``{key: [output value for each input value]}`` of a combinational module."""
    m = Module()
    sigs = {}
    for key, expr in outputs.items():
        s = Signal(expr.shape(), name=f"o{len(sigs)}")
        m.d.comb += s.eq(expr)
        sigs[key] = s
    got = {k: [] for k in outputs}

    async def tb(ctx):
        for v in values:
            ctx.set(inp, v)
            for k, s in sigs.items():
                got[k].append(ctx.get(s))

    sim = Simulator(m)
    sim.add_testbench(tb)
    sim.run()
    return got


@pytest.mark.parametrize("shape", [signed(6), unsigned(5), signed(1)], ids=str)
def test_shift_round_matches_qformat(shape):
    a = Signal(shape, name="a")
    lo, hi = (-(1 << (shape.width - 1)), (1 << (shape.width - 1)) - 1) if shape.signed \
        else (0, (1 << shape.width) - 1)
    cases = list(itertools.product(Rounding, range(-2, shape.width + 3)))
    outs = {(r, s): arith.shift_round(arith.Bounded(a, lo, hi), s, r).value for r, s in cases}
    values = range(lo, hi + 1)
    got = _evaluate(a, outs, values)
    for (r, s), col in got.items():
        want = [qformat.shift_round(v, s, r) for v in values]
        assert col == want, (r, s)
        b = arith.shift_round(arith.Bounded(a, lo, hi), s, r)
        assert (b.lo, b.hi) == (min(want), max(want))       # the interval is exact


@pytest.mark.parametrize("fmt", [QFormat(3, 0), QFormat(2, 1), QFormat(4, 0, signed=False),
                                 QFormat(1, 0)], ids=str)
@pytest.mark.parametrize("mode", list(Overflow), ids=lambda m: m.value)
def test_overflow_matches_qformat(fmt, mode):
    a = Signal(signed(7), name="a")
    values = range(-64, 64)
    res, hit = arith.overflow(arith.Bounded(a, -64, 63), fmt, mode)
    got = _evaluate(a, {"v": res.value, "hit": hit}, values)
    want = [qformat.overflow(v, fmt, mode) for v in values]
    assert got["v"] == [w[0] for w in want]
    assert got["hit"] == [int(w[1]) for w in want]
    assert res.lo <= min(got["v"]) and max(got["v"]) <= res.hi


@pytest.mark.parametrize("bits", [3, 5])
def test_overflow_of_an_unsigned_word_matches_qformat(bits):
    """Saturating a non-negative word into a signed format: all-ones high bits do not fit."""
    a = Signal(unsigned(7), name="a")
    values = range(0, 128)
    fmt = QFormat(bits, 0)
    res, hit = arith.overflow(arith.Bounded(a, 0, 127), fmt, Overflow.SATURATE)
    got = _evaluate(a, {"v": res.value, "hit": hit}, values)
    want = [qformat.overflow(v, fmt, Overflow.SATURATE) for v in values]
    assert got["v"] == [w[0] for w in want]
    assert got["hit"] == [int(w[1]) for w in want]


def test_overflow_builds_no_comparator_when_the_interval_fits():
    a = Signal(signed(4))
    res, hit = arith.overflow(arith.Bounded(a, -3, 3), QFormat(3, 0), Overflow.SATURATE)
    assert res.value is a and hit.value == 0


@settings(max_examples=200, derandomize=True, database=None)
@given(st.integers(-2 ** 70, 2 ** 70), st.integers(0, 2 ** 70))
def test_shape_for_is_the_narrowest(lo, span):
    hi = lo + span
    shape = arith.shape_for(lo, hi)
    if shape.signed:
        assert -(1 << (shape.width - 1)) <= lo and hi < (1 << (shape.width - 1))
        assert lo < -(1 << (shape.width - 2)) or hi >= (1 << (shape.width - 2)) \
            or shape.width == 1
    else:
        assert lo >= 0 and hi < (1 << shape.width)
        assert shape.width == 1 or hi >= (1 << (shape.width - 1))


@pytest.mark.parametrize("c", [0, 1, -1, 8, -8, 3, -5, 131071, -131072])
def test_mul_const_is_exact(c):
    a = Signal(signed(5), name="a")
    b = arith.mul_const(arith.Bounded(a, -16, 15), c)
    got = _evaluate(a, {"p": b.value}, range(-16, 16))
    assert got["p"] == [c * v for v in range(-16, 16)]
    assert (b.lo, b.hi) == (min(got["p"]), max(got["p"]))


@pytest.mark.parametrize("width,coef", [(31, -1443955), (31, 1582466), (26, -79653),
                                        (26, 79653), (28, -3), (9, 12345), (26, -2)],
                         ids=str)
def test_split_product_is_exact(width, coef):
    """dsp.mul_const (chunks on the DSP ports, a LUT top chunk) is c * a, bit for bit."""
    a = Signal(signed(width), name="a")
    lo, hi = -(1 << (width - 1)), (1 << (width - 1)) - 1
    rng = random.Random(width * 7919 + coef)
    values = [lo, hi, 0, -1, 1] + [rng.randint(lo, hi) for _ in range(300)]
    p = dsp.mul_const(arith.Bounded(a, lo, hi), coef)
    got = _evaluate(a, {"p": p.value}, values)["p"]
    assert got == [coef * v for v in values]
    assert (p.lo, p.hi) == tuple(sorted((coef * lo, coef * hi)))
