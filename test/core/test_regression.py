from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tirefriction_ros.core.regression import (
    KCutCurve,
    RecursiveSlipSlope,
    fit_kiencke_dai,
    fit_slip_slope,
    kiencke_dai_curve,
)


def noisy_event(rng: np.random.Generator, n: int = 300, k: float = 28.0,
                delta: float = 0.003) -> tuple[np.ndarray, np.ndarray]:
    mu = -np.linspace(0.0, 0.8, n) + rng.normal(0.0, 0.03, n)
    s = mu / k + delta + rng.normal(0.0, 0.002, n)
    return mu, s


def test_batch_fit_recovers_an_exact_line() -> None:
    mu = -np.linspace(0.0, 0.5, 40)
    fit = fit_slip_slope(mu, mu / 31.0 - 0.004)
    np.testing.assert_allclose([fit.k, fit.delta], [31.0, -0.004], rtol=1e-10)
    assert fit.n == 40 and fit.mu_cut == pytest.approx(0.5)


def test_batch_fit_with_mu_cut_uses_the_prefix_before_the_first_exceedance() -> None:
    mu = np.array([0.0, -0.1, -0.2, -0.35, -0.1, -0.45, -0.3])
    s = mu / 20.0
    s[5:] += 1.0  # corrupt everything from the first |mu| > 0.4 on
    fit = fit_slip_slope(mu, s, mu_cut=0.4)
    assert fit.n == 5 and fit.mu_cut == pytest.approx(0.35)
    np.testing.assert_allclose(fit.k, 20.0, rtol=1e-10)


def test_degenerate_fits_have_no_slope() -> None:
    assert math.isnan(fit_slip_slope([0.1, 0.1, 0.1], [0.0, 0.1, 0.2]).k)
    assert math.isnan(fit_slip_slope([0.1], [0.0]).k)
    # slip falling as mu rises in magnitude the wrong way: no positive slope
    assert not fit_slip_slope([0.0, -0.1, -0.2], [0.0, 0.01, 0.02]).valid


def test_batch_fit_checks_its_input() -> None:
    with pytest.raises(ValueError, match='one length'):
        fit_slip_slope([0.1, 0.2], [0.1])
    with pytest.raises(ValueError, match='NaN'):
        fit_slip_slope([0.1, np.nan], [0.1, 0.2])


def test_rls_without_forgetting_equals_batch_least_squares() -> None:
    rng = np.random.default_rng(2003)
    mu, s = noisy_event(rng)
    rls = RecursiveSlipSlope(forgetting=1.0, initial_covariance=1e9)
    for m, y in zip(mu, s, strict=True):
        rls.update(m, y)
    batch = fit_slip_slope(mu, s)
    recursive = rls.estimate()
    np.testing.assert_allclose([recursive.k, recursive.delta], [batch.k, batch.delta],
                               rtol=1e-6, err_msg='RLS (lambda = 1) vs batch LS')
    assert recursive.n == batch.n


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.floats(10.0, 80.0), n=st.integers(20, 400))
def test_rls_equals_batch_for_any_event(seed: int, k: float, n: int) -> None:
    mu, s = noisy_event(np.random.default_rng(seed), n=n, k=k)
    rls = RecursiveSlipSlope(1.0, 1e9)
    for m, y in zip(mu, s, strict=True):
        rls.update(m, y)
    batch = fit_slip_slope(mu, s)
    np.testing.assert_allclose(1 / rls.estimate().k, 1 / batch.k, rtol=1e-5, atol=1e-9)


def test_rls_with_forgetting_tracks_a_change_of_slope() -> None:
    mu = -np.tile(np.linspace(0.0, 0.4, 50), 8)
    s = np.where(np.arange(mu.size) < 200, mu / 40.0, mu / 20.0)
    remembering, forgetting = RecursiveSlipSlope(1.0), RecursiveSlipSlope(0.95)
    for m, y in zip(mu, s, strict=True):
        remembering.update(m, y)
        forgetting.update(m, y)
    assert forgetting.estimate().k == pytest.approx(20.0, rel=1e-3)
    assert remembering.estimate().k > 25.0


def test_rls_covariance_stays_symmetric_positive_definite() -> None:
    rng = np.random.default_rng(5)
    mu, s = noisy_event(rng, n=2000)
    rls = RecursiveSlipSlope(0.98, 1e6)
    for m, y in zip(mu, s, strict=True):
        rls.update(m, y)
    np.testing.assert_array_equal(rls.covariance, rls.covariance.T)
    assert np.all(np.linalg.eigvalsh(rls.covariance) > 0)


def test_rls_refuses_bad_settings() -> None:
    with pytest.raises(ValueError, match='forgetting'):
        RecursiveSlipSlope(1.5)
    with pytest.raises(ValueError, match='initial_covariance'):
        RecursiveSlipSlope(1.0, 0.0)


def test_k_cut_curve_lookup() -> None:
    curve = KCutCurve(np.array([0.1, 0.2, 0.4]), np.array([50.0, 30.0, 25.0]),
                      np.array([0.0, 0.001, 0.002]), np.array([10, 20, 40]))
    assert curve.fit_at(0.3).k == 30.0 and curve.fit_at(0.3).n == 20
    assert curve.fit_at(0.4).k == 25.0
    assert math.isnan(curve.fit_at(0.05).k)


def test_kiencke_dai_recovers_its_own_curve() -> None:
    s = -np.linspace(0.0, 0.3, 60)
    mu = kiencke_dai_curve(s, 30.0, 400.0, 10.0)
    fit = fit_kiencke_dai(mu, s, 30.0)
    np.testing.assert_allclose([fit.c1, fit.c2], [400.0, 10.0], rtol=1e-9)
    # peak at s* = -1/sqrt(c1), mu* = k0 / (2 sqrt(c1) - c2) = 30 / 30
    np.testing.assert_allclose([fit.slip_at_peak, fit.mu_max], [-0.05, 1.0], rtol=1e-3)


def test_kiencke_dai_fit_to_low_demand_puts_the_peak_near_the_data() -> None:
    # the paper's limitation of Eq. 5: a fit to the low-slip part underestimates mu_max
    rng = np.random.default_rng(8)
    s_true = -np.linspace(0.0, 0.2, 400)
    mu_true = kiencke_dai_curve(s_true, 30.0, 400.0, 10.0)
    low = np.abs(mu_true) <= 0.3
    s_noisy = s_true[low] + rng.normal(0.0, 0.001, low.sum())
    fit = fit_kiencke_dai(mu_true[low], s_noisy, 30.0)
    assert fit.mu_max < 0.8


def test_kiencke_dai_checks_its_input() -> None:
    with pytest.raises(ValueError, match='at least 3'):
        fit_kiencke_dai([0.1, 0.2], [0.01, 0.02], 30.0)
    with pytest.raises(ValueError, match='k0'):
        fit_kiencke_dai([0.1, 0.2, 0.3], [0.01, 0.02, 0.03], 0.0)


def test_slope_std_counts_correlated_regressor_noise() -> None:
    from scipy.signal import lfilter

    from tirefriction_ros.core.regression import slip_slope_std

    rng = np.random.default_rng(2024)
    lag = 21
    n = 300
    true_mu = -np.linspace(0.02, 0.4, n)
    slopes, stated, naive = [], [], []
    for _ in range(300):
        # mu is measured: its noise is smoothed over the differentiator window
        noise = lfilter(np.ones(lag) / lag, [1.0], rng.normal(0.0, 0.05, n + lag))[lag:]
        mu = true_mu + noise
        s = true_mu / 30.0 + rng.normal(0.0, 2e-4, n)
        slopes.append(fit_slip_slope(mu, s).k)
        stated.append(slip_slope_std(mu, s, lag))
        naive.append(slip_slope_std(mu, s, 0))
    spread = float(np.std(slopes))
    np.testing.assert_allclose(np.mean(stated), spread, rtol=0.3,
                               err_msg='k_std with the correlation matches the spread of k')
    assert np.mean(naive) < 0.6 * spread, 'white-noise formula is overconfident'


def test_curvature_fit_recovers_the_brush_models_mu_max_whatever_its_stiffness() -> None:
    """b/a of the second-order fit tells mu_max, not the stiffness (brush model, Eq. 8)."""
    from tirefriction_ros.core.regression import fit_slip_curvature
    from tirefriction_ros.sim.tires import BrushTire, brush_slip

    mu_cut = 0.4
    by_stiffness = []
    for stiffness in (25.0, 40.0, 80.0):
        ratios = []
        for mu_max in (0.6, 1.0):
            tire = BrushTire(mu_max, stiffness)
            s1 = -np.linspace(0.0, 0.5, 20001) ** 2
            s = s1 / (1.0 - s1)  # Eq. 4 slip from the brush slip s1 = s/(1+s)
            np.testing.assert_allclose(brush_slip(s), s1, rtol=1e-9, atol=1e-12)
            mu = tire.mu(s)
            keep = np.abs(mu) <= mu_cut
            fit = fit_slip_curvature(mu[keep], s[keep], 0)
            ratios.append(fit.curvature / fit.compliance)
        wet, dry = ratios
        # up to mu_cut the higher-order terms add to b; 1/(3 mu_max) is the small-mu limit
        assert 0.9 < wet < 1.4 and 0.3 < dry < 0.6 and wet > 2 * dry, (stiffness, ratios)
        by_stiffness.append(ratios)
    # a stiffer tyre of the same road bends the same: within 10 % over a 3.2x stiffness range
    spread = np.ptp(by_stiffness, axis=0) / np.mean(by_stiffness, axis=0)
    assert np.all(spread < 0.1), spread


def test_curvature_fit_covariance_matches_the_spread_over_noise_draws() -> None:
    from tirefriction_ros.core.regression import fit_slip_curvature

    rng = np.random.default_rng(3)
    mu = -np.linspace(0.02, 0.4, 200)
    fits = [fit_slip_curvature(mu, -(np.abs(mu) / 30 + mu**2 / 90)
                               + rng.normal(0.0, 2e-4, mu.size), 0) for _ in range(300)]
    spread = np.std([f.curvature for f in fits])
    claimed = np.sqrt(np.mean([f.cov[2] for f in fits]))
    assert 0.8 < claimed / spread < 1.25, (claimed, spread)
    assert not fit_slip_curvature([0.1, 0.2, 0.3], [0.01, 0.02, 0.03], 0).valid


def test_the_secant_curvature_is_the_brush_models_bend() -> None:
    from tirefriction_ros.core.regression import fit_slip_curvature, secant_curvature

    # to first order b/a = 1/(3 mu_max)
    np.testing.assert_allclose(secant_curvature([0.6, 1.0], 1e-3), [1 / 1.8, 1 / 3], rtol=2e-3)
    # the gap between the surfaces widens as mu_cut nears the lower mu_max
    ratios = [float(np.divide(*secant_curvature([0.6, 1.0], c))) for c in (0.1, 0.2, 0.3, 0.4)]
    assert all(a < b for a, b in itertools.pairwise(ratios))
    assert 1.6 < ratios[0] < ratios[-1] < 3.0
    # a brush curve with any stiffness, fitted as a braking is, gives the same b/a
    mu = np.linspace(0.0, 0.4, 300)
    slip = 3.0 * 0.6 * (1.0 - np.cbrt(1.0 - mu / 0.6)) / 25.0
    fit = fit_slip_curvature(-mu, -slip, 0)
    assert fit.curvature / fit.compliance == pytest.approx(secant_curvature([0.6], 0.4)[0],
                                                           rel=0.02)
    with pytest.raises(ValueError, match='positive'):
        secant_curvature([0.6, -1.0], 0.4)
    with pytest.raises(ValueError, match='positive'):
        secant_curvature([0.6, 1.0], 0.0)
