"""Traction campaigns: engine torque on the driven axle of a front-wheel-drive car."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import pytest

from tirefriction_ros.core.params import EstimatorConfig, ObserverParams, VehicleParams
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.sim.errors import ScenarioError
from tirefriction_ros.sim.scenario import (
    Campaign,
    SimulatedEvent,
    campaign_from_dict,
    simulate_event,
)


def campaign(**overrides: Any) -> Campaign:
    tree: dict[str, Any] = {
        'name': 'fwd', 'seed': 12, 'manoeuvre': 'traction', 'demand': [0.2, 0.2],
        'speed_mps': [15.0, 15.0], 'ramp_s': [0.8, 0.8], 'vehicle': {'driven_axle': 'front'},
        'surfaces': [{'name': 'dry', 'count': 2, 'mu_max': [1.0, 1.0], 'stiffness': [33, 33]}],
    }
    tree.update(overrides)
    return campaign_from_dict(tree)


@functools.cache
def accelerating() -> SimulatedEvent:
    c = campaign()
    return simulate_event(c, c.events()[0])


def test_traction_needs_a_driven_axle_and_a_known_manoeuvre() -> None:
    with pytest.raises(ScenarioError, match='driven_axle'):
        campaign(vehicle={})
    with pytest.raises(ScenarioError, match='manoeuvre'):
        campaign(manoeuvre='drifting')
    with pytest.raises(ScenarioError, match='demand'):
        campaign(demand=[0.0, 0.2])


def test_demands_are_drawn_without_changing_the_other_draws() -> None:
    traction = campaign(demand=[0.1, 0.3]).events()
    braking = campaign(manoeuvre='braking', vehicle={}).events()
    assert all(0.1 <= e.demand <= 0.3 for e in traction if e.demand is not None)
    assert [e.demand for e in braking] == [None, None]
    strip = [(e.mu_max, e.stiffness, e.speed_mps, e.ramp_s, e.seed) for e in traction]
    assert strip == [(e.mu_max, e.stiffness, e.speed_mps, e.ramp_s, e.seed) for e in braking]


def test_the_front_wheels_drive_the_car_to_the_asked_demand() -> None:
    event = accelerating()
    rec = event.recording
    assert event.label['manoeuvre'] == 'traction' and event.label['wheel'] == 'wheel_fl'
    # a friction demand near the asked 0.2 (load transfer off the front adds a little)
    assert 0.19 < event.label['peak_demand'] < 0.24, event.label
    omega = rec.omega_radps
    # the driven front wheels turn faster than the free rear ones: positive slip
    front, rear = omega[:, :2].mean(axis=1), omega[:, 2:].mean(axis=1)
    peak = int(np.argmax(front - rear))
    assert (front[peak] - rear[peak]) / rear[peak] > 0.004
    assert omega[-1, 2] > omega[0, 2], 'the car speeds up'


def test_estimated_traction_force_follows_the_truth() -> None:
    """Eq. 10-11 over the driven wheels: mu of each front wheel near the simulated one."""
    config = EstimatorConfig(vehicle=VehicleParams(driven_axle='front'),
                             observer=ObserverParams(use_imu=True))
    events, points = estimate_recording(accelerating().recording, config, keep_points=True)
    assert {(e.wheel, e.kind) for e in events} == {('wheel_fl', 'traction'),
                                                   ('wheel_fr', 'traction')}
    for e in events:
        assert e.mu_cut > 0 and e.k > 0 and 0.19 < e.demand < 0.26, e.to_record()
        assert e.decision.surface is not None, e.to_record()
    mu = np.array([p.mu for p in points])
    assert mu[:, :2].max() > 0.19 and abs(mu[:, 2:]).max() < 0.05, 'rear wheels roll freely'
    # without a driven axle, nothing is decided of an acceleration
    plain, _ = estimate_recording(accelerating().recording, EstimatorConfig())
    assert plain == []


def test_the_shipped_traction_campaign_is_the_accuracy_scenario() -> None:
    from pathlib import Path

    from tirefriction_ros.core.params import EstimatorConfig as Config
    from tirefriction_ros.sim.scenario import load_campaign
    from tirefriction_ros.tools.accuracy import traction_setup

    config = Path(__file__).resolve().parents[2] / 'config'
    shipped = load_campaign(config / 'campaign_traction.yaml')
    scenario, _ = traction_setup(load_campaign(config / 'campaign_paper.yaml'), Config())
    assert shipped.events() == scenario.events()
    for key in ('manoeuvre', 'demand', 'ramp_s', 'vehicle', 'wheels', 'sensors', 'coast_s'):
        assert getattr(shipped, key) == getattr(scenario, key), key
