"""vehicle_sim_node plays a two-event campaign on one timeline, with /clock, at 10x."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64

from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.nodes.common import LATCHED_QOS, PIPELINE_QOS, stamp_to_ns
from tirefriction_ros.nodes.vehicle_sim_node import VehicleSimNode
from tirefriction_ros.sim.scenario import load_campaign, simulate_event

if TYPE_CHECKING:
    from collections.abc import Callable
    from pathlib import Path

    from rclpy.context import Context
    from rclpy.executors import Executor

RATE = 10.0
GAP_S = 0.3
CAMPAIGN = {
    'name': 'tiny', 'seed': 11, 'speed_mps': [12.0, 14.0], 'ramp_s': [0.6, 0.8],
    'coast_s': 0.2,
    'surfaces': [{'name': 'dry', 'count': 1, 'mu_max': [0.9, 1.0], 'stiffness': [30.0, 32.0]},
                 {'name': 'wet', 'count': 1, 'mu_max': [0.5, 0.6], 'stiffness': [26.0, 28.0]}],
}


def spin_until(executor: Executor, condition: Callable[[], bool], timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not condition():
        executor.spin_once(timeout_sec=0.01)
    return condition()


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
    # deep queues, so that the probe drops no sample
    probe.create_subscription(
        JointState, '/vehicle/wheel_speeds',
        lambda m: wheels.append((time.monotonic(), m)),
        QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT),
    )
    probe.create_subscription(Imu, '/vehicle/imu', imu.append,
                              QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT))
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
    try:
        assert spin_until(executor, lambda: node.done, 60.0), node.state
        spin_until(executor, lambda: any('campaign done' in s for s in statuses), 3.0)
    finally:
        executor.remove_node(node)
        executor.remove_node(probe)
        probe.destroy_node()
        node.destroy_node()

    expected = sum(e.recording.wheel_stamps_ns.size for e in events)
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
