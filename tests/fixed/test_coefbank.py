"""The runtime coefficient set and its register map."""

import zlib

import pytest

from fbagen.fixed.bittrue import BitTrue
from fbagen.fixed.coefbank import (ACTIVE_BASE, MAX_SLOTS, SHADOW_BASE, Register,
                                   active_address, coefficient_slots, coefficients,
                                   set_id, set_words, shadow_address, with_coefficients)
from fbagen.fixed.datapath import Dot


@pytest.fixture(scope="module")
def dp(hw):
    return hw[2].datapath


def test_slots_follow_operation_then_term_order(dp):
    slots = coefficient_slots(dp)
    updates = dict(dp.updates)
    structural = {updates[d] for d, _, _ in dp.differences}
    assert structural, "the hardware example has a difference state"
    dots = [(k, op) for k, op in enumerate(dp.ops)
            if isinstance(op, Dot) and op.dst not in structural]
    assert len(slots) == sum(len(op.coefs) for _, op in dots)
    assert [(s.op, s.term) for s in slots] == [(k, t) for k, op in dots
                                                for t in range(len(op.coefs))]
    assert [s.index for s in slots] == list(range(len(slots)))
    assert all(s.bits == dp.ops[s.op].coef_bits for s in slots)
    # The difference state's update keeps its +-1 coefficients as constants.
    assert not {s.dst for s in slots} & structural


def test_with_coefficients_round_trips_and_keeps_formats(dp):
    values = coefficients(dp)
    assert with_coefficients(dp, values).ops == dp.ops
    changed = list(values)
    changed[0] += 1
    dp2 = with_coefficients(dp, changed)
    assert coefficients(dp2) == tuple(changed)
    assert dp2.nodes == dp.nodes and dp2.updates == dp.updates
    # The set drives the bit-true model.
    a, b = BitTrue(dp), BitTrue(dp2)
    outs = [(a.step(c), b.step(c)) for c in [0, 1000, -1000, 5000] * 20]
    assert any(x != y for x, y in outs)


def test_with_coefficients_refuses_a_code_that_does_not_fit(dp):
    slot = coefficient_slots(dp)[0]
    values = list(coefficients(dp))
    values[0] = slot.max_code + 1
    with pytest.raises(ValueError, match=rf"^coefficient 0 \({slot.dst} <- {slot.src}\) must fit "
                                         rf"{slot.bits} signed bits, not {slot.max_code + 1}$"):
        with_coefficients(dp, values)


def test_with_coefficients_refuses_the_wrong_length(dp):
    n = len(coefficient_slots(dp))
    with pytest.raises(ValueError, match=rf"^a coefficient set must have {n} codes, not 1$"):
        with_coefficients(dp, [0])


def test_register_map_addresses():
    assert shadow_address(0) == SHADOW_BASE and active_address(2) == ACTIVE_BASE + 8
    assert max(Register) < SHADOW_BASE
    assert MAX_SLOTS == 256


def test_set_id_is_the_crc32_of_the_little_endian_words():
    assert set_words([-1, 2]) == (0xFFFF_FFFF, 2)
    assert set_id([-1, 2]) == zlib.crc32(bytes([255] * 4 + [2, 0, 0, 0]))
