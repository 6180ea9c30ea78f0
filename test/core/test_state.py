"""The ground-speed state estimator and the all-wheel force split."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tirefriction_ros.core import state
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


def test_reference_speed_is_fused_with_its_latency(monkeypatch: pytest.MonkeyPatch) -> None:
    # the latency model, with the reference fused through the braking (no hold)
    monkeypatch.setattr(state, 'REFERENCE_HOLD_DEMAND', math.inf)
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


def _slip_fit(seed: int, coast_s: float = 4.0, k: float = 30.0) -> tuple[float, float]:
    """Slope error and curvature b/a of a linear slip curve seen through the filter's speed.

    A coast, then a braking ramping to -6 m/s^2; 20 Hz reference (0.03 m/s), IMU with a
    drawn bias. The wheel's slip is exactly mu/k, so all that bends it is the speed.
    """
    rng = np.random.default_rng(seed)
    dt = 0.01
    t = np.arange(round((coast_s + 3.0) / dt)) * dt
    a = np.where(t < coast_s, 0.0, -np.minimum(t - coast_s, 3.0) * 2.0)
    v = 20.0 + np.cumsum(a) * dt
    mu = a / 9.81
    f = GroundSpeedFilter(0.03, 0.0, 0.05, 0.5)
    bias = rng.normal(0.0, 0.02)
    speed = np.zeros(t.size)
    for i in range(t.size):
        ref = float(v[i] + rng.normal(0.0, 0.03)) if i % 5 == 0 else None
        imu = float(a[i] + bias + rng.normal(0.0, 0.05))
        speed[i] = f.step(round(t[i] * 1e9), ref_mps=ref, imu_mps2=imu).speed_mps
    s = v * (1.0 + mu / k) / speed - 1.0
    sel = (t >= coast_s) & (np.abs(mu) <= 0.4)
    ones = np.ones(int(sel.sum()))
    line, *_ = np.linalg.lstsq(np.c_[mu[sel], ones], s[sel], rcond=None)
    quad, *_ = np.linalg.lstsq(np.c_[mu[sel], mu[sel] ** 2, ones], s[sel], rcond=None)
    return (1.0 / line[0] - k) / k, quad[1] / quad[0]


def test_holding_the_reference_through_a_braking_keeps_its_noise_out_of_the_curvature(
        monkeypatch: pytest.MonkeyPatch) -> None:
    held = np.array([_slip_fit(seed) for seed in range(40)])
    monkeypatch.setattr(state, 'REFERENCE_HOLD_DEMAND', math.inf)
    fused = np.array([_slip_fit(seed) for seed in range(40)])
    # measured: b/a scatters by 0.19 held against 0.28 fused (the brush model's b/a is
    # 0.33 on a dry road, 0.55 on a soapy one). The slope's scatter grows, 4.6% against
    # 3.5%, and it reads 7% low held: a shift that the calibration of the classes absorbs
    assert np.std(held[:, 1]) < 0.8 * np.std(fused[:, 1]), (held.std(axis=0), fused.std(axis=0))
    assert np.std(held[:, 0]) < 0.06, held.std(axis=0)


def test_a_long_braking_takes_the_reference_again() -> None:
    """A hold lasts at most REFERENCE_HOLD_MAX_S: an IMU that drifts is caught after it."""
    f = GroundSpeedFilter(0.03, 0.0, 0.05, 0.5)
    dt, v, errors = 0.01, 20.0, {}
    for i in range(1200):
        t = i * dt
        a = -1.0 if t >= 1.0 else 0.0  # 0.1 g, for 11 s
        v += a * dt
        # from the braking on, the IMU reads 0.2 m/s^2 off: a bias the filter has not seen
        imu = a + (0.2 if t >= 1.0 else 0.0)
        e = f.step(round(t * 1e9), ref_mps=v if i % 5 == 0 else None, imu_mps2=imu)
        errors[round(t, 2)] = e.speed_mps - v
    # held: the speed follows the IMU off, by 0.2 m/s^2 times the hold so far
    assert 0.5 < errors[5.5] < 1.0, errors[5.5]
    # after 5 s the reference is fused again, and the speed comes back to it
    assert abs(errors[11.99]) < 0.05, errors[11.99]
    assert f.source == 'reference'


def test_without_an_imu_the_reference_is_never_held() -> None:
    f = GroundSpeedFilter(0.03, 0.0, 0.05, 0.5)
    t, v, _ = _drive()
    for i in range(t.size):
        e = f.step(round(t[i] * 1e9), ref_mps=float(v[i]) if i % 5 == 0 else None)
    # the exact reference, fused through the braking: the speed stays on it
    assert abs(e.speed_mps - v[-1]) < 0.02 and e.source == 'reference'
