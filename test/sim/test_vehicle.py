"""Longitudinal vehicle of the simulator against Eq. (9)-(11) and closed forms."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from tirefriction_ros.core.forces import braked_wheel_force, resistance_force
from tirefriction_ros.core.params import GRAVITY_MPS2, VehicleParams
from tirefriction_ros.sim.errors import SimulationCancelledError
from tirefriction_ros.sim.tires import BrushTire
from tirefriction_ros.sim.vehicle import (
    CANCEL_CHECK_STEPS,
    Trajectory,
    imu_acceleration,
    simulate_braking,
)

P = VehicleParams()
RADII = np.full(4, P.wheel_radius_m)
TIRE = BrushTire(1.0, 30.0)
DT = 5e-4
# brake torque that locks a front wheel: 1.3 times the static front load times r
STATIC_FRONT_N = P.mass_kg * GRAVITY_MPS2 * P.cg_to_rear_m / (2 * P.wheelbase_m)
LOCK_NM = 1.3 * STATIC_FRONT_N * P.wheel_radius_m
COAST_S, RAMP_S = 0.2, 1.5


def no_brake(_t: float) -> np.ndarray:
    return np.zeros(4)


def crescendo(t: float) -> np.ndarray:
    """The paper's manoeuvre: coast, then ramp the left-front brake until it locks."""
    ramp = min(max(t - COAST_S, 0.0) / RAMP_S, 1.0)
    return np.array([ramp * LOCK_NM, 0.0, 0.0, 0.0])


def coast_deceleration(speed_mps: np.ndarray) -> np.ndarray:
    # m a = -(F_d + F_r) - sum J w' / r with w' = a / r for free rolling:
    # a = -(c_d v^2 + f_r m g) / (m + sum J / r^2)
    rotating = np.sum(P.wheel_inertia_kgm2 / RADII**2)
    return -(P.drag_coefficient_kgpm * speed_mps**2 + P.rolling_resistance * P.mass_kg
             * GRAVITY_MPS2) / (P.mass_kg + rotating)


@pytest.fixture(scope='module')
def coast() -> Trajectory:
    return simulate_braking(P, [TIRE] * 4, RADII, no_brake, 20.0, 2.0)


@pytest.fixture(scope='module')
def braking() -> Trajectory:
    return simulate_braking(P, [TIRE] * 4, RADII, crescendo, 20.0, 5.0)


# ---------------------------------------------------------------- coasting


def test_coasting_deceleration_closed_form(coast: Trajectory) -> None:
    settled = coast.t_s > 0.1  # past the wheels' ms-scale slip transient
    assert_allclose(coast.accel_mps2[settled], coast_deceleration(coast.speed_mps[settled]),
                    rtol=0.01, err_msg='coasting from 20 m/s, wheel inertia included')
    # without the wheel inertia the prediction would be 3.3 % off: the test can tell
    bare = -resistance_force(coast.speed_mps[settled], P) / P.mass_kg
    assert np.min(np.abs(coast.accel_mps2[settled] / bare - 1)) > 0.02
    assert_allclose(coast.t_s[-1], 2.0, rtol=1e-12, err_msg='runs the full duration')


def test_coasting_slips_stay_tiny(coast: Trajectory) -> None:
    assert np.abs(coast.slip).max() < 1e-4, f'max |slip| {np.abs(coast.slip).max()}'
    # the wheels are driven by their inertia: slight positive slip
    assert np.all(coast.slip[10:] > 0), 'free wheels should lead the ground slightly'
    assert_array_equal(coast.brake_nm, 0.0)


@pytest.mark.parametrize(('speed', 'dt'), [(20.0, 1e-3), (4.0, 1e-3)])
def test_coasting_deceleration_independent_of_step(speed: float, dt: float) -> None:
    run = simulate_braking(P, [TIRE] * 4, RADII, no_brake, speed, 0.4, dt_s=dt)
    settled = run.t_s > 0.1
    assert_allclose(run.accel_mps2[settled], coast_deceleration(run.speed_mps[settled]),
                    rtol=0.01, err_msg=f'coasting from {speed} m/s with a {dt} s step')


# ---------------------------------------------------------------- braking to lock


def test_strong_brake_locks_the_wheel_and_stops_after_the_tail() -> None:
    torque = np.array([3.0 * LOCK_NM, 0.0, 0.0, 0.0])
    run = simulate_braking(P, [TIRE] * 4, RADII, lambda _t: torque, 20.0, 5.0, tail_s=0.3)
    below = np.flatnonzero(run.slip[:, 0] < -0.6)
    assert below.size, f'wheel 0 never locked; min slip {run.slip[:, 0].min()}'
    t_lock = run.t_s[below[0]]
    assert t_lock < 0.5, f'a 3x lock torque took {t_lock} s'
    assert 0.3 - 1e-9 <= run.t_s[-1] - t_lock <= 0.3 + DT + 1e-9, (
        f'stopped at {run.t_s[-1]}, slip below -0.6 at {t_lock}'
    )
    assert run.omega_radps[-1, 0] == 0.0 and run.slip[-1, 0] == -1.0, 'locked at the end'
    assert np.all(run.slip[:, 1:] > -0.01), 'the other wheels roll on'


def test_crescendo_locks_during_the_ramp(braking: Trajectory) -> None:
    t_lock = braking.t_s[np.argmax(braking.slip[:, 0] < -0.6)]
    # the torque tops out at 1.3 static loads, above the peak even with the load transfer
    assert COAST_S + 0.5 * RAMP_S < t_lock < COAST_S + RAMP_S + 0.3, f'locked at {t_lock}'
    # mu is the tire curve's at the step's slip: it reaches the peak
    assert_allclose(np.abs(braking.mu[:, 0]).max(), TIRE.mu_max, rtol=1e-5,
                    err_msg='the braked wheel reaches the peak of the curve')
    assert braking.t_s[-1] < 5.0 - 1.0, 'the run did not stop after the tail'


def test_force_balance_eq10(braking: Trajectory) -> None:
    # m a = sum mu N - c_d v^2 - f_r m g at every step
    total = np.sum(braking.mu * braking.nz_n, axis=1)
    assert_allclose(P.mass_kg * braking.accel_mps2,
                    total - resistance_force(braking.speed_mps, P),
                    rtol=1e-12, atol=1e-8, err_msg='Eq. 10 at each step')
    # and the speed integrates that acceleration, to the second order of the step: the
    # trapezoid of the two ends, within 1e-3 m/s^2 (explicit Euler would be 1e-3 off)
    assert_allclose(np.diff(braking.speed_mps) / DT,
                    0.5 * (braking.accel_mps2[:-1] + braking.accel_mps2[1:]), rtol=0,
                    atol=5e-4, err_msg='speed is the integral of the acceleration')
    # one wheel at mu_max carries about a third of the weight: close to -g / 3
    assert braking.accel_mps2.min() < -2.5, 'the braked wheel barely decelerates the car'


def test_eq11_observer_recovers_the_braked_wheel_force(braking: Trajectory) -> None:
    omega_dot = np.gradient(braking.omega_radps, braking.t_s, axis=0)
    observed = braked_wheel_force(braking.accel_mps2, braking.speed_mps, omega_dot[:, 1:], P)
    truth = braking.mu[:, 0] * braking.nz_n[:, 0]
    ramp = (
        (braking.t_s > COAST_S + 0.1)
        & (np.abs(braking.mu[:, 0]) < 0.8 * TIRE.mu_max)  # before the locking phase
    )
    ramp[-1] = False
    assert ramp.sum() > 1000
    scale = np.abs(truth[ramp]).max()
    assert scale > 3000.0
    assert_allclose(observed[ramp], truth[ramp], rtol=0.02, atol=0.005 * scale,
                    err_msg='Eq. 11 with truth accel and free-wheel spin rates')
    # without the free-wheel terms the observer is off by their inertia, > 2 %
    bare = braked_wheel_force(braking.accel_mps2, braking.speed_mps, np.zeros((truth.size, 3)),
                              P)
    assert np.abs(bare[ramp] - truth[ramp]).max() > 0.02 * scale


def test_load_transfer_eq9_in_steady_braking() -> None:
    torque = np.array([800.0, 800.0, 0.0, 0.0])
    run = simulate_braking(P, [TIRE] * 4, RADII, lambda _t: torque, 25.0, 3.0)
    total = np.sum(run.mu * run.nz_n, axis=1)
    static = P.mass_kg * GRAVITY_MPS2 * np.array(
        [P.cg_to_rear_m] * 2 + [P.cg_to_front_m] * 2
    ) / (2 * P.wheelbase_m)
    settled = run.t_s > 2.5
    # steady state: each front corner gains -h sum F / 2L, each rear corner loses it
    transfer = -P.cg_height_m * total[settled] / (2 * P.wheelbase_m)
    for wheel, sign in ((0, 1.0), (1, 1.0), (2, -1.0), (3, -1.0)):
        assert_allclose(run.nz_n[settled, wheel] - static[wheel], sign * transfer, rtol=5e-3,
                        err_msg=f'load transfer at wheel {wheel}')
    assert_allclose(run.nz_n[settled].sum(axis=1), P.mass_kg * GRAVITY_MPS2, rtol=1e-4,
                    err_msg='the wheels carry the weight')
    assert np.all(run.pitch_rad[settled] > 0.005), 'braking pitches the nose down'


# ---------------------------------------------------------------- step size


def test_stiff_wheels_stable_with_1ms_step(braking: Trajectory) -> None:
    coarse = simulate_braking(P, [TIRE] * 4, RADII, crescendo, 20.0, 5.0, dt_s=1e-3)
    assert np.all(np.isfinite(coarse.omega_radps)), 'wheel speed not finite'
    assert np.all((coarse.slip >= -1.0) & (coarse.slip <= 1.0)), 'slip outside [-1, 1]'
    # no step-to-step oscillation on the free wheels (tau ~ 2 ms, comparable to the step)
    assert np.abs(np.diff(coarse.slip[:, 1:], axis=0)).max() < 1e-4, 'free wheels oscillate'
    # the braked-wheel slip follows the 0.5 ms run until the lock
    before = np.abs(coarse.mu[:, 0]) < 0.9 * TIRE.mu_max
    fine = np.interp(coarse.t_s[before], braking.t_s, braking.slip[:, 0])
    assert_allclose(coarse.slip[before, 0], fine, rtol=0, atol=5e-4,
                    err_msg='braked slip, 1 ms vs 0.5 ms step')
    t_lock = [run.t_s[np.argmax(run.slip[:, 0] < -0.6)] for run in (coarse, braking)]
    assert_allclose(t_lock[0], t_lock[1], atol=0.01, err_msg='lock time by step size')


def test_stiff_wheels_stable_at_low_speed() -> None:
    # at 3 m/s tau ~ 0.3 ms: a 1 ms explicit step would diverge
    run = simulate_braking(P, [TIRE] * 4, RADII, no_brake, 3.0, 0.5, dt_s=1e-3)
    assert np.all(np.isfinite(run.omega_radps))
    late = run.slip[100:]
    assert np.abs(late).max() < 1e-4, f'slip {np.abs(late).max()} at 3 m/s'
    steps = np.diff(late, axis=0)
    assert np.all(np.abs(steps) < 1e-6), 'slip oscillates step to step'


# ---------------------------------------------------------------- inputs and IMU


@pytest.mark.parametrize(
    ('speed', 'duration', 'dt'), [(0.0, 1.0, DT), (20.0, -1.0, DT), (20.0, 1.0, 0.0)]
)
def test_simulate_braking_rejects_bad_arguments(speed: float, duration: float, dt: float) -> None:
    with pytest.raises(ValueError, match='speed_mps, duration_s and dt_s must be positive'):
        simulate_braking(P, [TIRE] * 4, RADII, no_brake, speed, duration, dt_s=dt)


def test_simulate_braking_per_wheel_tires() -> None:
    # different tire objects per wheel take the per-wheel path; equal curves agree with
    # the shared path
    tires = [BrushTire(1.0, 30.0), BrushTire(1.0, 30.0 + 1e-12), TIRE, TIRE]
    mixed = simulate_braking(P, tires, RADII, crescendo, 20.0, 0.6)
    shared = simulate_braking(P, [TIRE] * 4, RADII, crescendo, 20.0, 0.6)
    assert_allclose(mixed.omega_radps, shared.omega_radps, rtol=1e-9,
                    err_msg='per-wheel vs shared tire')


def test_imu_equals_acceleration_without_pitch(coast: Trajectory) -> None:
    flat = dataclasses.replace(coast, pitch_rad=np.zeros_like(coast.pitch_rad))
    assert_array_equal(imu_acceleration(flat), coast.accel_mps2)


def test_imu_sees_gravity_through_the_pitch(braking: Trajectory) -> None:
    theta = braking.pitch_rad
    assert theta.max() > 0.01, 'braking should pitch the nose down'
    expected = braking.accel_mps2 * np.cos(theta) - GRAVITY_MPS2 * np.sin(theta)
    assert_allclose(imu_acceleration(braking), expected, rtol=1e-12, atol=1e-12)
    # nose down tilts the sensor towards the ground: it reads a harder deceleration
    pitched = theta > 0.005
    assert np.all(imu_acceleration(braking)[pitched] < braking.accel_mps2[pitched])
    tilt = dataclasses.replace(braking, accel_mps2=np.zeros_like(theta),
                               pitch_rad=np.full_like(theta, math.radians(30)))
    assert_allclose(imu_acceleration(tilt), -0.5 * GRAVITY_MPS2, rtol=1e-12,
                    err_msg='30 degrees nose down at rest')


def test_simulate_braking_asks_to_cancel_every_chunk_and_stops_when_told() -> None:
    asked = []

    def cancel_on_third() -> bool:
        asked.append(len(asked))
        return len(asked) == 3

    # asked at steps 0, CANCEL_CHECK_STEPS and 2 * CANCEL_CHECK_STEPS, then stopped
    stop_s = 2 * CANCEL_CHECK_STEPS * DT
    with pytest.raises(SimulationCancelledError, match=f'cancelled at t = {stop_s:.3f} s'):
        simulate_braking(P, [TIRE] * 4, RADII, no_brake, 20.0, 10.0, cancelled=cancel_on_third)
    assert len(asked) == 3


def test_simulate_braking_never_cancelled_equals_no_callback(coast: Trajectory) -> None:
    again = simulate_braking(P, [TIRE] * 4, RADII, no_brake, 20.0, 2.0, cancelled=lambda: False)
    assert_array_equal(again.omega_radps, coast.omega_radps)
