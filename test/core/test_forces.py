from __future__ import annotations

import numpy as np
import pytest

from tirefriction_ros.core.forces import (
    SuspensionModel,
    braked_wheel_force,
    free_wheel_force,
    friction_coefficient,
    resistance_force,
    total_traction_force,
)
from tirefriction_ros.core.params import GRAVITY_MPS2, VehicleParams

P = VehicleParams(mass_kg=1500.0, wheel_radius_m=0.3, wheel_inertia_kgm2=1.2,
                  drag_coefficient_kgpm=0.4, rolling_resistance=0.01)


def test_eq10_force_balance_by_hand() -> None:
    # m a + c_d v^2 + f_r m g = 1500*(-2) + 0.4*400 + 0.01*1500*g
    expected = -3000.0 + 160.0 + 15.0 * GRAVITY_MPS2
    np.testing.assert_allclose(total_traction_force(-2.0, 20.0, P), expected, rtol=1e-12)
    np.testing.assert_allclose(resistance_force(20.0, P), 160.0 + 15.0 * GRAVITY_MPS2,
                               rtol=1e-12)


def test_eq11_braked_wheel_force_by_hand() -> None:
    # three free wheels rolling with the car: omega' = a / r = -2 / 0.3
    omega_dot = np.full(3, -2.0 / 0.3)
    # F11 = (m + 3 J / r^2) a + F_d + F_r
    expected = (1500.0 + 3 * 1.2 / 0.09) * -2.0 + 160.0 + 15.0 * GRAVITY_MPS2
    np.testing.assert_allclose(braked_wheel_force(-2.0, 20.0, omega_dot, P), expected,
                               rtol=1e-12, err_msg='Eq. 11 with free-wheel inertia')


def test_eq11_total_equals_braked_plus_free_wheels() -> None:
    rng = np.random.default_rng(7)
    a = rng.uniform(-5, 0, 50)
    v = rng.uniform(5, 40, 50)
    omega_dot = rng.uniform(-20, 0, (50, 3))
    braked = braked_wheel_force(a, v, omega_dot, P)
    free = free_wheel_force(omega_dot, P).sum(axis=1)
    np.testing.assert_allclose(braked + free, total_traction_force(a, v, P), rtol=1e-12)


def test_free_wheel_inertia_pushes_forward_while_slowing() -> None:
    # J w' = -r F: a wheel that slows down gives a forward force
    assert float(free_wheel_force(-10.0, P)) == pytest.approx(1.2 * 10.0 / 0.3, rel=1e-12)


def test_mu_is_force_over_load_and_undefined_without_load() -> None:
    np.testing.assert_allclose(friction_coefficient([-2000.0, 100.0], [4000.0, 400.0]),
                               [-0.5, 0.25], rtol=1e-15)
    assert np.isnan(friction_coefficient(10.0, 0.0))


def test_static_loads_carry_the_weight_by_lever_arms() -> None:
    model = SuspensionModel(P)
    n = model.normal_forces()
    weight = P.mass_kg * GRAVITY_MPS2
    np.testing.assert_allclose(n.sum(), weight, rtol=1e-12)
    np.testing.assert_allclose(n[:2].sum() * P.cg_to_front_m, n[2:].sum() * P.cg_to_rear_m,
                               rtol=1e-12, err_msg='moment balance about the CG')


def test_eq9_steady_load_transfer_under_braking() -> None:
    model = SuspensionModel(P)
    force = -6000.0
    steady = model.steady_state(force)
    # classic load transfer: dN_front = -h F / L per axle, shared by two wheels
    transfer = -P.cg_height_m * force / P.wheelbase_m / 2
    np.testing.assert_allclose(steady - model.static_n, [transfer, transfer, -transfer, -transfer],
                               rtol=1e-9, err_msg='pitch load transfer')


def test_eq9_dynamics_settle_to_the_steady_state_with_any_step() -> None:
    for dt in (0.0005, 0.01, 0.2):
        model = SuspensionModel(P)
        for _ in range(int(5.0 / dt)):
            n = model.step(-6000.0, dt)
        np.testing.assert_allclose(n, model.steady_state(-6000.0), rtol=1e-6,
                                   err_msg=f'dt={dt}')
        np.testing.assert_allclose(n.sum(), P.mass_kg * GRAVITY_MPS2, rtol=1e-9)


def test_eq9_a_brake_step_overshoots_then_settles() -> None:
    model = SuspensionModel(P)
    front = [model.step(-6000.0, 0.005)[0] for _ in range(400)]
    final = model.steady_state(-6000.0)[0]
    assert max(front) > final  # underdamped pitch
    assert abs(front[-1] - final) < 1e-3 * final


@pytest.mark.parametrize('dt_s', [1e-4, 9.87654e-3, 1e-2, 0.0123, 0.1, 1.0])
def test_suspension_discretisation_equals_expm_of_the_augmented_matrix(dt_s: float) -> None:
    from scipy.linalg import expm

    for vehicle in (P, VehicleParams(mass_kg=2400.0, front_spring_npm=60000.0)):
        model = SuspensionModel(vehicle)
        block = np.zeros((5, 5))
        block[:4, :4] = model._a
        block[:4, 4] = model._b
        full = expm(block * dt_s)
        ad, bd = model._discrete(dt_s)
        np.testing.assert_allclose(ad, full[:4, :4], rtol=1e-9, atol=1e-12,
                                   err_msg=f'Ad, dt {dt_s}')
        np.testing.assert_allclose(bd, full[:4, 4], rtol=1e-9, atol=1e-15,
                                   err_msg=f'Bd, dt {dt_s}')


def test_suspension_steps_with_jittered_stamps_keep_a_bounded_cache() -> None:
    model = SuspensionModel(P)
    rng = np.random.default_rng(3)
    for dt_s in 0.01 + rng.uniform(0.0, 2e-4, 500):
        model.step(-3000.0, float(dt_s))
    assert len(model._cache) <= 16
