"""The ground-speed state estimator and the all-wheel force split."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.core.forces import (
    brake_shares,
    brake_torque_force,
    distributed_brake_force,
)
from tirefriction_ros.core.params import (
    EstimatorConfig,
    ObserverParams,
    VehicleParams,
    WheelParams,
)
from tirefriction_ros.core.state import GroundSpeedFilter

P = VehicleParams(wheel_radius_m=0.3, wheel_inertia_kgm2=1.2)
NAMES = ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')


def test_brake_torque_force_is_the_wheel_dynamics_by_hand() -> None:
    # J w' = -T - r F  ->  F = -(1.2 * -20 + 900) / 0.3
    np.testing.assert_allclose(brake_torque_force(-20.0, 900.0, P), -(-24.0 + 900.0) / 0.3,
                               rtol=1e-12)


def test_brake_shares_follow_the_axle_distribution() -> None:
    np.testing.assert_allclose(brake_shares([0, 1, 2, 3], 0.6), [0.3, 0.3, 0.2, 0.2],
                               rtol=1e-12)
    np.testing.assert_allclose(brake_shares([0, 2], 0.75), [0.75, 0.25], rtol=1e-12)
    np.testing.assert_allclose(brake_shares([1], 0.75), [1.0], rtol=1e-12)
    np.testing.assert_allclose(brake_shares([2, 3], 1.0), [0.5, 0.5], rtol=1e-12)


def test_distributed_force_sums_to_the_total_and_splits_the_torque() -> None:
    omega_dot = np.array([-35.0, -33.0, -31.0, -30.0])
    shares = brake_shares([0, 1, 2, 3], 0.7)
    total = -7000.0
    f = distributed_brake_force(total, omega_dot, shares, P)
    np.testing.assert_allclose(f.sum(), total, rtol=1e-12)
    # the torques behind the forces are in the ratio of the shares
    torque = -(P.wheel_inertia_kgm2 * omega_dot + P.wheel_radius_m * f)
    np.testing.assert_allclose(torque / torque.sum(), shares, rtol=1e-12)


def test_empty_reference_takes_the_state_estimator() -> None:
    wheels = WheelParams(names=NAMES, braked=NAMES, reference=())
    assert EstimatorConfig(wheels=wheels).uses_state_estimator
    config = EstimatorConfig(wheels=wheels, observer=ObserverParams(use_reference_speed=True))
    assert config.wheels.reference == () and config.uses_state_estimator
    assert not EstimatorConfig().uses_state_estimator
    with pytest.raises(ConfigError, match=r'wheels\.reference'):
        WheelParams(names=NAMES, braked=NAMES, reference=('wheel_xx',))
    with pytest.raises(ConfigError, match=r'wheels\.braked'):
        WheelParams(names=NAMES, braked=(), reference=())


def _drive(n: int = 600, dt: float = 0.01) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """20 m/s, then a braking that ramps to -6 m/s^2 over 3 s."""
    t = np.arange(n) * dt
    a = np.where(t < 1.0, 0.0, -np.minimum(t - 1.0, 3.0) * 2.0)
    v = 20.0 + np.cumsum(a) * dt
    return t, v, a


def test_reference_speed_is_fused_with_its_latency() -> None:
    rng = np.random.default_rng(11)
    t, v, a = _drive()
    latency = 0.2
    errors = {}
    for assumed in (0.0, latency):
        f = GroundSpeedFilter(0.03, assumed, 0.05, 0.5)
        err = []
        for i in range(t.size):
            ref = None
            if i % 5 == 0:
                ref = float(np.interp(t[i] - latency, t, v) + rng.normal(0, 0.03))
            imu = float(a[i] + 0.02 + rng.normal(0, 0.05))
            e = f.step(round(t[i] * 1e9), ref_mps=ref, imu_mps2=imu)
            if t[i] > 1.5:
                err.append(e.speed_mps - v[i])
        errors[assumed] = float(np.sqrt(np.mean(np.square(err))))
    # with its latency known the speed is good to a couple of cm/s; ignoring it costs a * 0.2
    assert errors[latency] < 0.06, errors
    assert errors[0.0] > 10 * errors[latency], errors


def test_without_reference_or_imu_the_variance_grows_while_braking() -> None:
    t, v, a = _drive()
    f = GroundSpeedFilter(0.03, 0.0, 0.05, 0.5)
    stds = []
    for i in range(t.size):
        # every wheel slips by 2% of the demand: the fastest under-reads the ground speed
        wheels = v[i] * (1.0 + np.array([-0.02, -0.02, -0.01, -0.01]) * abs(a[i]) / 9.81)
        stds.append(f.step(round(t[i] * 1e9), wheel_speeds_mps=wheels).speed_std_mps)
    coasting, braking = stds[90], stds[-1]
    assert braking > 1.0 > 20 * coasting, (coasting, braking)
    assert math.isfinite(braking)


def test_with_an_imu_the_observer_integrates_it_through_the_braking() -> None:
    rng = np.random.default_rng(5)
    t, v, a = _drive()
    f = GroundSpeedFilter(0.03, 0.0, 0.05, 0.5)
    err, stds = [], []
    for i in range(t.size):
        wheels = v[i] * (1.0 + np.array([-0.02, -0.02, -0.01, -0.01]) * abs(a[i]) / 9.81)
        imu = float(a[i] + 0.02 + rng.normal(0, 0.05))
        e = f.step(round(t[i] * 1e9), wheel_speeds_mps=wheels, imu_mps2=imu)
        err.append(e.speed_mps - v[i])
        stds.append(e.speed_std_mps)
    # the slip of the least-slipping wheel would be 1% of 6/9.81 of 14 m/s = 0.09 m/s
    assert abs(err[-1]) < 0.06, err[-1]
    assert 0.0 < stds[-1] < 0.15, stds[-1]
