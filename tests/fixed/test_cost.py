"""The DSP48E1 cost model: tiles per signed multiply, the splits, shifts for +-2**k."""

import pytest

from fbagen.fixed.cost import (PORT_A, PORT_B, mul_plan, odd_part, signed_width,
                               yosys_tiles)


@pytest.mark.parametrize("a,b,tiles", [(25, 18, 1), (18, 25, 1), (26, 18, 2), (31, 22, 4),
                                       (18, 22, 1), (48, 30, 4), (25, 19, 2)])
def test_yosys_tiles(a, b, tiles):
    """mul2dsp puts the wider operand on A and splits both (counts measured with Yosys)."""
    assert yosys_tiles(a, b) == tiles


def test_wide_operand_goes_to_the_port_that_needs_fewer_tiles():
    p = mul_plan(31, 22)       # A = coefficient, the node split 17 + 14 over B
    assert (p.tiles, p.port) == (2, PORT_B)
    assert [(c.lo, c.width, c.signed) for c in p.chunks] == [(0, 17, False), (17, 14, True)]


def test_a_two_bit_top_chunk_is_luts():
    p = mul_plan(26, 18)
    assert p.tiles == 1 and p.port == PORT_A
    assert [(c.width, c.dsp) for c in p.chunks] == [(24, True), (2, False)]


def test_four_tile_split_when_both_are_wide():
    assert mul_plan(48, 30).tiles == 4


@pytest.mark.parametrize("c", [1, -1, 2, -8, 1 << 20])
def test_powers_of_two_are_shifts(c):
    odd, _ = odd_part(c)
    assert mul_plan(31, signed_width(odd)).tiles == 0


def test_odd_part_and_width():
    assert odd_part(-1048576) == (-1, 20) and odd_part(12) == (3, 2) and odd_part(0) == (0, 0)
    assert [signed_width(v) for v in (0, 1, -1, 2, -2, 127, -128, 128)] == [1, 2, 1, 3, 2, 8, 8, 9]
    assert PORT_A == 25 and PORT_B == 18
