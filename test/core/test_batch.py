"""The vectorised offline estimator equals the streaming pipeline, events and points.

`estimate_recording` runs `tirefriction_ros.core.batch`; `estimate_streaming`
feeds the same recording through the live nodes' `FrictionPipeline`. Every
numeric field of every event record, every event's samples and k_cut curve,
and every slip-curve point must agree to 1e-9, on the committed bags, on
simulated scenarios of every kind, and on seeded hostile recordings. (The
early k_cut records of an event are fits of a few samples whose mu hardly
varies; they amplify a rounding difference in mu some 1e7 times, so the
two paths must compute the points alike to the last bit, and they do.)
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from tirefriction_ros.bagio import read_recording
from tirefriction_ros.core.batch import estimate_batch, segment_events
from tirefriction_ros.core.events import BrakingEventDetector, EndReason, SlipSample
from tirefriction_ros.core.params import (
    ClassifierParams,
    EstimatorConfig,
    EventParams,
    ObserverParams,
    RegressionParams,
    VehicleParams,
    WheelParams,
)
from tirefriction_ros.core.pipeline import estimate_recording, estimate_streaming
from tirefriction_ros.sim.scenario import load_campaign, simulate_event
from tirefriction_ros.tools.accuracy import (
    REFERENCE_RATE_HZ,
    SCENARIOS,
    scenario_setup,
    strip_recording,
)

if TYPE_CHECKING:
    from tirefriction_ros.core.estimator import EventEstimate
    from tirefriction_ros.core.observer import SlipCurvePoint
    from tirefriction_ros.core.recording import VehicleRecording

ROOT = Path(__file__).resolve().parents[2]
BAGS = ROOT / 'bags'
BAG_PATHS = [
    *sorted(p.parent.name + '/' + p.name for p in (BAGS / 'paper').iterdir() if p.is_dir()),
    'surface_change/surface_change',
    'dataspeed/event_000_dry_dataspeed',
]
RTOL = 1e-9
ATOL = 1e-12


def _close(a: float | None, b: float | None, what: str) -> None:
    if a is None or b is None:
        assert a is None and b is None, what
        return
    assert math.isclose(a, b, rel_tol=RTOL, abs_tol=ATOL), f'{what}: {a!r} != {b!r}'


def assert_same_events(stream: list[EventEstimate], batch: list[EventEstimate]) -> None:
    assert len(stream) == len(batch), f'{len(stream)} streaming and {len(batch)} batch events'
    for i, (x, y) in enumerate(zip(stream, batch, strict=True)):
        rx, ry = x.to_record(), y.to_record()
        assert rx.keys() == ry.keys()
        for key, value in rx.items():
            what = f'event {i} ({x.wheel}) {key}'
            if isinstance(value, float) or isinstance(ry[key], float):
                _close(value, ry[key], what)
            else:
                assert value == ry[key], f'{what}: {value!r} != {ry[key]!r}'
        assert len(x.samples) == len(y.samples), f'event {i}: samples'
        if x.samples:
            np.testing.assert_allclose(np.array(x.samples), np.array(y.samples),
                                       rtol=RTOL, atol=ATOL, err_msg=f'event {i}: samples')
        for field in ('mu_cut', 'k', 'delta', 'n'):
            np.testing.assert_allclose(getattr(x.curve, field), getattr(y.curve, field),
                                       rtol=RTOL, atol=ATOL, err_msg=f'event {i}: curve {field}')


def assert_same_points(stream: list[SlipCurvePoint], batch: list[SlipCurvePoint]) -> None:
    assert [p.stamp_ns for p in stream] == [p.stamp_ns for p in batch]
    for field in ('speed_mps', 'accel_mps2', 'speed_std_mps', 'slip', 'fx_n', 'nz_n', 'mu'):
        np.testing.assert_allclose(
            np.array([getattr(p, field) for p in stream]),
            np.array([getattr(p, field) for p in batch]),
            rtol=RTOL, atol=ATOL, err_msg=f'points: {field}')


def assert_equivalent(recording: VehicleRecording, config: EstimatorConfig, *,
                      vectorised: bool = True) -> list[EventEstimate]:
    """Batch equals streaming; ``vectorised``: without falling back to streaming."""
    stream = estimate_streaming(recording, config, keep_points=True)
    batch = estimate_batch(recording, config, keep_points=True)
    if vectorised:
        assert batch is not None, 'the vectorised path fell back to streaming'
    else:
        assert batch is None, 'expected the streaming fallback'
        batch = estimate_recording(recording, config, keep_points=True)
    assert_same_events(stream[0], batch[0])
    assert_same_points(stream[1], batch[1])
    return batch[0]


@functools.cache
def bag(name: str) -> VehicleRecording:
    return read_recording(BAGS / name)


@pytest.mark.parametrize('name', BAG_PATHS)
def test_committed_bags(name: str) -> None:
    events = assert_equivalent(bag(name), EstimatorConfig())
    assert events, 'every committed bag holds a braking'


@pytest.mark.parametrize('config', [
    EstimatorConfig(observer=ObserverParams(use_imu=True)),
    EstimatorConfig(classifier=ClassifierParams(method='likelihood')),
    EstimatorConfig(regression=RegressionParams(forgetting=0.98)),
    EstimatorConfig(events=EventParams(pre_roll_s=0.0, release_hold_s=0.0, min_duration_s=0.0)),
    EstimatorConfig(wheels=WheelParams(braked=('wheel_fl', 'wheel_fr'))),
    EstimatorConfig(observer=ObserverParams(use_reference_speed=True, derivative_window=11,
                                            derivative_polyorder=3)),
    EstimatorConfig(observer=ObserverParams(tone_ring_correction=False, matched_slip=False)),
    EstimatorConfig(observer=ObserverParams(use_reference_speed=True, matched_slip=False)),
], ids=['use_imu', 'likelihood', 'forgetting', 'no_holds', 'two_braked', 'state_estimator',
        'uncorrected', 'unmatched_state_estimator'])
def test_configurations(config: EstimatorConfig) -> None:
    assert_equivalent(bag('surface_change/surface_change'), config)


@functools.cache
def all_wheel_brakings() -> tuple[tuple[VehicleRecording, ...], EstimatorConfig]:
    """One dry and one soapy braking of the all-wheel campaign, with every aid (as accuracy)."""
    campaign, config = scenario_setup(
        'all_wheel_reference', load_campaign(ROOT / 'config' / 'campaign_paper.yaml'),
        EstimatorConfig())
    campaign = dataclasses.replace(campaign, sensors=dataclasses.replace(
        campaign.sensors, reference_rate_hz=REFERENCE_RATE_HZ, brake_torque=True))
    events = campaign.events()
    return tuple(simulate_event(campaign, spec).recording
                 for spec in (events[0], events[-1])), config


def simulated(name: str) -> tuple[tuple[VehicleRecording, ...], EstimatorConfig]:
    """The brakings as scenario ``name`` sees them, and its configuration.

    The all-wheel scenarios share one simulated campaign and differ in the
    aids they keep (`strip_recording`) and their configuration.
    """
    recordings, _ = all_wheel_brakings()
    _, config = scenario_setup(
        name, load_campaign(ROOT / 'config' / 'campaign_paper.yaml'), EstimatorConfig())
    return tuple(strip_recording(r, name) for r in recordings), config


# the paper scenario's brakings are the committed bags of bags/paper
@pytest.mark.parametrize('name', [n for n in SCENARIOS if n != 'paper'])
def test_simulated_scenarios(name: str) -> None:
    recordings, config = simulated(name)
    for recording in recordings:
        events = assert_equivalent(recording, config)
        assert events
        assert len({e.wheel for e in events}) == 4, 'every wheel brakes'
        assert bool(recording.brake_stamps_ns.size) == (name == 'all_wheel_torque')
        assert bool(recording.ref_stamps_ns.size) == (name != 'observer_only')


def hostile(recording: VehicleRecording, seed: int) -> VehicleRecording:
    """The recording with NaN, dropped and reordered rows, a gap, spikes, bursts, a stuck wheel."""
    rng = np.random.default_rng(seed)
    stamps = recording.wheel_stamps_ns.copy()
    omega = recording.omega_radps.copy()
    n = stamps.size
    # NaN, negative and absurd speeds
    omega[rng.random(omega.shape) < 0.01] = math.nan
    omega[rng.integers(0, n, 3), rng.integers(0, 4, 3)] = -1.0
    omega[rng.integers(0, n, 2), 0] = 1e6
    # one-sample spikes and dropouts: glitches, some in a row
    spikes = rng.integers(0, n - 3, 6)
    omega[spikes, rng.integers(0, 4, 6)] *= 1.5
    omega[spikes[0]:spikes[0] + 3, 1] = 0.0
    # a stuck sensor: one wheel repeats its value for 0.15 s
    stuck = int(rng.integers(n // 4, n // 2))
    omega[stuck:stuck + 15, 2] = omega[stuck, 2]
    # repeated stamps and bursts closer than half a period
    repeat = rng.integers(1, n, 3)
    stamps[repeat] = stamps[repeat - 1]
    burst = rng.integers(1, n, 3)
    stamps[burst] = stamps[burst - 1] + 2_000_000
    # reordered stamps: swap neighbours
    swap = rng.integers(0, n - 1, 4)
    for i in swap:
        stamps[[i, i + 1]] = stamps[[i + 1, i]]
        omega[[i, i + 1]] = omega[[i + 1, i]]
    keep = rng.random(n) > 0.03  # dropped rows
    # a gap of 0.3 s in the middle of the drive
    middle = int(rng.integers(n // 3, 2 * n // 3))
    keep[middle:middle + 30] = False
    imu = recording.imu_accel_mps2.copy()
    if imu.size:
        imu[rng.random(imu.size) < 0.02] = math.nan
        imu[rng.integers(0, imu.size, 2)] = 500.0  # a saturated IMU
    return dataclasses.replace(recording, wheel_stamps_ns=stamps[keep], omega_radps=omega[keep],
                               imu_accel_mps2=imu)


@pytest.mark.parametrize('seed', range(6))
def test_hostile_recordings(seed: int) -> None:
    source = bag(BAG_PATHS[seed % len(BAG_PATHS)])
    recording = hostile(source, seed)
    assert_equivalent(recording, EstimatorConfig())
    assert_equivalent(recording, EstimatorConfig(observer=ObserverParams(use_imu=True)))
    assert_equivalent(recording, EstimatorConfig(wheels=WheelParams(
        braked=('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr'), reference=())))
    assert_equivalent(recording, EstimatorConfig(observer=ObserverParams(
        tone_ring_correction=False, matched_slip=False)))


@pytest.mark.parametrize('name', ['all_wheel_reference', 'all_wheel_torque'])
def test_hostile_aids(name: str) -> None:
    recordings, config = simulated(name)
    rng = np.random.default_rng(7)
    recording = hostile(recordings[0], 7)
    ref = recording.ref_speed_mps.copy()
    ref[rng.random(ref.size) < 0.1] = math.nan
    brake = recording.brake_nm.copy()
    if brake.size:
        brake[rng.random(brake.shape) < 0.05] = math.nan
    recording = dataclasses.replace(recording, ref_speed_mps=ref, brake_nm=brake)
    assert_equivalent(recording, config)
    imu = dataclasses.replace(config, observer=dataclasses.replace(config.observer, use_imu=True))
    assert_equivalent(recording, imu)
    unmatched = dataclasses.replace(config, observer=dataclasses.replace(config.observer,
                                                                       matched_slip=False))
    assert_equivalent(recording, unmatched)


def test_a_restart_inside_a_recording_falls_back_to_streaming() -> None:
    source = bag('paper/event_000_dry')
    # the drive twice, the second time from the same clock (a looping replay)
    twice = dataclasses.replace(
        source,
        wheel_stamps_ns=np.concatenate([source.wheel_stamps_ns, source.wheel_stamps_ns]),
        omega_radps=np.concatenate([source.omega_radps, source.omega_radps]),
    )
    assert assert_equivalent(twice, EstimatorConfig(), vectorised=False)


@pytest.mark.parametrize('hostile_seed', [None, 3])
def test_the_tone_ring_correction_runs_as_a_pre_pass(hostile_seed: int | None) -> None:
    config = EstimatorConfig()
    config = dataclasses.replace(
        config, observer=dataclasses.replace(config.observer, tone_ring_correction=True))
    recording = bag('paper/event_000_dry')
    if hostile_seed is not None:
        recording = hostile(recording, hostile_seed)
    assert assert_equivalent(recording, config)
    # the correction changes the points
    plain = dataclasses.replace(
        config, observer=dataclasses.replace(config.observer, tone_ring_correction=False))
    off = estimate_batch(recording, plain, keep_points=True)
    on = estimate_batch(recording, config, keep_points=True)
    assert off is not None and on is not None
    assert not np.array_equal([p.slip for p in off[1]], [p.slip for p in on[1]])


def test_segmentation_follows_the_detector() -> None:
    rng = np.random.default_rng(3)
    params = EventParams()
    n = 8000
    stamps = np.cumsum(rng.choice([10_000_000, 250_000_000], n, p=[0.995, 0.005]))
    # brakings of 1.5 s every 3 s, with noise: releases, locks and gaps all occur
    phase = np.sin(2.0 * np.pi * stamps / 3e9) * rng.uniform(0.3, 1.0, n // 400).repeat(400)
    mu = -0.6 * np.clip(phase, 0.0, None) + rng.normal(0.0, 0.01, n)
    s = mu / 25.0 + rng.normal(0.0, 0.01, n) - (rng.random(n) < 0.01) * 0.3
    detector = BrakingEventDetector(params, -1)
    expected = []
    first = start = -1
    for i, (t, m, x) in enumerate(zip(stamps.tolist(), mu.tolist(), s.tolist(), strict=True)):
        update = detector.push(SlipSample(t, m, x))
        if update.ended is not None:
            expected.append((first, start, i, update.ended))
        if update.started:
            start, first = i, i - len(update.started) + 1
    update = detector.finish()
    if update.ended is not None:
        expected.append((first, start, n, update.ended))
    got = [(g.first, g.start, g.end, g.reason) for g in segment_events(stamps, mu, s, params)]
    assert len(expected) > 20
    assert {r for *_, r in expected} >= {EndReason.LOCK, EndReason.GAP, EndReason.RELEASE}
    assert got == expected


def test_load_model_steps_with_numpy_where_the_scalar_sum_would_differ(monkeypatch) -> None:
    from tirefriction_ros.core import batch

    monkeypatch.setattr(batch, '_scalar_product_is_exact', lambda ad: False)
    batch._scalar_step.cache_clear()
    try:
        for config in (EstimatorConfig(), EstimatorConfig(observer=ObserverParams(use_imu=True))):
            assert_equivalent(bag('paper/event_000_dry'), config)
        assert batch._scalar_step.cache_info().currsize > 0
        assert all(batch._scalar_step(VehicleParams(), dt) is None for dt in (0.01, 0.02))
    finally:
        batch._scalar_step.cache_clear()


@pytest.mark.parametrize('rows', [0, 1, 15, 40])
def test_short_and_empty_recordings(rows: int) -> None:
    source = bag('paper/event_000_dry')
    short = dataclasses.replace(source, wheel_stamps_ns=source.wheel_stamps_ns[100:100 + rows],
                                omega_radps=source.omega_radps[100:100 + rows])
    assert_equivalent(short, EstimatorConfig())
    assert_equivalent(short, EstimatorConfig(wheels=WheelParams(
        braked=('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr'), reference=())))


def test_unusable_and_reordered_columns() -> None:
    source = bag('paper/event_000_dry')
    nan = dataclasses.replace(source, omega_radps=np.full_like(source.omega_radps, math.nan))
    assert_equivalent(nan, EstimatorConfig())
    order = [3, 1, 0, 2]
    shuffled = dataclasses.replace(source, wheel_names=tuple(source.wheel_names[i] for i in order),
                                   omega_radps=source.omega_radps[:, order])
    assert assert_equivalent(shuffled, EstimatorConfig())
