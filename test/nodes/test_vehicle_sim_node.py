"""vehicle_sim_node plays a two-event campaign on one timeline, with /clock, at 10x."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_fixtures import spin_until
from ros_process import STARTED, RosProcess
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64

from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.nodes.common import LATCHED_QOS, PIPELINE_QOS, stamp_to_ns
from tirefriction_ros.nodes.vehicle_sim_node import VehicleSimNode
from tirefriction_ros.sim.scenario import load_campaign, simulate_event

if TYPE_CHECKING:
    from rclpy.context import Context

RATE = 10.0
GAP_S = 0.3
CAMPAIGN = {
    'name': 'tiny', 'seed': 11, 'speed_mps': [12.0, 14.0], 'ramp_s': [0.6, 0.8],
    'coast_s': 0.2,
    'surfaces': [{'name': 'dry', 'count': 1, 'mu_max': [0.9, 1.0], 'stiffness': [30.0, 32.0]},
                 {'name': 'wet', 'count': 1, 'mu_max': [0.5, 0.6], 'stiffness': [26.0, 28.0]}],
}
#: Generous limits for waiting on conditions; a slow machine takes longer, not fails.
TIMEOUT_S = 120.0


def reliable(endpoint: str, depth: int = 1000) -> list[Parameter]:
    """QoS overrides that make the sensor streams reliable and deep."""
    return [Parameter(f'qos_overrides.{topic}.{endpoint}.{policy}', value=value)
            for topic in ('/vehicle/wheel_speeds', '/vehicle/imu')
            for policy, value in (('reliability', 'reliable'), ('depth', depth))]


@pytest.fixture
def campaign_file(tmp_path: Path) -> Path:
    path = tmp_path / 'tiny.yaml'
    path.write_text(yaml.safe_dump(CAMPAIGN))
    return path


def test_plays_campaign_on_one_timeline(ros_context: Context, campaign_file: Path) -> None:
    campaign = load_campaign(campaign_file)
    events = [simulate_event(campaign, spec) for spec in campaign.events()]
    node = VehicleSimNode(context=ros_context, parameter_overrides=[
        Parameter('campaign', value=str(campaign_file)),
        Parameter('rate', value=RATE),
        Parameter('gap_s', value=GAP_S),
        Parameter('publish_clock', value=True),
        # at 10x real time best effort may drop samples: reliable, so that all can be counted
        *reliable('publisher'),
    ])
    probe = Node('sim_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    wheels: list[tuple[float, JointState]] = []
    imu: list[Imu] = []
    truth: list[float] = []
    clock: list[tuple[float, int]] = []
    statuses: list[str] = []
    # reliable and deep queues, so that the probe loses no sample however slow it is
    deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
    probe.create_subscription(JointState, '/vehicle/wheel_speeds',
                              lambda m: wheels.append((time.monotonic(), m)), deep)
    probe.create_subscription(Imu, '/vehicle/imu', imu.append, deep)
    probe.create_subscription(Float64, '/vehicle/truth/mu_max', lambda m: truth.append(m.data),
                              LATCHED_QOS)
    probe.create_subscription(Clock, '/clock',
                              lambda m: clock.append((time.monotonic(), stamp_to_ns(m.clock))),
                              PIPELINE_QOS)
    probe.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda m: statuses.extend(s.message for s in m.status if s.name.startswith('vehicle_sim')),
        10,
    )
    expected = sum(e.recording.wheel_stamps_ns.size for e in events)

    def all_arrived() -> bool:
        return (node.done and len(wheels) >= expected and len(imu) >= expected
                and any('campaign done' in s for s in statuses))

    try:
        assert spin_until(executor, all_arrived, TIMEOUT_S), (
            f'{node.state}; received {len(wheels)} wheel and {len(imu)} IMU samples of '
            f'{expected}, statuses {statuses[-3:]}'
        )
    finally:
        executor.remove_node(node)
        executor.remove_node(probe)
        probe.destroy_node()
        node.destroy_node()

    stamps = np.array([stamp_to_ns(m.header.stamp) for _, m in wheels])
    assert stamps.size == expected
    assert len(imu) == expected
    assert np.all(np.diff(stamps) > 0), 'wheel stamps must only move forward'
    # the second event starts gap_s after the first ended, on the same timeline
    n0 = events[0].recording.wheel_stamps_ns.size
    np.testing.assert_allclose(
        (stamps[n0] - stamps[n0 - 1]) / 1e9,
        GAP_S + events[1].recording.wheel_stamps_ns[0] / 1e9, rtol=0, atol=1e-9,
    )
    np.testing.assert_allclose(
        np.array([m.velocity for _, m in wheels]),
        np.vstack([e.recording.omega_radps for e in events]), rtol=0, atol=0,
    )
    assert truth == pytest.approx([e.spec.mu_max for e in events], abs=1e-12)
    clock_ns = np.array([c for _, c in clock])
    assert np.all(np.diff(clock_ns) >= 0) and clock_ns[-1] >= stamps[-1]
    assert any('campaign done' in s for s in statuses), statuses


def test_rejects_missing_campaign(ros_context: Context, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match='does not exist'):
        VehicleSimNode(context=ros_context, parameter_overrides=[
            Parameter('campaign', value=str(tmp_path / 'missing.yaml')),
        ])


def test_sensor_streams_are_best_effort_unless_overridden(ros_context: Context,
                                                          campaign_file: Path) -> None:
    for overrides, wanted in (([], ReliabilityPolicy.BEST_EFFORT),
                              (reliable('publisher'), ReliabilityPolicy.RELIABLE)):
        node = VehicleSimNode(context=ros_context, parameter_overrides=[
            Parameter('campaign', value=str(campaign_file)), *overrides,
        ])
        try:
            for publisher in (node.wheel_publisher, node.imu_publisher):
                assert publisher is not None
                assert publisher.qos_profile.reliability == wanted, overrides
        finally:
            node.destroy_node()


def test_sigint_while_simulating_ends_the_process_at_once(tmp_path: Path) -> None:
    # 20 events of 60 s coasting, each half a second of integration or more: the first is
    # played while the others are simulated, so that SIGINT comes while one is; waiting for
    # it would show in the log line below (with two events the second could be done first)
    path = tmp_path / 'long.yaml'
    surfaces = [{**surface, 'count': 10} for surface in CAMPAIGN['surfaces']]
    path.write_text(yaml.safe_dump({**CAMPAIGN, 'coast_s': 60.0, 'speed_mps': [30.0, 30.0],
                                    'surfaces': surfaces}))
    exe = Path(sys.executable).with_name('vehicle_sim_node')
    with RosProcess([str(exe), '--ros-args', '-p', f'campaign:={path}'], cwd=tmp_path) as proc:
        assert proc.wait_for(STARTED, TIMEOUT_S), f'not started:\n{proc.output}'
        status, elapsed = proc.interrupt(TIMEOUT_S)
    report = f'exit status {status} {elapsed:.2f} s after SIGINT:\n{proc.output}'
    assert status == 0, report
    assert 'simulation stopped before the campaign was simulated' in proc.output, report
    assert 'Traceback' not in proc.output, report
