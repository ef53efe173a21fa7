"""The Pareto plot's point labels and rounding (small, no design)."""

import numpy as np

from fbagen.sweep.output import _significant, pareto_mask, point_label


def test_point_label_names_each_parameter_by_its_last_key_part():
    label = point_label({"set:mpc.q_state": [6.0e7, 0.0, 1.5e6],
                         "set:observer.mu_step_std": 0.1, "set:observer.mode": "kalman"})
    assert label == "q_state 6e+07, mu_step_std 0.1, mode kalman"


def test_rounding_noise_does_not_make_a_case_pareto_optimal():
    # the second case is worse in bandwidth, better only by rounding noise in the floor
    points = np.array([[994.0, -0.010767837852288601], [907.2, -0.010767837852288464]])
    np.testing.assert_array_equal(pareto_mask(points), [True, True])
    np.testing.assert_array_equal(pareto_mask(_significant(points, 4)), [True, False])
