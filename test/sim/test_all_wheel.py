"""All-wheel braking, the GNSS/radar reference, brake torques and split-mu roads."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from tirefriction_ros.core.params import EstimatorConfig, ObserverParams, WheelParams
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.sim.errors import ScenarioError
from tirefriction_ros.sim.scenario import Campaign, campaign_from_dict, simulate_event

NAMES = ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')
ALL = {'names': list(NAMES), 'braked': list(NAMES), 'reference': []}
CONFIG = EstimatorConfig(
    wheels=WheelParams(names=NAMES, braked=NAMES, reference=()),
    observer=ObserverParams(use_reference_speed=True),
)


def campaign(**overrides: Any) -> Campaign:
    tree: dict[str, Any] = {
        'name': 'all_wheel',
        'seed': 8,
        'speed_mps': [20.0, 20.0],
        'ramp_s': [2.5, 2.5],
        'coast_s': 1.0,
        'lock_torque_factor': 1.6,
        'wheels': ALL,
        'sensors': {'reference_rate_hz': 20.0, 'brake_torque': True},
        'surfaces': [{'name': 'dry', 'count': 1, 'mu_max': [1.0, 1.0], 'stiffness': [33, 33]}],
    }
    tree.update(overrides)
    return campaign_from_dict(tree)


@pytest.fixture(scope='module')
def dry() -> tuple[Campaign, Any]:
    c = campaign()
    return c, simulate_event(c, c.events()[0])


def test_all_wheel_event_publishes_reference_and_brake_torque(dry: tuple[Campaign, Any]) -> None:
    c, event = dry
    rec = event.recording
    period = np.diff(rec.ref_stamps_ns) / 1e9
    np.testing.assert_allclose(period, 0.05, atol=1e-6, err_msg='20 Hz reference')
    assert rec.brake_nm.shape == (rec.brake_stamps_ns.size, 4)
    peak = rec.brake_nm.max(axis=0)
    share = c.vehicle.brake_front_share
    # front wheels equal, rear (1 - share)/share of a front wheel, up to the 3% gain errors
    np.testing.assert_allclose(peak[2:] / peak[:2], (1 - share) / share, rtol=0.12)
    assert set(event.label['mu_max_by_wheel']) == set(NAMES)


@pytest.mark.parametrize('torque', [True, False])
def test_every_braked_wheel_is_decided_against_the_reference(
    dry: tuple[Campaign, Any], torque: bool
) -> None:
    rec = dry[1].recording
    if not torque:
        rec = type(rec)(**{**rec.__dict__, 'brake_stamps_ns': np.zeros(0, np.int64),
                           'brake_nm': np.zeros((0, 4))})
    events, _ = estimate_recording(rec, CONFIG)
    decided = {e.wheel: e.decision.surface for e in events}
    assert decided == dict.fromkeys(NAMES, 'dry'), decided
    assert all(0 < e.speed_std_mps < CONFIG.observer.max_speed_std_mps for e in events)


def test_split_mu_braking_decides_each_side() -> None:
    """Five split brakings (seeds 7-11), decided with the default classes.

    Each wheel is decided with the wheel in its track (front-left with rear-left), never
    across the car. Over 25 such brakings (seeds 20-44) 92 of the 100 wheels are decided
    right and 8 wrong, against 86 and 9 with each wheel decided alone; a braking can still
    miss the soapy side, where the slope is near the default classes' boundary.
    """
    left: list[str | None] = []
    right: list[str | None] = []
    for seed in range(7, 12):
        c = campaign(seed=seed, sensors={'reference_rate_hz': 20.0}, surfaces=[
            {'name': 'split', 'count': 1, 'mu_max': [1.0, 1.0], 'stiffness': [33, 33],
             'right': 'soapy'},
            {'name': 'soapy', 'count': 0, 'mu_max': [0.55, 0.55], 'stiffness': [28, 28]},
        ])
        spec = c.events()[0]
        assert (spec.mu_max, spec.right_mu_max) == (1.0, 0.55)
        events, _ = estimate_recording(simulate_event(c, spec).recording, CONFIG)
        decided = {e.wheel: e.decision.surface for e in events}
        assert set(decided) == set(NAMES), decided
        assert {e.wheel: e.pooled_with for e in events} == {
            'wheel_fl': 'wheel_rl', 'wheel_rl': 'wheel_fl',
            'wheel_fr': 'wheel_rr', 'wheel_rr': 'wheel_fr'}
        left += [decided['wheel_fl'], decided['wheel_rl']]
        right += [decided['wheel_fr'], decided['wheel_rr']]
    # measured: the left side dry on all 10 wheels; the right side lubricated on 6, dry on 2
    # (seed 11) and undecided on 2 (seed 7)
    assert left == ['dry'] * 10, left
    assert right.count('lubricated') >= 6 and right.count('dry') <= 2, right


def test_observer_without_imu_or_reference_leaves_the_braking_undecided() -> None:
    c = campaign(sensors={'imu': False})
    events, _ = estimate_recording(simulate_event(c, c.events()[0]).recording, CONFIG)
    assert events
    for e in events:
        assert e.decision.surface is None
        assert e.decision.reason.startswith('ground speed too uncertain'), e.decision.reason


def test_split_mu_right_side_must_be_a_surface() -> None:
    with pytest.raises(ScenarioError, match='right'):
        campaign(surfaces=[{'name': 'split', 'count': 1, 'mu_max': 1.0, 'stiffness': 30,
                            'right': 'ice'}])
