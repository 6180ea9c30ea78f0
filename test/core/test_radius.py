"""The rolling radius from the IMU (core/radius.py), on a model car and on simulated ones."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tirefriction_ros.core.params import EstimatorConfig, VehicleParams
from tirefriction_ros.core.radius import combine_radii, pitch_gain, recording_radius
from tirefriction_ros.interfaces import NS_PER_S
from tirefriction_ros.sim.scenario import load_campaign, simulate_event

ROOT = Path(__file__).resolve().parents[2]
VEHICLE = VehicleParams()


def braking(radius_m: float, bias_mps2: float = 0.0,
            noise_mps2: float = 0.0) -> tuple[np.ndarray, ...]:
    """A coast, then a braking ramping to 6 m/s^2: times, wheel speed, IMU force."""
    t = np.arange(600) * 0.01
    accel = -np.clip(t - 1.5, 0.0, 3.0) * 2.0
    speed = 25.0 + np.cumsum(accel) * 0.01
    rng = np.random.default_rng(3)
    imu = pitch_gain(VEHICLE) * accel + bias_mps2 + rng.normal(0.0, noise_mps2, t.size)
    return t, speed / radius_m, t, imu


def test_the_radius_of_a_model_car_is_found_whatever_the_imu_bias() -> None:
    for bias in (0.0, 0.3, -0.5):
        assert recording_radius(*braking(0.33, bias), VEHICLE) == pytest.approx(0.33, rel=1e-3)
    # the IMU's white noise averages out over a braking
    assert recording_radius(*braking(0.33, 0.1, 0.05), VEHICLE) == pytest.approx(0.33, rel=0.01)


def test_the_pitch_of_the_load_model_is_taken_out() -> None:
    # a stiffer body pitches less: taken for one, the car's pitch would be read as radius
    stiff = VehicleParams(front_spring_npm=1e7, rear_spring_npm=1e7)
    assert 1.0 < pitch_gain(stiff) < 1.001 < pitch_gain(VEHICLE)
    found = recording_radius(*braking(0.33), stiff)
    assert found == pytest.approx(0.33 * pitch_gain(VEHICLE) / pitch_gain(stiff), rel=1e-3)


def test_a_recording_that_cannot_tell_gives_nan() -> None:
    t, omega, imu_t, imu = braking(0.3)
    assert math.isnan(recording_radius(t[:100], omega[:100], imu_t, imu, VEHICLE))
    assert math.isnan(recording_radius(t, omega, imu_t[:0], imu[:0], VEHICLE))
    # a steady speed says nothing of the radius
    assert math.isnan(recording_radius(t, np.full(t.size, 80.0), imu_t, imu * 0.0, VEHICLE))


def test_combine_radii_takes_the_median_and_its_standard_error() -> None:
    rng = np.random.default_rng(5)
    radii = list(0.31 + rng.normal(0.0, 0.002, 400))
    estimate = combine_radii([*radii, math.nan, 0.5])
    assert estimate.recordings == 401
    assert estimate.radius_m == pytest.approx(0.31, abs=3e-4)
    # 1.2533 sigma / sqrt(n) for the median of normal draws
    assert estimate.std_m == pytest.approx(1.2533 * 0.002 / math.sqrt(401), rel=0.15)
    assert combine_radii([]).recordings == 0 and math.isnan(combine_radii([]).radius_m)
    assert math.isnan(combine_radii([0.3]).std_m)


@pytest.mark.parametrize('name', ['paper', 'compact'])
def test_a_simulated_braking_gives_its_cars_radius_within_two_percent(name: str) -> None:
    campaign = load_campaign(ROOT / 'config' / f'campaign_{name}.yaml')
    config = EstimatorConfig()  # the shipped car's parameters, whatever the campaign's
    rec = simulate_event(campaign, campaign.events()[0]).recording
    reference = [rec.wheel_names.index(w) for w in config.wheels.reference]
    found = recording_radius(rec.wheel_stamps_ns / NS_PER_S,
                             rec.omega_radps[:, reference].mean(axis=1),
                             rec.imu_stamps_ns / NS_PER_S, rec.imu_accel_mps2, config.vehicle)
    assert found == pytest.approx(campaign.vehicle.wheel_radius_m, rel=0.02)
