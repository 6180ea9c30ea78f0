"""Campaign files, event draws and the simulation of one event."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose, assert_array_equal

from tirefriction_ros.core.recording import VehicleRecording
from tirefriction_ros.sim.errors import ScenarioError
from tirefriction_ros.sim.scenario import (
    Campaign,
    SimulatedEvent,
    campaign_from_dict,
    load_campaign,
    simulate_event,
)

PAPER = Path(__file__).resolve().parents[2] / 'config' / 'campaign_paper.yaml'
NS_PER_S = 1_000_000_000


def one_event(**overrides: Any) -> dict[str, Any]:
    """A short campaign of one event: 15 m/s, 0.3 s coast, 1 s ramp."""
    tree: dict[str, Any] = {
        'name': 'one',
        'seed': 42,
        'speed_mps': [15.0, 15.0],
        'ramp_s': [1.0, 1.0],
        'coast_s': 0.3,
        'surfaces': [{'name': 'dry', 'count': 1, 'mu_max': [0.9, 1.1], 'stiffness': [28, 34]}],
    }
    tree.update(overrides)
    return tree


@pytest.fixture(scope='module')
def paper() -> Campaign:
    return load_campaign(PAPER)


@pytest.fixture(scope='module')
def with_imu() -> tuple[Campaign, SimulatedEvent]:
    campaign = campaign_from_dict(one_event())
    return campaign, simulate_event(campaign, campaign.events()[0])


@pytest.fixture(scope='module')
def bare() -> tuple[Campaign, SimulatedEvent]:
    campaign = campaign_from_dict(one_event(truth_topic=False, sensors={'imu': False}))
    return campaign, simulate_event(campaign, campaign.events()[0])


# ---------------------------------------------------------------- the paper's campaign


def test_paper_campaign_is_the_experiment(paper: Campaign) -> None:
    counts = {s.name: s.count for s in paper.surfaces}
    assert counts == {'dry': 18, 'soapy': 10}
    events = paper.events()
    assert len(events) == 28
    assert [e.surface for e in events] == ['dry'] * 18 + ['soapy'] * 10
    assert [e.index for e in events] == list(range(28))
    assert paper.wheels.braked == ('wheel_fl',)
    assert paper.wheels.reference == ('wheel_rl', 'wheel_rr')
    assert paper.sensors.teeth == 50
    assert paper.sensors.sample_rate_hz == 100.0
    assert paper.tire_model == 'brush'
    assert len(paper.tone_rings()) == 4
    assert all(r.teeth == 50 for r in paper.tone_rings())


def test_event_draws_lie_in_the_surface_ranges(paper: Campaign) -> None:
    surfaces = {s.name: s for s in paper.surfaces}
    for e in paper.events():
        s = surfaces[e.surface]
        assert s.mu_max[0] <= e.mu_max <= s.mu_max[1], f'{e.name}: mu_max {e.mu_max}'
        assert s.stiffness[0] <= e.stiffness <= s.stiffness[1], f'{e.name}: k {e.stiffness}'
        assert paper.speed_mps[0] <= e.speed_mps <= paper.speed_mps[1], f'{e.name}: speed'
        assert paper.ramp_s[0] <= e.ramp_s <= paper.ramp_s[1], f'{e.name}: ramp'
    dry = [e.mu_max for e in paper.events() if e.surface == 'dry']
    # 18 uniform draws over [0.85, 1.15] spread over most of it
    assert max(dry) - min(dry) > 0.15, f'dry draws bunched: {dry}'


def test_event_draws_are_seeded(paper: Campaign) -> None:
    again = load_campaign(PAPER).events()
    assert again == paper.events(), 'same seed, different events'
    other = campaign_from_dict({**_paper_tree(), 'seed': 2004}).events()
    assert len(other) == 28
    assert all(a.mu_max != b.mu_max for a, b in zip(other, again, strict=True))
    assert len({e.seed for e in again}) == 28, 'event seeds repeat'
    rings = [r.spacing_error_rad for r in paper.tone_rings()]
    assert_array_equal(rings[0], load_campaign(PAPER).tone_rings()[0].spacing_error_rad)
    assert not np.array_equal(rings[0], rings[1]), 'the four rings are alike'


def _paper_tree() -> dict[str, Any]:
    tree: dict[str, Any] = yaml.safe_load(PAPER.read_text())
    return tree


# ---------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ('change', 'match'),
    [
        (lambda t: t.pop('seed'), "missing key 'seed'"),
        (lambda t: t.pop('surfaces'), "missing key 'surfaces'"),
        (lambda t: t['surfaces'][0].pop('count'), "missing key 'count'"),
        (lambda t: t.update(sead=1), r"unknown campaign keys \['sead'\]"),
        (lambda t: t.update(speed_mps=[2.0, 1.0]), r'speed_mps must be a finite \[low, high\]'),
        (lambda t: t.update(ramp_s=[1.0, 'x']), 'ramp_s must be a number or a'),
        (lambda t: t['surfaces'][0].update(mu_max=[1.1, 0.9]), 'surfaces.dry.mu_max'),
        (lambda t: t['surfaces'][0].update(stiffness=[30, float('nan')]),
         'surfaces.dry.stiffness'),
        (lambda t: t['surfaces'][0].update(count=-1), "surface 'dry': count must be >= 0"),
        (lambda t: t['surfaces'][0].update(count=0), 'at least one event'),
        (lambda t: t['surfaces'][0].update(mu_max=[0.0, 0.5]), 'must be positive'),
        (lambda t: t.update(tire_model='pacejka'), "tire model .* got 'pacejka'"),
        (lambda t: t.update(sensors={'sample_rate_hz': 5.0}), 'sensors.sample_rate_hz'),
        (lambda t: t.update(sensors={'spacing_error': -0.1}), 'sensors.spacing_error'),
        (lambda t: t.update(sensors={'teeths': 50}), 'teeths'),
        (lambda t: t.update(vehicle={'mass_kg': 10.0}), 'vehicle.mass_kg'),
        (lambda t: t.update(wheels={'braked': ['wheel_xx']}), 'wheels.braked'),
    ],
)
def test_campaign_errors(change: Any, match: str) -> None:
    tree = copy.deepcopy(one_event())
    change(tree)
    with pytest.raises(ScenarioError, match=match):
        campaign_from_dict(tree)


def test_campaign_must_be_a_mapping() -> None:
    with pytest.raises(ScenarioError, match='a campaign must be a mapping, got list'):
        campaign_from_dict([1, 2], source='c.yaml')  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ('overrides', 'match'),
    [
        ({'sensors': {'teeth': 2}}, 'teeth'),
        ({'sensors': {'teeth': 50.5}}, 'teeth'),
        ({'ramp_s': 0.0}, 'ramp_s'),
        ({'speed_mps': -5.0}, 'speed_mps'),
        ({'coast_s': -3.0}, 'coast_s'),
    ],
)
def test_campaign_rejects_values_that_cannot_be_simulated(
    overrides: dict[str, Any], match: str
) -> None:
    with pytest.raises(ScenarioError, match=match):
        campaign_from_dict(one_event(**overrides))


def test_campaign_error_names_a_badly_typed_sensor_value() -> None:
    with pytest.raises(ScenarioError, match='timer_resolution_s'):
        campaign_from_dict(one_event(sensors={'timer_resolution_s': 'fast'}))


def test_load_campaign_missing_file(tmp_path: Path) -> None:
    path = tmp_path / 'nope.yaml'
    with pytest.raises(ScenarioError, match=r'nope\.yaml.* does not exist'):
        load_campaign(path)


def test_load_campaign_invalid_yaml(tmp_path: Path) -> None:
    path = tmp_path / 'broken.yaml'
    path.write_text('name: x\nseed: [1, 2\n')
    with pytest.raises(ScenarioError, match=r'broken\.yaml.* cannot be read'):
        load_campaign(path)


def test_load_campaign_names_the_file_in_errors(tmp_path: Path) -> None:
    path = tmp_path / 'noseed.yaml'
    path.write_text('name: x\nsurfaces: []\n')
    with pytest.raises(ScenarioError, match=r"noseed\.yaml: missing key 'seed'"):
        load_campaign(path)


# ---------------------------------------------------------------- simulate_event


def test_simulated_recording_layout(with_imu: tuple[Campaign, SimulatedEvent]) -> None:
    campaign, event = with_imu
    rec = event.recording
    assert isinstance(rec, VehicleRecording)
    assert rec.wheel_names == ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')
    assert rec.omega_radps.shape == (rec.wheel_stamps_ns.size, 4)
    steps = np.diff(rec.wheel_stamps_ns)
    assert_allclose(steps, NS_PER_S / 100.0, rtol=0, atol=1, err_msg='100 Hz stamps')
    assert rec.wheel_stamps_ns[0] > 0
    spec = event.spec
    # runs until the wheel has locked: coast + part of the ramp at least
    assert rec.duration_s > campaign.coast_s + 0.5 * spec.ramp_s
    assert np.all(rec.omega_radps > 0), 'a wheel reads 0 after the start'


def test_simulated_wheel_speeds(with_imu: tuple[Campaign, SimulatedEvent]) -> None:
    campaign, event = with_imu
    omega = event.recording.omega_radps
    r = campaign.vehicle.wheel_radius_m
    # the first samples roll freely at the event speed, within the radius mismatch
    assert_allclose(omega[0] * r, event.spec.speed_mps, rtol=0.02, err_msg='initial speed')
    # at the end the braked front-left reads far below the free wheels
    assert omega[-1, 0] < 0.2 * omega[-1, 2], f'end speeds {omega[-1]}'
    free_slip = omega[-1, 1] / omega[-1, 2:].mean() - 1
    assert abs(free_slip) < 0.02, f'free front-right off the rear by {free_slip}'


def test_simulated_imu(with_imu: tuple[Campaign, SimulatedEvent]) -> None:
    _, event = with_imu
    rec = event.recording
    assert_array_equal(rec.imu_stamps_ns, rec.wheel_stamps_ns)
    assert rec.imu_accel_mps2.shape == rec.wheel_stamps_ns.shape
    t = (rec.wheel_stamps_ns - rec.wheel_stamps_ns[0]) / NS_PER_S
    coasting = t < 0.2
    # coasting: drag and rolling resistance, about -0.2 m/s^2, plus 0.05 noise, 0.02 bias
    assert abs(rec.imu_accel_mps2[coasting].mean() + 0.2) < 0.15
    assert rec.imu_accel_mps2.min() < -2.5, 'the braking does not show on the IMU'


def test_simulated_truth_and_label(with_imu: tuple[Campaign, SimulatedEvent]) -> None:
    _, event = with_imu
    label, spec = event.label, event.spec
    assert event.recording.truth_mu_max == label['mu_max']
    assert_allclose(label['mu_max'], spec.mu_max, rtol=1e-12, err_msg='brush peak = draw')
    assert label['wheel'] == 'wheel_fl'
    assert label['bag'] == spec.name == 'event_000_dry'
    assert label['surface'] == 'dry' and label['seed'] == spec.seed
    # the wheel locks, so the demand reaches the peak
    assert_allclose(label['peak_demand'], label['mu_max'], rtol=1e-3, err_msg='peak demand')


def test_simulation_without_imu_or_truth(
    bare: tuple[Campaign, SimulatedEvent], with_imu: tuple[Campaign, SimulatedEvent]
) -> None:
    _, event = bare
    rec = event.recording
    assert rec.truth_mu_max is None
    assert rec.imu_stamps_ns.size == 0 and rec.imu_accel_mps2.size == 0
    # the road and the wheels are the same draw as with the IMU
    assert event.label['mu_max'] == with_imu[1].label['mu_max']
    assert rec.omega_radps.shape[1] == 4


def test_simulate_event_is_deterministic(with_imu: tuple[Campaign, SimulatedEvent]) -> None:
    campaign, event = with_imu
    again = simulate_event(campaign, campaign.events()[0])
    assert_array_equal(again.recording.omega_radps, event.recording.omega_radps)
    assert_array_equal(again.recording.imu_accel_mps2, event.recording.imu_accel_mps2)
    assert again.label == event.label
