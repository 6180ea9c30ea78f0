"""The slip estimator node against the offline observer, with IMU and reference speed."""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest
from geometry_msgs.msg import AccelStamped, TwistStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_fixtures import spin_until
from sensor_msgs.msg import Imu, JointState

from tirefriction_ros.core.batch import imu_before
from tirefriction_ros.core.observer import IMU_MAX_AGE_S, plausible_imu
from tirefriction_ros.core.params import EstimatorConfig, ObserverParams
from tirefriction_ros.core.pipeline import estimate_recording, latest_before
from tirefriction_ros.nodes.common import PIPELINE_QOS, ns_to_stamp, stamp_to_ns
from tirefriction_ros.nodes.slip_estimator_node import AidBuffer, SlipEstimatorNode, wheel_speeds
from tirefriction_ros.sim.scenario import load_campaign, simulate_event

if TYPE_CHECKING:
    from collections.abc import Iterator

    from rclpy.context import Context

    from tirefriction_ros.core.recording import VehicleRecording

CAMPAIGN = Path(__file__).resolve().parents[2] / 'config' / 'campaign_paper.yaml'
NAMES = ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')
BURST = 20




@functools.cache
def recording() -> VehicleRecording:
    """One seeded dry event, with a radar speed stamped 5 ms after each wheel sample."""
    campaign = load_campaign(CAMPAIGN)
    first, second = campaign.surfaces
    campaign = dataclasses.replace(campaign, surfaces=(
        dataclasses.replace(first, count=1), dataclasses.replace(second, count=0)))
    rec = simulate_event(campaign, campaign.events()[0]).recording
    rng = np.random.default_rng(7)
    rear = rec.columns(('wheel_rl', 'wheel_rr')).mean(axis=1) * campaign.vehicle.wheel_radius_m
    return dataclasses.replace(
        rec, ref_stamps_ns=rec.wheel_stamps_ns + 5_000_000,
        ref_speed_mps=rear + rng.normal(0.0, 0.02, rear.size),
    )


def test_aid_buffer_matches_latest_before() -> None:
    rng = np.random.default_rng(3)
    stamps = np.sort(rng.choice(10_000, 200, replace=False)).astype(np.int64)
    values = rng.normal(size=200)
    buffer = AidBuffer()
    for i in rng.permutation(200):  # aids may arrive out of order
        buffer.add(int(stamps[i]), float(values[i]))
    # random instants, and exactly at each stamp, where that sample counts
    at = np.concatenate([rng.integers(-100, 10_100, 500), stamps])
    expected = latest_before(stamps, values, at)
    got = [buffer.latest_before(int(t)) for t in at]
    np.testing.assert_array_equal(got, expected, err_msg='live lookup differs from offline')
    assert math.isnan(buffer.latest_before(int(stamps[0]) - 1))
    twice = AidBuffer()
    twice.add(5, 1.0)
    twice.add(5, 2.0)
    dup = latest_before(np.array([5, 5]), np.array([1.0, 2.0]), np.array([5]))
    assert twice.latest_before(5) == dup[0] == 2.0, 'equal stamps: the later arrival'


def test_imu_buffer_drops_implausible_samples_as_imu_before_does() -> None:
    rng = np.random.default_rng(5)
    stamps = np.cumsum(rng.integers(5_000_000, 15_000_000, 300)).astype(np.int64)
    values = rng.normal(-3.0, 1.0, 300)
    values[rng.random(300) < 0.1] = np.nan
    values[rng.random(300) < 0.05] = 156.9  # a saturated sensor
    values[100:120] = np.nan  # a lost sensor: the last good sample goes stale
    buffer = AidBuffer(max_age_s=IMU_MAX_AGE_S, usable=plausible_imu)
    for stamp, value in zip(stamps.tolist(), values.tolist(), strict=True):
        buffer.add(stamp, value)
    at = np.concatenate([rng.integers(0, int(stamps[-1]) + 10**8, 500), stamps])
    expected = imu_before(stamps, values, at)
    got = [buffer.latest_before(int(t)) for t in at]
    np.testing.assert_array_equal(got, expected, err_msg='live lookup differs from offline')
    assert np.all(np.abs(expected[np.isfinite(expected)]) < 20.0), 'an implausible value is used'
    assert math.isnan(buffer.latest_before(int(stamps[119]))), 'a lost IMU is held too long'
    assert buffer.unusable == int(np.sum(~np.isfinite(values) | (np.abs(values) > 20.0)))


def test_wheel_columns_are_found_by_name() -> None:
    msg = JointState(name=['wheel_rr', 'wheel_fl', 'extra', 'wheel_rl', 'wheel_fr'],
                     velocity=[4.0, 1.0, 9.0, 3.0, 2.0])
    np.testing.assert_array_equal(wheel_speeds(msg, NAMES), [1.0, 2.0, 3.0, 4.0])
    assert wheel_speeds(JointState(name=list(NAMES[:3]), velocity=[1.0] * 3), NAMES) is None
    assert wheel_speeds(JointState(name=list(NAMES), velocity=[1.0] * 3), NAMES) is None


class Rig:
    """A slip estimator node, sources of its inputs and collectors of its outputs."""

    def __init__(self, context: Context, overrides: list[Parameter]) -> None:
        self.node = SlipEstimatorNode(context=context, parameter_overrides=overrides)
        self.probe = Node('slip_probe', context=context)
        self.wheels = self.probe.create_publisher(
            JointState, '/tirefriction/wheel_speeds', PIPELINE_QOS
        )
        self.imu = self.probe.create_publisher(Imu, '/vehicle/imu', PIPELINE_QOS)
        self.ref = self.probe.create_publisher(
            TwistStamped, '/vehicle/reference_speed', PIPELINE_QOS
        )
        self.curve: list[JointState] = []
        self.speed: list[TwistStamped] = []
        self.accel: list[AccelStamped] = []
        self.probe.create_subscription(
            JointState, '/tirefriction/slip_curve', self.curve.append, PIPELINE_QOS
        )
        self.probe.create_subscription(
            TwistStamped, '/tirefriction/ground_speed', self.speed.append, PIPELINE_QOS
        )
        self.probe.create_subscription(
            AccelStamped, '/tirefriction/acceleration', self.accel.append, PIPELINE_QOS
        )
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        pubs = (self.wheels, self.imu, self.ref, self.node.curve_pub, self.node.speed_pub,
                self.node.accel_pub)
        assert spin_until(self.executor, lambda: all(
            p.get_subscription_count() >= 1 for p in pubs)), 'discovery timed out'

    def feed(self, rec: VehicleRecording) -> None:
        """Publish the recording in bursts: each burst's aids first, then its wheel speeds."""
        n = rec.wheel_stamps_ns.size
        for start in range(0, n, BURST):
            stop = min(start + BURST, n)
            aids = self.node.imu.received + self.node.reference.received
            for i in range(start, stop):
                if i < rec.imu_stamps_ns.size:
                    msg = Imu()
                    ns_to_stamp(int(rec.imu_stamps_ns[i]), msg.header.stamp)
                    msg.linear_acceleration.x = float(rec.imu_accel_mps2[i])
                    self.imu.publish(msg)
                    aids += 1
                if i < rec.ref_stamps_ns.size:
                    ref = TwistStamped()
                    ns_to_stamp(int(rec.ref_stamps_ns[i]), ref.header.stamp)
                    ref.twist.linear.x = float(rec.ref_speed_mps[i])
                    self.ref.publish(ref)
                    aids += 1
            assert spin_until(self.executor, lambda t=aids: (
                self.node.imu.received + self.node.reference.received >= t)), 'aids lost'
            for i in range(start, stop):
                wheels = JointState(name=list(rec.wheel_names),
                                    velocity=rec.omega_radps[i].tolist())
                ns_to_stamp(int(rec.wheel_stamps_ns[i]), wheels.header.stamp)
                self.wheels.publish(wheels)
            assert spin_until(self.executor, lambda s=stop: self.node.wheel_rate.total >= s), (
                f'slip estimator received {self.node.wheel_rate.total} of {stop} samples'
            )

    def close(self) -> None:
        self.executor.shutdown()
        self.probe.destroy_node()
        self.node.destroy_node()


@pytest.fixture
def rig(ros_context: Context) -> Iterator[Rig]:
    rig = Rig(ros_context, [Parameter('observer.use_imu', value=True),
                            Parameter('observer.use_reference_speed', value=True)])
    yield rig
    rig.close()


def test_points_equal_offline_observer(rig: Rig) -> None:
    rec = recording()
    config = EstimatorConfig(observer=ObserverParams(use_imu=True, use_reference_speed=True))
    _, points = estimate_recording(rec, config, keep_points=True)
    rig.feed(rec)
    n = len(points)
    assert spin_until(rig.executor, lambda: min(
        len(rig.curve), len(rig.speed), len(rig.accel)) >= n)
    assert len(rig.curve) == n > 300
    stamps = [stamp_to_ns(m.header.stamp) for m in rig.curve]
    assert stamps == [p.stamp_ns for p in points], 'points carry their source stamps'
    assert [stamp_to_ns(m.header.stamp) for m in rig.speed] == stamps
    assert [stamp_to_ns(m.header.stamp) for m in rig.accel] == stamps
    # the wheels, then the ground speed and its standard deviation (the variance gate's)
    assert all(list(m.name) == [*NAMES, 'ground_speed'] for m in rig.curve)
    for key, live, ref in (
        ('slip', [m.position[:4] for m in rig.curve], [p.slip for p in points]),
        ('mu', [m.velocity[:4] for m in rig.curve], [p.mu for p in points]),
        ('nz_n', [m.effort[:4] for m in rig.curve], [p.nz_n for p in points]),
        ('curve speed', [m.velocity[4] for m in rig.curve], [p.speed_mps for p in points]),
        ('speed_std_mps', [m.effort[4] for m in rig.curve], [p.speed_std_mps for p in points]),
        ('speed_mps', [m.twist.linear.x for m in rig.speed], [p.speed_mps for p in points]),
        ('accel_mps2', [m.accel.linear.x for m in rig.accel], [p.accel_mps2 for p in points]),
    ):
        np.testing.assert_allclose(np.asarray(live), np.asarray(ref), rtol=1e-12, atol=0.0,
                                   err_msg=f'{key}: live differs from offline')
    # the aids were really used: without them the points differ
    _, plain = estimate_recording(rec, EstimatorConfig(), keep_points=True)
    assert not np.allclose([p.accel_mps2 for p in plain[:n]], [p.accel_mps2 for p in points])
    _, _, health = rig.node.health()
    assert health['points'] == n
    assert health['samples_with_imu'] == rec.wheel_stamps_ns.size
    assert health['samples_with_reference'] == rec.wheel_stamps_ns.size - 1, 'first: none yet'


def test_invalid_window_is_refused_and_valid_change_reconfigures(rig: Rig) -> None:
    differentiator = rig.node.observer.differentiator
    result = rig.node.set_parameters([Parameter('observer.derivative_window', value=20)])[0]
    assert not result.successful
    assert 'observer.derivative_window' in result.reason
    assert rig.node.observer.differentiator is differentiator
    result = rig.node.set_parameters([Parameter('observer.derivative_window', value=11)])[0]
    assert result.successful, result.reason
    assert rig.node.observer.differentiator is not differentiator, 'a new window, new filter'
    assert rig.node.observer.differentiator.half == 5
    assert rig.node.config.observer.derivative_window == 11
    differentiator = rig.node.observer.differentiator
    result = rig.node.set_parameters([Parameter('observer.min_speed_mps', value=3.0)])[0]
    assert result.successful, result.reason
    assert rig.node.observer.differentiator is differentiator, 'the filter state is kept'
    assert rig.node.observer.config.observer.min_speed_mps == 3.0


def test_the_learnt_tone_rings_outlive_the_node(ros_context: Context, tmp_path: Path) -> None:
    state = tmp_path / 'rings' / 'state.json'
    overrides = [Parameter('observer.tone_ring_correction', value=True),
                 Parameter('observer.tone_ring_state_file', value=str(state))]
    rec = recording()
    node = SlipEstimatorNode(context=ros_context, parameter_overrides=overrides)
    try:
        assert node.ring_memory is not None and not node.ring_memory.known.any()
        for stamp, omega in zip(rec.wheel_stamps_ns.tolist(), rec.omega_radps, strict=True):
            node.push_wheel_speeds(stamp, omega)
        assert state.exists(), 'nothing written once the braked wheel locked'
        learnt = node.ring_memory.errors_rad.copy()
    finally:
        node.destroy_node()
    again = SlipEstimatorNode(context=ros_context, parameter_overrides=overrides)
    try:
        assert again.ring_memory is not None and again.ring_memory.known.any()
        known = again.ring_memory.known
        np.testing.assert_array_equal(again.ring_memory.errors_rad[known], learnt[known])
    finally:
        again.destroy_node()
    state.write_text('{"teeth": 50, "wheels": 4}')
    fresh = SlipEstimatorNode(context=ros_context, parameter_overrides=overrides)
    try:
        assert fresh.ring_memory is not None and not fresh.ring_memory.known.any()
    finally:
        fresh.destroy_node()
