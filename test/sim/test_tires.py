"""Tire models of the simulator: the brush model of Eq. (8) and the secant effect."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.integrate import quad

from tirefriction_ros.sim.errors import ScenarioError
from tirefriction_ros.sim.tires import (
    BrushTire,
    BurckhardtTire,
    MagicFormulaTire,
    brush_mu,
    brush_slip,
    make_tire,
    secant_slope,
)

# one-sided finite-difference step; the truncation error of the slope is
# O(h * curvature) ~ 3 theta^2 h / mu0 ~ 1e-4 relative for theta = 10, far below rtol
H = 1e-7
MU0S = (0.3, 0.6, 1.0, 1.5)
THETA = 10.0


def brush_by_integration(s1: float, theta: float, mu0: float) -> float:
    """Eq. (8) derived anew: integrate the bristle forces over a parabolic patch.

    Unit contact half-length and unit normal force. The pressure per unit
    length, entering at xi = 0 and leaving at xi = 2, is q = 3/4 xi (2 - xi);
    the bristle force per length is c_p |s1| xi with c_p = 3 theta / 2, so that
    full adhesion gives 3 theta s1. A bristle slides where its elastic force
    would exceed mu0 q.
    """
    cp = 1.5 * theta

    def integrand(xi: float) -> float:
        return min(cp * abs(s1) * xi, mu0 * 0.75 * xi * (2.0 - xi))

    xi_slide = max(0.0, 2.0 * (1.0 - theta * abs(s1) / mu0))
    value, _ = quad(integrand, 0.0, 2.0, points=[xi_slide], epsabs=1e-13, epsrel=1e-12)
    return float(np.sign(s1) * value)


# ---------------------------------------------------------------- brush model, Eq. 8


@pytest.mark.parametrize('mu0', MU0S)
def test_brush_initial_slope_is_3_theta_for_any_road(mu0: float) -> None:
    forward = float(brush_mu(H, THETA, mu0)) / H
    backward = -float(brush_mu(-H, THETA, mu0)) / H
    assert_allclose(forward, 3 * THETA, rtol=1e-5, err_msg=f'forward slope, mu0={mu0}')
    assert_allclose(backward, 3 * THETA, rtol=1e-5, err_msg=f'backward slope, mu0={mu0}')


def test_brush_nonlinear_terms_depend_on_the_road() -> None:
    s1 = 0.03  # moderate: 30 % of the saturation slip on the wet road
    wet, dry = float(brush_mu(s1, THETA, 0.6)), float(brush_mu(s1, THETA, 1.0))
    linear = 3 * THETA * s1
    assert wet < dry < linear, f'wet {wet}, dry {dry}, linear term {linear}'
    assert (dry - wet) / dry > 0.1, f'wet {wet} and dry {dry} should differ by > 10 %'
    # closed form of the two road-dependent terms
    for mu0, got in ((0.6, wet), (1.0, dry)):
        expected = linear - 3 * THETA**2 * s1**2 / mu0 + THETA**3 * s1**3 / mu0**2
        assert_allclose(got, expected, rtol=1e-12, err_msg=f'Eq. 8 at s1={s1}, mu0={mu0}')


@pytest.mark.parametrize('mu0', MU0S)
def test_brush_matches_bristle_integration(mu0: float) -> None:
    s_sat = mu0 / THETA
    for s1 in np.array([-1.3, -0.7, -0.31, -0.05, 0.02, 0.25, 0.5, 0.77, 0.999, 1.4]) * s_sat:
        assert_allclose(
            float(brush_mu(s1, THETA, mu0)), brush_by_integration(s1, THETA, mu0),
            rtol=1e-9, atol=1e-12, err_msg=f'Eq. 8 vs brush integration, s1={s1}, mu0={mu0}',
        )


@pytest.mark.parametrize('mu0', MU0S)
def test_brush_continuous_and_flat_at_saturation(mu0: float) -> None:
    s_sat = mu0 / THETA
    for sign in (1.0, -1.0):
        inside = float(brush_mu(sign * s_sat * (1 - 1e-9), THETA, mu0))
        at = float(brush_mu(sign * s_sat, THETA, mu0))
        assert_allclose(inside, sign * mu0, rtol=1e-12, err_msg=f'value just inside, {sign}')
        assert_allclose(at, sign * mu0, rtol=1e-15, err_msg=f'value at saturation, {sign}')
        # d mu / d s1 = 3 theta (1 - theta |s1| / mu0)^2 vanishes at the edge
        h = 1e-4 * s_sat
        slope_in = (at - float(brush_mu(sign * (s_sat - h), THETA, mu0))) / (sign * h)
        assert abs(slope_in) < 1e-6 * 3 * THETA, f'slope inside the edge {slope_in}, {sign}'
        beyond = brush_mu(sign * s_sat * np.array([1.0 + 1e-9, 1.5, 10.0, 1e6]), THETA, mu0)
        assert_array_equal(beyond, sign * mu0, err_msg=f'saturated beyond the edge, {sign}')


def test_brush_is_odd() -> None:
    rng = np.random.default_rng(8)
    s1 = rng.uniform(-0.3, 0.3, 500)
    for mu0 in MU0S:
        assert_allclose(
            brush_mu(-s1, THETA, mu0), -brush_mu(s1, THETA, mu0), rtol=1e-14, atol=1e-15,
            err_msg=f'oddness, mu0={mu0}',
        )
    assert float(brush_mu(0.0, THETA, 1.0)) == 0.0


def test_brush_slip_mapping() -> None:
    s = np.array([-0.9, -0.5, -0.1, -1e-3, 0.0, 1e-3, 0.2, 0.9])
    expected = np.where(s < 0, s / (1 + s), s)
    assert_allclose(brush_slip(s), expected, rtol=1e-15, err_msg='s/(1+s) braking, s traction')
    # r omega = v (1 + s) when braking, so s1 = (r omega - v) / (r omega) = s / (1 + s)
    v, omega_r = 20.0, 17.0
    s_eq4 = (omega_r - v) / v
    assert_allclose(float(brush_slip(s_eq4)), (omega_r - v) / omega_r, rtol=1e-14)
    # towards lock s1 falls without bound, but stays finite at lock itself
    approach = brush_slip(-1.0 + np.logspace(-1, -9, 9))
    assert np.all(np.diff(approach) < 0), f'not falling towards lock: {approach}'
    locked = float(brush_slip(-1.0))
    assert np.isfinite(locked) and locked < -1e11, f'brush slip at lock {locked}'
    assert float(BrushTire(0.8, 30.0).mu(-1.0)) == -0.8


# ---------------------------------------------------------------- the three tire models

TIRES = [
    BrushTire(1.0, 30.0),
    BrushTire(0.5, 22.0),
    MagicFormulaTire(1.0, 30.0),
    MagicFormulaTire(0.6, 18.0, shape=1.4, curvature=-0.5),
    BurckhardtTire(),
    BurckhardtTire(0.86, 33.8, 0.35),  # wet asphalt
]
SLIP = np.concatenate([-np.linspace(1.0, 0.0, 200_001), np.linspace(0.0, 1.0, 200_001)[1:]])


@pytest.mark.parametrize('tire', TIRES, ids=repr)
def test_peak_equals_mu_max(tire: BrushTire | MagicFormulaTire | BurckhardtTire) -> None:
    mu = tire.mu(SLIP)
    assert_allclose(mu.max(), tire.mu_max, rtol=1e-3, err_msg=f'traction peak of {tire}')
    assert_allclose(-mu.min(), tire.mu_max, rtol=1e-3, err_msg=f'braking peak of {tire}')
    assert np.abs(mu).max() <= tire.mu_max * (1 + 1e-12), f'{tire} exceeds its mu_max'


def test_burckhardt_peak_location() -> None:
    tire = BurckhardtTire()
    s_peak = np.log(tire.c1 * tire.c2 / tire.c3) / tire.c2
    found = SLIP[np.argmax(tire.mu(SLIP))]
    assert_allclose(found, s_peak, atol=1e-5, err_msg='Burckhardt peak slip')


@pytest.mark.parametrize('tire', TIRES, ids=repr)
def test_initial_slope_equals_stiffness(
    tire: BrushTire | MagicFormulaTire | BurckhardtTire,
) -> None:
    central = float(tire.mu(H) - tire.mu(-H)) / (2 * H)
    assert_allclose(central, tire.stiffness, rtol=1e-5, err_msg=f'initial slope of {tire}')


def mirror(tire: BrushTire | MagicFormulaTire | BurckhardtTire, s: np.ndarray) -> np.ndarray:
    """The braking slip whose curve point mirrors traction slip ``s``.

    The brush model is odd in the brush slip s1, not in the slip of Eq. (4):
    braking at s1 = -x is s = -x / (1 + x). The other models are odd in s.
    """
    return -s / (1.0 + s) if isinstance(tire, BrushTire) else -s


@pytest.mark.parametrize('tire', TIRES, ids=repr)
def test_tire_is_odd(tire: BrushTire | MagicFormulaTire | BurckhardtTire) -> None:
    rng = np.random.default_rng(11)
    s = rng.uniform(0.0, 1.0, 1000)
    assert_allclose(tire.mu(mirror(tire, s)), -tire.mu(s), rtol=1e-13, atol=1e-15,
                    err_msg=f'{tire}')
    assert float(tire.mu(0.0)) == 0.0


def test_brush_tire_is_not_odd_in_eq4_slip() -> None:
    # the same |s| brakes harder than it drives: |s1| = |s| / (1 - |s|) > |s|
    tire = BrushTire(1.0, 30.0)
    assert -float(tire.mu(-0.02)) > float(tire.mu(0.02))
    assert_allclose(-float(tire.mu(-0.02)), float(brush_mu(0.02 / 0.98, 10.0, 1.0)), rtol=1e-14)


@pytest.mark.parametrize('tire', TIRES, ids=repr)
@pytest.mark.parametrize('side', [1.0, -1.0], ids=['traction', 'braking'])
def test_tire_rises_monotonically_up_to_the_peak(
    tire: BrushTire | MagicFormulaTire | BurckhardtTire, side: float
) -> None:
    s = side * np.linspace(0.0, 1.0, 200_001)
    demand = side * tire.mu(s)
    peak = int(np.argmax(demand >= demand.max() * (1 - 1e-12)))
    assert peak > 100, f'{tire}, side {side}: peak too close to 0 for the grid'
    assert np.all(np.diff(demand[: peak + 1]) > 0), f'{tire}, side {side}: not rising'


def test_brush_tire_is_eq8_with_theta_from_stiffness() -> None:
    tire = BrushTire(0.7, 27.0)
    s = np.linspace(-0.9, 0.9, 181)
    assert_allclose(
        tire.mu(s), brush_mu(brush_slip(s), 9.0, 0.7), rtol=1e-15, err_msg='theta = k / 3'
    )


@pytest.mark.parametrize(
    ('build', 'match'),
    [
        (lambda: BrushTire(0.0, 30.0), 'mu_max'),
        (lambda: BrushTire(1.0, -1.0), 'stiffness'),
        (lambda: MagicFormulaTire(1.0, 30.0, shape=0.0), 'shape'),
        (lambda: MagicFormulaTire(1.0, 30.0, curvature=1.0), 'curvature'),
        (lambda: BurckhardtTire(c1=-1.0), 'c1'),
        (lambda: BurckhardtTire(c2=0.0), 'c2'),
    ],
)
def test_invalid_tire_parameters(build: object, match: str) -> None:
    with pytest.raises(ScenarioError, match=match):
        build()  # type: ignore[operator]


# ---------------------------------------------------------------- make_tire


@pytest.mark.parametrize(
    'model',
    [
        'brush',
        'magic_formula',
        'burckhardt',
    ],
)
@pytest.mark.parametrize(('mu_max', 'stiffness'), [(1.0, 30.0), (0.6, 24.0)])
def test_make_tire_has_the_requested_peak_and_slope(
    model: str, mu_max: float, stiffness: float
) -> None:
    tire = make_tire(model, mu_max, stiffness)
    case = f'{model}, mu_max={mu_max}, stiffness={stiffness}'
    mu = tire.mu(SLIP)
    assert_allclose(mu.max(), mu_max, rtol=1e-3, err_msg=f'peak on the grid, {case}')
    assert_allclose(tire.mu_max, mu_max, rtol=1e-9, err_msg=f'mu_max property, {case}')
    slope = float(tire.mu(H) - tire.mu(-H)) / (2 * H)
    assert_allclose(slope, stiffness, rtol=1e-3, err_msg=f'initial slope, {case}')


def test_make_tire_unknown_model() -> None:
    with pytest.raises(ScenarioError, match=r"tire model .* got 'pacejka96'"):
        make_tire('pacejka96', 1.0, 30.0)


# ---------------------------------------------------------------- secant effect, Sec. 3.1


def brush_inverse_fit(mu0: float, stiffness: float, mu_cut: float, n: int = 2001) -> float:
    """Slope fitted to the analytic inverse of Eq. (8), by numpy's polyfit."""
    theta = stiffness / 3.0
    mu = -np.linspace(0.0, mu_cut, n)
    # |mu| = mu0 (1 - (1 - theta |s1| / mu0)^3), inverted; then s = s1 / (1 - s1) for s1 < 0
    s1 = -(mu0 / theta) * (1.0 - np.cbrt(1.0 - np.abs(mu) / mu0))
    s = s1 / (1.0 - s1)
    inverse_k, _ = np.polyfit(mu, s, 1)
    return float(1.0 / inverse_k)


@pytest.mark.parametrize('mu0', [0.6, 1.0])
@pytest.mark.parametrize('mu_cut', [0.2, 0.4])
def test_secant_slope_matches_analytic_inverse(mu0: float, mu_cut: float) -> None:
    got = secant_slope(BrushTire(mu0, 28.0), mu_cut)
    assert_allclose(got, brush_inverse_fit(mu0, 28.0, mu_cut), rtol=1e-5,
                    err_msg=f'mu0={mu0}, mu_cut={mu_cut}')


@pytest.mark.parametrize('stiffness', [24.0, 28.0, 34.0])
def test_secant_effect_paper_anchor(stiffness: float) -> None:
    # same tire stiffness, roads of mu_max 0.6 and 1.0, fitted over |mu| < 0.4:
    # the paper finds 21.8 vs 24.3, more than 10 % apart
    wet = secant_slope(BrushTire(0.6, stiffness), 0.4)
    dry = secant_slope(BrushTire(1.0, stiffness), 0.4)
    assert (dry - wet) / dry > 0.10, f'k={stiffness}: wet {wet:.2f}, dry {dry:.2f}'
    assert wet < dry < stiffness, f'k={stiffness}: wet {wet:.2f}, dry {dry:.2f} vs tangent'


def test_secant_effect_grows_with_mu_cut() -> None:
    cuts = [0.1, 0.2, 0.3, 0.4, 0.5]
    diff = [
        1.0 - secant_slope(BrushTire(0.6, 30.0), c) / secant_slope(BrushTire(1.0, 30.0), c)
        for c in cuts
    ]
    assert np.all(np.diff(diff) > 0), f'relative difference by mu_cut {cuts}: {diff}'
    assert diff[0] > 0, f'already separated at mu_cut 0.1: {diff[0]}'


@pytest.mark.parametrize('tire', TIRES, ids=repr)
def test_secant_slope_lies_between_secant_and_tangent(
    tire: BrushTire | MagicFormulaTire | BurckhardtTire,
) -> None:
    mu_cut = 0.4 * tire.mu_max
    k = secant_slope(tire, mu_cut)
    # slip where the braking curve reaches -mu_cut, by bisection on the rising branch
    lo, hi = 0.0, float(SLIP[np.argmin(tire.mu(SLIP))])
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if float(tire.mu(mid)) > -mu_cut else (lo, mid)
    chord = mu_cut / -lo
    assert chord < k < tire.stiffness, f'{tire}: chord {chord}, fit {k}, tangent'


def test_secant_slope_tends_to_the_tangent_at_low_demand() -> None:
    tire = BrushTire(1.0, 30.0)
    assert_allclose(secant_slope(tire, 0.005), 30.0, rtol=5e-3, err_msg='mu_cut 0.005')


@pytest.mark.parametrize('mu_cut', [0.6, 0.8, 0.0, -0.2])
def test_secant_slope_rejects_mu_cut_outside_the_curve(mu_cut: float) -> None:
    with pytest.raises(ValueError, match='mu_cut must lie in'):
        secant_slope(BrushTire(0.6, 30.0), mu_cut)


@pytest.mark.parametrize('tire', [*TIRES, make_tire('brush', 0.5, 25.0),
                                  make_tire('burckhardt', 0.6, 25.0)], ids=repr)
def test_mu_slope_equals_mu_and_its_derivative(
    tire: BrushTire | MagicFormulaTire | BurckhardtTire,
) -> None:
    # over both branches, up to the locked wheel and past the brush model's sliding limit
    s = np.concatenate([-np.linspace(0.0, 1.0, 401) ** 2, np.linspace(1e-4, 0.5, 101)])
    got = np.array([tire.mu_slope(float(x)) for x in s])
    assert_allclose(got[:, 0], tire.mu(s), rtol=1e-12, atol=1e-15, err_msg='mu')
    # central difference away from s = 0, where the brush slip has its kink
    h = 1e-7
    away = np.abs(s) > 1e-5
    slope = (tire.mu(s[away] + h) - tire.mu(s[away] - h)) / (2 * h)
    assert_allclose(got[away, 1], slope, rtol=1e-5, atol=1e-5 * tire.stiffness,
                    err_msg='d mu / d s')
    assert_allclose(tire.mu_slope(0.0)[1], tire.stiffness, rtol=1e-12,
                    err_msg='the initial slope is the stiffness')
