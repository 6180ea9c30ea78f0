"""Traction events: the driven axle, signed event detection, their own decision, one belief."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.core.estimator import EventEstimator, WheelEstimators
from tirefriction_ros.core.events import BrakingEventDetector, SlipSample
from tirefriction_ros.core.forces import driven_wheel_force
from tirefriction_ros.core.params import (
    EstimatorConfig,
    EventParams,
    TractionParams,
    VehicleParams,
    WheelParams,
)

FWD = EstimatorConfig(vehicle=VehicleParams(driven_axle='front'))


def ramp(sign: float, k: float, peak: float, rng: np.random.Generator) -> list[SlipSample]:
    """Rest, a ramp of the demand to ``peak`` and back to rest; mu and slip of ``sign``."""
    mu = np.concatenate([np.zeros(40), np.linspace(0.0, peak, 120), np.full(30, peak),
                         np.linspace(peak, 0.0, 30), np.zeros(40)])
    mu = sign * mu + rng.normal(0.0, 0.003, mu.size)
    s = mu / k + 0.001 + rng.normal(0.0, 2e-4, mu.size)
    return [SlipSample(i * 10_000_000, float(m), float(x))
            for i, (m, x) in enumerate(zip(mu, s, strict=True))]


def events(estimator: EventEstimator, samples: list[SlipSample]) -> list:
    out = [r for x in samples if (r := estimator.push(x)) is not None]
    if (last := estimator.finish()) is not None:
        out.append(last)
    return out


def test_driven_axle_names_the_driven_wheels() -> None:
    assert EstimatorConfig().driven_wheels == ()
    assert FWD.driven_wheels == ('wheel_fl', 'wheel_fr')
    rear = EstimatorConfig(vehicle=VehicleParams(driven_axle='rear'),
                           wheels=WheelParams(braked=('wheel_rl',),
                                              reference=('wheel_fl', 'wheel_fr')))
    assert rear.driven_wheels == ('wheel_rl', 'wheel_rr')
    with pytest.raises(ConfigError, match='driven_axle'):
        VehicleParams(driven_axle='left')


def test_a_driven_reference_wheel_is_refused() -> None:
    # the paper's reference is the rear axle: it cannot be driven and roll freely
    with pytest.raises(ConfigError, match='reference wheels must roll freely'):
        EstimatorConfig(vehicle=VehicleParams(driven_axle='rear'))


def test_traction_values_must_match_the_classes() -> None:
    with pytest.raises(ConfigError, match=r'traction\.k_mean'):
        EstimatorConfig(vehicle=VehicleParams(driven_axle='front'),
                        traction=TractionParams(k_mean=(1.0, 2.0, 3.0)))
    params = FWD.traction_classifier()
    assert params.mu_cut == FWD.traction.mu_cut != FWD.classifier.mu_cut
    assert params.k_threshold == FWD.traction.k_threshold
    assert params.surfaces == FWD.classifier.surfaces


def test_driven_wheel_forces_sum_to_the_total_and_share_the_torque() -> None:
    p = VehicleParams()
    f = driven_wheel_force(2400.0, [10.0, 14.0], p)
    np.testing.assert_allclose(f.sum(), 2400.0, rtol=1e-12, err_msg='they sum to the total')
    # equal torque: the faster-spinning wheel passes less of it to the road
    torque = p.wheel_radius_m * f + p.wheel_inertia_kgm2 * np.array([10.0, 14.0])
    np.testing.assert_allclose(torque[0], torque[1], rtol=1e-12, err_msg='equal drive torque')


@pytest.mark.parametrize(('direction', 'sign', 'expected'), [
    (-1, -1.0, 1), (-1, 1.0, 0), (1, 1.0, 1), (1, -1.0, 0), (0, 1.0, 1), (0, -1.0, 1)])
def test_event_detection_follows_the_sign_of_its_kind(direction: int, sign: float,
                                                       expected: int) -> None:
    detector = BrakingEventDetector(EventParams(), direction)
    starts = sum(bool(detector.push(x).started)
                 for x in ramp(sign, 30.0, 0.3, np.random.default_rng(1)))
    assert starts == expected


def test_traction_event_is_decided_at_its_own_demand() -> None:
    samples = ramp(1.0, 30.0, 0.25, np.random.default_rng(2))
    (event,) = events(EventEstimator(FWD, 'wheel_fl', kind='traction'), samples)
    assert event.kind == 'traction' and event.to_record()['kind'] == 'traction'
    assert event.mu_cut <= FWD.traction.mu_cut < event.demand
    np.testing.assert_allclose(event.k, 30.0, rtol=0.1, err_msg='slope of a traction ramp')
    assert event.decision.surface is not None
    # a braking estimator ignores the same (positive) samples
    assert events(EventEstimator(FWD, 'wheel_fl'), samples) == []
    with pytest.raises(ValueError, match='kind'):
        EventEstimator(FWD, 'wheel_fl', kind='coasting')


def test_brakings_and_traction_of_a_wheel_feed_one_belief() -> None:
    rng = np.random.default_rng(3)
    estimators = WheelEstimators(FWD)
    assert set(estimators) == {'wheel_fl'} and set(estimators.traction) == {
        'wheel_fl', 'wheel_fr'}
    assert estimators.wheels == ('wheel_fl', 'wheel_fr')
    column = {'wheel_fl': 0, 'wheel_fr': 1}
    stream = [*ramp(1.0, 35.0, 0.25, rng), *ramp(-1.0, 35.0, 0.6, rng)]
    done = []
    for i, x in enumerate(stream):
        done += estimators.push(i * 10_000_000, column, [x.mu, 0.0], [x.s, 0.0])
    done += estimators.finish()
    assert [(e.wheel, e.kind) for e in done] == [('wheel_fl', 'traction'),
                                                ('wheel_fl', 'braking')]
    braking = estimators['wheel_fl']
    assert braking.belief is estimators.traction['wheel_fl'].belief
    assert braking.belief.events == 2, 'both events were fused'
    assert estimators.traction['wheel_fr'].belief is not braking.belief
    # the road belief topic reads every wheel's belief, the traction-only wheel's too
    assert estimators.beliefs == {'wheel_fl': braking.belief,
                                  'wheel_fr': estimators.traction['wheel_fr'].belief}


def test_traction_events_do_not_teach_the_braking_baseline() -> None:
    from tirefriction_ros.core.baseline import learnable

    samples = ramp(1.0, 30.0, 0.5, np.random.default_rng(2))
    (event,) = events(EventEstimator(FWD, 'wheel_fl', kind='traction'), samples)
    assert event.demand >= FWD.classifier.mu_cut and event.k > 0
    assert not learnable(event, FWD)
    assert learnable(dataclasses.replace(event, kind='braking'), FWD)


def test_reconfigure_adds_and_drops_traction_estimators() -> None:
    estimators = WheelEstimators(EstimatorConfig())
    assert estimators.traction == {}
    estimators.reconfigure(FWD)
    assert set(estimators.traction) == {'wheel_fl', 'wheel_fr'}
    assert estimators.traction['wheel_fl'].belief is estimators['wheel_fl'].belief
    estimators.reconfigure(dataclasses.replace(FWD, vehicle=VehicleParams()))
    assert estimators.traction == {}


def test_a_braking_ends_when_the_force_turns_round() -> None:
    """Noise that starts a braking ends it as soon as the driven wheel pushes the car."""
    rng = np.random.default_rng(4)
    brake = ramp(-1.0, 30.0, 0.2, rng)[:170]
    drive = [SlipSample(brake[-1].stamp_ns + (i + 1) * 10_000_000, x.mu, x.s)
             for i, x in enumerate(ramp(1.0, 30.0, 0.3, rng)[140:])]
    detector = BrakingEventDetector(EventParams(), -1)
    ends = [u.ended for x in [*brake, *drive] if (u := detector.push(x)).ended is not None]
    assert [e.value for e in ends] == ['release']
    assert not detector.in_event
