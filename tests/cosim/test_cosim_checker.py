"""The checker can fail, and says exactly where.

Expected vectors come from the bit-true model's own closed-loop run of the
hardware design; the core replays its ADC codes.
"""

import dataclasses

import numpy as np
import pytest

from fbagen.cosim.check import Vectors, compare
from fbagen.cosim.front import replay
from fbagen.fixed.datapath import Dot
from fbagen.hdl.core import ControllerCore

SAMPLES = 300


@pytest.fixture(scope="module")
def run_vectors(support):
    run = support.hardware_run("square_2g5", SAMPLES)
    return Vectors.of(run.adc, run.dac, run.accel, run.flags, run.count)


def _flip(v: Vectors, field: str, sample: int, bit: int) -> Vectors:
    arr = getattr(v, field).copy()
    arr[sample] ^= 1 << bit
    return dataclasses.replace(v, **{field: arr})


def test_replay_of_the_bittrue_closed_loop_is_exact(hardware, arch, run_vectors):
    _, fd = hardware
    core = ControllerCore.from_design(fd, architecture=arch[0], lanes=arch[1])
    res = replay(core, run_vectors)
    assert res.bit_exact and res.comparison.first is None
    np.testing.assert_array_equal(res.trace.vectors.dac, run_vectors.dac)
    np.testing.assert_array_equal(res.trace.vectors.accel, run_vectors.accel)


@pytest.mark.parametrize("sample,bit", [(0, 0), (137, 5), (SAMPLES - 1, 19)])
def test_one_flipped_dac_bit_is_reported_at_its_sample(hardware, run_vectors, sample, bit):
    _, fd = hardware
    core = ControllerCore.from_design(fd)
    bad = _flip(run_vectors, "dac", sample, bit)
    res = replay(core, bad)
    c = res.comparison
    assert not res.bit_exact
    assert c.mismatches == 1 and c.per_node["dac (dac_data)"] == 1
    assert c.first.sample == sample and c.first.node == "dac (dac_data)"
    assert c.first.expected == bad.dac[sample] and c.first.got == run_vectors.dac[sample]
    assert str(c.first) == (f"sample {sample}: dac (dac_data) expected {bad.dac[sample]}, "
                            f"got {run_vectors.dac[sample]}")


def test_a_flag_mismatch_names_the_node(hardware, run_vectors):
    _, fd = hardware
    names = fd.datapath.saturating_ops()
    bad = _flip(run_vectors, "flags", 42, 3)
    c = compare(fd.datapath, bad, run_vectors)
    assert c.first.sample == 42 and c.first.node == f"status flags (bit 3: {names[3]})"
    assert c.mismatches == 1


def test_the_first_of_several_mismatches_is_reported(hardware, run_vectors):
    _, fd = hardware
    bad = _flip(_flip(run_vectors, "accel", 200, 2), "count", 90, 0)
    c = compare(fd.datapath, bad, run_vectors)
    assert (c.first.sample, c.first.node) == (90, "status count")
    assert c.mismatches == 2
    assert c.per_node == {"dac (dac_data)": 0, "accel (accel)": 1, "status flags": 0,
                          "status count": 1, "status lock": 0, "status lock_losses": 0}


def test_a_wrong_core_is_caught_at_its_first_wrong_sample(hardware, run_vectors):
    """A core built from a datapath with one coefficient off by one LSB fails the check."""
    _, fd = hardware
    dp = fd.datapath
    k = next(i for i, op in enumerate(dp.ops) if isinstance(op, Dot) and op.dst == "du")
    op = dp.ops[k]
    wrong = dataclasses.replace(op, coefs=(op.coefs[0] + 1,) + op.coefs[1:])
    core = ControllerCore(datapath=dataclasses.replace(dp, ops=dp.ops[:k] + (wrong,)
                                                       + dp.ops[k + 1:]))
    res = replay(core, run_vectors)
    assert not res.bit_exact
    first = res.comparison.first
    # Independently: the first sample at which the wrong model's DAC code differs.
    from fbagen.cosim.check import bittrue_vectors
    alt = bittrue_vectors(core.datapath, run_vectors.adc)
    diff = np.flatnonzero((alt.dac != run_vectors.dac) | (alt.accel != run_vectors.accel))
    assert first.sample == diff[0]


def test_compare_refuses_runs_that_are_not_comparable(hardware, run_vectors):
    _, fd = hardware
    other = _flip(run_vectors, "adc", 7, 0)
    with pytest.raises(ValueError) as exc:
        compare(fd.datapath, run_vectors, other)
    assert str(exc.value) == (f"the runs must share their ADC codes, not differ at sample 7 "
                              f"({run_vectors.adc[7]} vs {other.adc[7]})")
    short = Vectors.of(*(getattr(run_vectors, f)[:10] for f in
                         ("adc", "dac", "accel", "flags", "count")))
    with pytest.raises(ValueError) as exc:
        compare(fd.datapath, run_vectors, short)
    assert str(exc.value) == f"got must have {SAMPLES} samples like expected, not 10"
