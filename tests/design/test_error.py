"""The one definition of the reading ``U(k - l)`` and its error ``e(k) = F(k) - U(k - l)``."""

import numpy as np
import pytest

from fbagen.design.error import aligned_reading, measurement_error
from fbagen.design.paper import PAPER_SINES, PAPER_SQUARES, paper_sine, paper_square


def test_the_reading_is_u_delayed_with_zeros_before_the_run():
    u = np.array([1.0, 2.0, 3.0, 4.0])
    assert aligned_reading(u, 2).tolist() == [0.0, 0.0, 1.0, 2.0]
    assert aligned_reading(u, 0).tolist() == u.tolist()       # no delay: U itself, not empty
    assert aligned_reading(u, 0) is not u
    assert aligned_reading(u, 9).tolist() == [0.0] * 4
    assert aligned_reading(u.reshape(-1, 1), 1)[:, 0].tolist() == [0.0, 1.0, 2.0, 3.0]


def test_the_error_starts_once_the_pipeline_is_full():
    f, u = np.array([5.0, 6.0, 7.0, 8.0]), np.array([1.0, 2.0, 3.0, 4.0])
    assert measurement_error(f, u, 1).tolist() == [5.0, 5.0, 5.0]
    assert measurement_error(f, u, 0).tolist() == [4.0, 4.0, 4.0, 4.0]
    # The same numbers as the reading under F, from sample l on.
    assert np.array_equal(measurement_error(f, u, 2), (f - aligned_reading(u, 2))[2:])


@pytest.mark.parametrize("ell", [-1, 1.5, True, None])
def test_a_delay_that_is_not_a_sample_count_is_refused(ell):
    with pytest.raises(ValueError, match="non-negative whole number of samples"):
        aligned_reading(np.zeros(3), ell)


def test_f_and_u_of_two_lengths_are_refused():
    with pytest.raises(ValueError, match="one length, not 3 and 2"):
        measurement_error(np.zeros(3), np.zeros(2), 1)


def test_the_paper_scenarios():
    assert PAPER_SQUARES == (0.5, 2.5) and PAPER_SINES == (25.0, 200.0, 500.0)
    sq = paper_square(2.5, "g")
    assert (sq.name, sq.kind, sq.duration_s, sq.amplitude, sq.frequency_hz) == \
        ("square 2.5 g", "square", 0.2, 2.5, 10.0)
    s = paper_sine(200.0)
    assert (s.name, s.duration_s, s.amplitude) == ("sine 200 Hz", 4.0 / 200.0 + 0.01, 1.0)
