"""The whole estimator against an independent truth: the simulator's own tire curve."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from tirefriction_ros.core.params import EstimatorConfig, ObserverParams
from tirefriction_ros.core.pipeline import estimate_recording, latest_before
from tirefriction_ros.sim.scenario import SensorSpec, load_campaign, simulate_event
from tirefriction_ros.sim.tires import make_tire, secant_slope

ROOT = Path(__file__).resolve().parents[2]
IDEAL = SensorSpec(spacing_error=0.0, radius_mismatch=0.0, load_ripple=0.0, imu_noise_mps2=0.0,
                   imu_bias_mps2=0.0, timer_resolution_s=0.0)


@pytest.fixture(scope='module')
def ideal_campaign():
    campaign = load_campaign(ROOT / 'config' / 'campaign_paper.yaml')
    return dataclasses.replace(campaign, sensors=IDEAL)


@pytest.mark.parametrize('index', [0, 9, 20, 27])
@pytest.mark.parametrize('use_imu', [False, True])
def test_ideal_sensors_give_the_tire_secant_slope(ideal_campaign, index: int,
                                                  use_imu: bool) -> None:
    spec = ideal_campaign.events()[index]
    event = simulate_event(ideal_campaign, spec)
    config = EstimatorConfig(observer=ObserverParams(use_imu=use_imu))
    (estimate,) = estimate_recording(event.recording, config)[0]
    tire = make_tire(ideal_campaign.tire_model, spec.mu_max, spec.stiffness)
    truth = secant_slope(tire, estimate.mu_cut)
    np.testing.assert_allclose(estimate.k, truth, rtol=0.05,
                               err_msg=f'{spec.name}: k_cut vs the secant slope of the truth')
    assert abs(estimate.delta) < 2e-3  # equal radii: no offset


def test_points_follow_the_truth_mu_during_the_ramp(ideal_campaign) -> None:
    spec = ideal_campaign.events()[0]
    event = simulate_event(ideal_campaign, spec)
    _, points = estimate_recording(event.recording, EstimatorConfig(), keep_points=True)
    mu = np.array([p.mu[0] for p in points])
    s = np.array([p.slip[0] for p in points])
    tire = make_tire(ideal_campaign.tire_model, spec.mu_max, spec.stiffness)
    ramp = (mu < -0.1) & (mu > -0.6)
    # the estimated (s, mu) pairs lie on the tire's curve
    np.testing.assert_allclose(mu[ramp], tire.mu(s[ramp]), atol=0.05)


def test_latest_before() -> None:
    stamps = np.array([10, 20, 30], dtype=np.int64)
    values = np.array([1.0, 2.0, 3.0])
    got = latest_before(stamps, values, np.array([5, 10, 25, 40], dtype=np.int64))
    np.testing.assert_array_equal(got, [np.nan, 1.0, 2.0, 3.0])
    assert np.isnan(latest_before(stamps[:0], values[:0], np.array([1]))).all()


def _points(observer, samples) -> list:
    return [p for s in samples if (p := observer.push(s)) is not None]


def test_observer_reconfigure_keeps_its_filters_unless_they_change(ideal_campaign) -> None:
    from tirefriction_ros.core.observer import SlipCurveObserver
    from tirefriction_ros.core.params import VehicleParams
    from tirefriction_ros.core.pipeline import wheel_samples

    config = EstimatorConfig()
    event = simulate_event(ideal_campaign, ideal_campaign.events()[3])
    samples = list(wheel_samples(event.recording, config))
    half = len(samples) // 2
    reference = _points(SlipCurveObserver(config), samples)

    same = SlipCurveObserver(config)
    first = _points(same, samples[:half])
    same.reconfigure(dataclasses.replace(config, observer=ObserverParams(min_speed_mps=2.5)))
    kept = first + _points(same, samples[half:])
    # the differentiator kept its window: no point is lost at the change
    last = first[-1].stamp_ns
    expected = [p for p in reference if p.speed_mps >= 2.5 or p.stamp_ns <= last]
    assert [p.stamp_ns for p in kept] == [p.stamp_ns for p in expected]

    wider = SlipCurveObserver(config)
    first = _points(wider, samples[:half])
    wider.reconfigure(dataclasses.replace(config, observer=ObserverParams(derivative_window=31)))
    after = _points(wider, samples[half:])
    # a new window restarts the filter: its first point needs 31 new samples
    assert after[0].stamp_ns == samples[half + 15].stamp_ns

    heavier = SlipCurveObserver(config)
    _points(heavier, samples[:half])
    state = heavier.suspension
    heavier.reconfigure(config)
    assert heavier.suspension is state, 'an unchanged vehicle keeps the load model state'
    heavier.reconfigure(dataclasses.replace(config, vehicle=VehicleParams(mass_kg=1700.0)))
    assert heavier.suspension is not state
