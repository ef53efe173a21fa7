"""Exact discretisation with delay (paper eq. 6-9, Appendix A) for both holds."""

import numpy as np
import pytest
import scipy.integrate
from scipy.linalg import expm

from fbagen.model import (DelaySplit, Hold, augment, discretise, expm_integral,
                          first_augmentation, plant_from_tf, split_delay)
from fbagen.model.truth import truth_plant

T0 = 1e-5
PLANT = plant_from_tf(5.917e8, (1.0, 1700.0, 2.495e6))   # paper eq. (24)
A2, B2 = first_augmentation(PLANT)


def eig_expm(a):
    """``s -> exp(A s)`` by eigendecomposition: cheap per call, and a route
    independent of the block exponential under test (A must be diagonalisable)."""
    lam, v = np.linalg.eig(a)
    vinv = np.linalg.inv(v)
    return lambda s: ((v * np.exp(lam * s)) @ vinv).real


def model(ell, eps, hold):
    return discretise(PLANT, DelaySplit(ell, eps, T0), hold)


# ---------------------------------------------------------------- split_delay

@pytest.mark.parametrize("tau, ell, eps", [
    (10 * T0, 10, 0.0),                  # the paper: case 1
    (1 * T0, 1, 0.0),
    (10 * T0 * (1 + 1e-12), 10, 0.0),    # within 1e-9 samples of an integer: case 1
    (9.4 * T0, 10, 0.6 * T0),            # case 2: tau = l T0 - eps
    (0.25 * T0, 1, 0.75 * T0),           # less than one sample
    (3.5 * T0, 4, 0.5 * T0),
    ((3 + 1e-6) * T0, 4, (1 - 1e-6) * T0),
])
def test_split_delay(tau, ell, eps):
    d = split_delay(tau, T0)
    assert d.samples == ell
    assert d.eps == pytest.approx(eps, abs=1e-12 * T0)
    assert 0 <= d.eps < T0
    assert d.is_integer == (eps == 0.0)
    assert d.tau == pytest.approx(tau, rel=1e-9)


@pytest.mark.parametrize("tau", [0.0, -1e-6, -10 * T0, float("nan")])
def test_split_delay_rejects_non_positive(tau):
    with pytest.raises(ValueError, match="delay must be positive"):
        split_delay(tau, T0)


# ---------------------------------------------------------------- expm_integral

@pytest.mark.parametrize("t", [0.05, 0.7, 3.0])
@pytest.mark.parametrize("seed", [1, 2])
def test_expm_integral_matches_quadrature(t, seed):
    rng = np.random.default_rng(seed)
    n, m = 5, 2
    a = rng.normal(size=(n, n))
    a -= (np.max(np.linalg.eigvals(a).real) + 0.5) * np.eye(n)   # Hurwitz
    b = rng.normal(size=(n, m))
    phi, gam = expm_integral(a, b, t)
    ea = eig_expm(a)
    quad, err = scipy.integrate.quad_vec(lambda s: ea(s) @ b, 0.0, t,
                                         epsabs=1e-14, epsrel=1e-12)
    np.testing.assert_allclose(phi, expm(a * t), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(gam, quad, rtol=1e-10, atol=1e-12)
    # And the closed form for an invertible A: A^-1 (e^{At} - I) B.
    np.testing.assert_allclose(gam, np.linalg.solve(a, (phi - np.eye(n)) @ b),
                               rtol=1e-9, atol=1e-12)


def test_expm_integral_at_zero_time():
    phi, gam = expm_integral(A2, B2, 0.0)
    np.testing.assert_array_equal(phi, np.eye(3))
    np.testing.assert_array_equal(gam, np.zeros((3, 1)))


# ---------------------------------------------------------------- discretise

@pytest.mark.parametrize("eps", [0.0, 0.3 * T0, 0.999 * T0])
def test_ramp_model_matches_direct_integration(eps):
    """One period of the continuous model with U' = U_hat(k-l), then U_hat(k-l+1)."""
    ell = 3
    m = model(ell, eps, Hold.RAMP)
    np.testing.assert_allclose(m.a_hat, expm(A2 * T0), rtol=1e-13, atol=1e-15)
    u_old, u_new = 0.7, -1.9
    alpha0 = np.array([0.3, -20.0, 0.05])

    def u2(s):   # U2 = mu1' = -U'(t - tau): the old increment until T0 - eps
        return -(u_old if s < T0 - eps else u_new)

    ea = eig_expm(A2)
    forced, _ = scipy.integrate.quad_vec(lambda s: ea(T0 - s) @ B2[:, 0] * u2(s),
                                         0.0, T0, points=[T0 - eps] if eps else None,
                                         epsabs=1e-16, epsrel=1e-12)
    direct = m.a_hat @ alpha0 + forced
    taps_u = np.zeros(ell + 1)
    taps_u[ell], taps_u[ell - 1] = u_old, u_new
    model_next = m.a_hat @ alpha0 + np.einsum("dij,d->i", m.taps, taps_u)
    np.testing.assert_allclose(model_next, direct, rtol=1e-10, atol=1e-16)
    # Only taps l-1 and l are ever non-zero; over a period they add to -Gamma(T0).
    np.testing.assert_array_equal(m.taps[:ell - 1], 0.0)
    np.testing.assert_allclose(m.taps.sum(axis=0), -expm_integral(A2, B2, T0)[1],
                               rtol=1e-12, atol=1e-20)


@pytest.mark.parametrize("ell, eps", [(1, 0.0), (3, 0.0), (3, 0.4 * T0), (2, 0.95 * T0)])
def test_zoh_model_matches_truth_plant(ell, eps):
    """The ZOH design model is the truth plant, rewritten in increments.

    Truth: ``x(k+1) = phi x - gam_old U(k-l) - gam_new U(k-l+1)`` with held DAC
    levels. Model: impulses ``T0 U_hat`` at the DAC update instants. With ``F = 0``
    the model's ``mu1`` is minus the force the plant feels at the sample instant:
    ``U(k-l-1)`` in case 1 (the update of ``U(k-l)`` lands just after the
    sample), ``U(k-l)`` in case 2.
    """
    m = model(ell, eps, Hold.ZOH)
    truth = truth_plant(PLANT, ell * T0 - eps, T0)
    assert truth.delay.samples == ell and truth.delay.eps == pytest.approx(eps, abs=1e-20)
    rng = np.random.default_rng(7)
    k_max = 60
    uhat = rng.normal(size=k_max) * 1e3
    u = np.cumsum(T0 * uhat)                       # U(k) = U(k-1) + T0 U_hat(k)
    uh = lambda j: uhat[j] if j >= 0 else 0.0      # noqa: E731
    ul = lambda j: u[j] if j >= 0 else 0.0         # noqa: E731
    x = np.zeros(2)
    alpha = np.zeros(3)
    for k in range(k_max):
        lag = ell + 1 if eps == 0 else ell
        assert alpha[2] == pytest.approx(-ul(k - lag), abs=1e-12)
        np.testing.assert_allclose(alpha[:2], x, rtol=1e-9, atol=1e-12 * max(1, abs(x).max()))
        x = (truth.phi @ x - truth.gam_old[:, 0] * ul(k - ell)
             - truth.gam_new[:, 0] * ul(k - ell + 1))
        alpha = m.a_hat @ alpha + sum(m.taps[d][:, 0] * uh(k - d) for d in range(ell + 1))
    assert np.max(np.abs(x)) > 1e-3                 # the test exercised the plant


def _e_without_oldest_slot(aug):
    """``E``, ``G`` with the ``U_hat(k-l)`` slot (index 3n) removed, and its column."""
    e, g = aug.e, aug.g
    keep = [i for i in range(e.shape[0]) if i != 3]
    return e[np.ix_(keep, keep)], g[keep], e[:3, 3]


# Row scales of the delay taps: |Gamma(T0)| = [~T0^3/6M, ~T0^2/2M, T0] on X, X', mu1.
# The three rows differ by 8 orders of magnitude, so every error below is
# relative to its row's scale (buffer rows of E are 0/1 and keep scale 1).
ROW = np.abs(expm_integral(A2, B2, T0)[1][:, 0])


def _rel(diff):
    """Max error of an E/G difference (rows 0..2 are alpha2) or of a taps difference."""
    diff = np.abs(np.asarray(diff, float))
    if diff.ndim == 3:                       # taps: (l+1, 3, 1)
        return np.max(diff / ROW[None, :, None])
    if diff.shape[0] == 3:                   # a column of alpha2 rows
        return np.max(diff / ROW[:, None] if diff.ndim == 2 else diff / ROW)
    scale = np.ones(diff.shape[0])
    scale[:3] = ROW
    return np.max(diff / scale[:, None])


EPS_STEPS = T0 * np.array([1e-2, 5e-3, 2.5e-3, 1.25e-3])


def _assert_first_order(errors):
    """``errors`` for halving steps: all shrinking, each ratio 2 (O(eps))."""
    errors = np.asarray(errors)
    ratios = errors[:-1] / errors[1:]
    assert np.all(errors > 0)
    np.testing.assert_allclose(ratios, 2.0, rtol=0.02)
    return ratios


def test_case2_ramp_continuous_as_eps_to_zero():
    """Acceptance 6, ``eps -> 0``: ``tau = l T0 - eps`` approaches ``tau = l T0``.

    Both augmented models have the same state, so ``E`` and ``G`` are compared
    directly (``a_hat`` does not depend on ``eps``; the taps do).
    """
    ell = 10
    ref = augment(model(ell, 0.0, Hold.RAMP))
    errs = []
    for eps in EPS_STEPS:
        aug = augment(model(ell, eps, Hold.RAMP))
        errs.append(max(_rel(aug.e - ref.e), _rel(aug.g - ref.g)))
    _assert_first_order(errs)
    assert errs[-1] == pytest.approx(EPS_STEPS[-1] / T0, rel=0.02)   # error = eps/T0


def test_case2_ramp_continuous_as_eps_to_t0():
    """Acceptance 6, ``eps -> T0``: ``tau = l T0 - eps`` approaches ``(l-1) T0``.

    The (l-1)-sample model has one buffer slot fewer, so ``E`` cannot be
    compared entry by entry. As ``eps -> T0`` the tap on ``U_hat(k-l)`` goes to
    zero, so that slot feeds nothing but the shift register: it becomes an
    unobservable state, and deleting its row and column leaves the map from
    ``U_hat`` to ``alpha2`` unchanged. We check (a) that its column goes to zero,
    (b) that the remaining ``E``, ``G`` converge to those of the (l-1) model and
    (c) that the delay taps, the model's dynamics, converge with the (l-1) taps
    padded by a zero tap ``l``. All three errors must be O(T0 - eps).
    """
    ell = 10
    ref = augment(model(ell - 1, 0.0, Hold.RAMP))
    ref_taps = np.concatenate([ref.model.taps, np.zeros((1, 3, 1))])
    err_e, err_col, err_taps = [], [], []
    for delta in EPS_STEPS:
        aug = augment(model(ell, T0 - delta, Hold.RAMP))
        e, g, col = _e_without_oldest_slot(aug)
        assert e.shape == ref.e.shape
        err_e.append(max(_rel(e - ref.e), _rel(g - ref.g)))
        err_col.append(_rel(col))
        err_taps.append(_rel(aug.model.taps - ref_taps))
    for errs in (err_e, err_col, err_taps):
        _assert_first_order(errs)
        assert errs[-1] < 4 * EPS_STEPS[-1] / T0   # <= 3 (T0 - eps)/T0 on the X row


def test_case2_zoh_continuous_as_eps_to_t0():
    """ZOH, ``eps -> T0``: the update at ``(k+1) T0 - eps`` moves back to ``k T0``,
    just after sample ``k``, which is case 1 with ``l - 1`` samples: tap ``l-1``
    of the case-2 model approaches tap ``l-1`` of the (l-1) case-1 model.
    """
    ell = 10
    ref = model(ell - 1, 0.0, Hold.ZOH).taps[ell - 1]
    errs = [_rel(model(ell, T0 - d, Hold.ZOH).taps[ell - 1] - ref) for d in EPS_STEPS]
    _assert_first_order(errs)
    assert errs[-1] < 1e-2
    for d in EPS_STEPS:
        np.testing.assert_array_equal(model(ell, T0 - d, Hold.ZOH).taps[ell], 0.0)


def test_case2_zoh_jumps_as_eps_to_zero():
    """ZOH, ``eps -> 0``: a genuine jump, not a continuity failure.

    In case 2 the DAC update of ``U(k-l+1)`` happens at ``(k+1) T0 - eps``. As
    ``eps -> 0+`` it lands *just before* the sample ``k+1``, unpropagated, so
    tap ``l-1`` tends to ``-T0 B2`` (the whole step ``T0 U_hat`` appears in
    ``mu1(k+1)`` at once) and tap ``l`` is zero. Case 1 (``eps = 0``) defines the
    update to land *just after* the sample, so the same step is seen one sample
    later, propagated over a period: tap ``l`` is ``-T0 A_hat B2``. The limit
    of case 2 is therefore not case 1; it is the left limit at the sample.
    """
    ell = 10
    limit = -T0 * B2
    errs = [_rel(model(ell, e, Hold.ZOH).taps[ell - 1] - limit) for e in EPS_STEPS]
    _assert_first_order(errs)
    assert errs[-1] < 1e-2
    case1 = model(ell, 0.0, Hold.ZOH)
    np.testing.assert_allclose(case1.taps[ell], -T0 * expm(A2 * T0) @ B2, rtol=1e-14)
    np.testing.assert_array_equal(case1.taps[ell - 1], 0.0)
    near = model(ell, EPS_STEPS[-1], Hold.ZOH)
    # The jump: tap l-1 gains T0 B2 (a whole mu1 step) and tap l loses T0 A_hat B2.
    assert _rel(near.taps[ell - 1] - case1.taps[ell - 1]) > 0.99
    assert _rel(near.taps[ell] - case1.taps[ell]) > 0.99


# ---------------------------------------------------------------- augment

@pytest.mark.parametrize("hold", [Hold.RAMP, Hold.ZOH])
@pytest.mark.parametrize("ell, eps", [(1, 0.0), (4, 0.0), (4, 0.3 * T0), (10, 0.0)])
def test_augment_reproduces_the_delay_model(hold, ell, eps):
    """``Z(k+1) = E Z + G U_hat`` is the delay model with an explicit buffer."""
    m = model(ell, eps, hold)
    aug = augment(m)
    assert aug.n_state == 3 + ell
    assert len(aug.state_labels()) == aug.n_state
    assert aug.state_labels()[3] == f"Uhat(k-{ell})" and aug.state_labels()[-1] == "Uhat(k-1)"
    rng = np.random.default_rng(3)
    uhat = rng.normal(size=40)
    uh = lambda j: uhat[j] if j >= 0 else 0.0  # noqa: E731
    z = np.zeros(aug.n_state)
    alpha = np.zeros(3)
    for k in range(len(uhat)):
        np.testing.assert_allclose(z[:3], alpha, rtol=1e-12, atol=1e-18)
        np.testing.assert_array_equal(z[3:], [uh(k - d) for d in range(ell, 0, -1)])
        z = aug.e @ z + aug.g[:, 0] * uhat[k]
        alpha = m.a_hat @ alpha + sum(m.taps[d][:, 0] * uh(k - d) for d in range(ell + 1))
