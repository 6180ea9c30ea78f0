"""The bad-input catalogue, live: real rclpy nodes under time going back, defects, changes.

- ROS time (``/clock``) going back: each estimator node restarts its stage
  and says so on ``/diagnostics``;
- a looping replay through the composed pipeline: every node restarts once
  per loop, and each loop's decisions equal the offline evaluation;
- a parameter change in the middle of a braking, through ``set_parameters``:
  the classifier values decide the live event, the segmentation and fit
  values wait for it to end; an invalid change is refused with its reason;
- a defect in a callback is counted and reported, and the node goes on.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest
import ros_fixtures
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from reliability_data import drive, evaluate
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from tirefriction_ros.core.estimator import EventEstimator
from tirefriction_ros.core.events import SlipSample
from tirefriction_ros.core.observer import SlipCurveObserver
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.core.pipeline import wheel_samples
from tirefriction_ros.nodes.common import ERROR, PIPELINE_QOS, ns_to_stamp
from tirefriction_ros.nodes.mu_max_classifier_node import MuMaxClassifierNode
from tirefriction_ros.nodes.pipeline import make_nodes
from tirefriction_ros.nodes.slip_estimator_node import SlipEstimatorNode
from tirefriction_ros.nodes.wheel_speed_node import WheelSpeedNode

if TYPE_CHECKING:
    from collections.abc import Callable

    from conftest import Catalogue
    from rclpy.context import Context
    from rclpy.executors import Executor

    from tirefriction_ros.core.recording import VehicleRecording
    from tirefriction_ros.nodes.common import EstimatorNode


def spin_until(executor: Executor, condition: Callable[[], bool]) -> bool:
    return ros_fixtures.spin_until(executor, condition, timeout_s=20.0)


NAMES = ['wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr']


class Probe:
    """Publishes inputs and collects /diagnostics and the road estimates."""

    def __init__(self, context: Context) -> None:
        self.node = Node('reliability_probe', context=context)
        self.clock = self.node.create_publisher(Clock, '/clock', 10)
        self.wheels = self.node.create_publisher(JointState, '/vehicle/wheel_speeds',
                                                 PIPELINE_QOS)
        self.imu = self.node.create_publisher(Imu, '/vehicle/imu', PIPELINE_QOS)
        self.curve = self.node.create_publisher(JointState, '/tirefriction/slip_curve',
                                                PIPELINE_QOS)
        self.statuses: list[tuple[str, str, dict[str, str]]] = []
        self.estimates: list[dict[str, str]] = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
        self.node.create_subscription(DiagnosticArray, '/tirefriction/road_estimate',
                                      self._on_estimate, 50)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        self.statuses.extend((s.name, s.message, {kv.key: kv.value for kv in s.values})
                             for s in msg.status)

    def _on_estimate(self, msg: DiagnosticArray) -> None:
        self.estimates.extend({kv.key: kv.value for kv in s.values} for s in msg.status)

    def said(self, node: Node, text: str) -> bool:
        name = f'{node.get_name()}: health'
        return any(n == name and text in m for n, m, _ in self.statuses)


def wheel_message(stamp_ns: int, omega: Any) -> JointState:
    msg = JointState(name=NAMES, velocity=[float(x) for x in omega])
    ns_to_stamp(stamp_ns, msg.header.stamp)
    return msg


def curve_message(stamp_ns: int, mu: float, s: float) -> JointState:
    msg = JointState(name=NAMES, position=[s, 0.0, 0.0, 0.0], velocity=[mu, 0.0, 0.0, 0.0])
    ns_to_stamp(stamp_ns, msg.header.stamp)
    return msg


def clock_at(sec: int) -> Clock:
    return Clock(clock=Time(sec=sec, nanosec=0))


# --- /clock going back -----------------------------------------------------------------------

def _prepare(node: EstimatorNode, probe: Probe, executor: Executor) -> None:
    """Give the node some stream state to forget."""
    t0 = 1000 * 10**9
    if isinstance(node, WheelSpeedNode):
        probe.wheels.publish(wheel_message(t0, [60.0] * 4))
        assert spin_until(executor, lambda: node.validator.accepted == 1)
    elif isinstance(node, SlipEstimatorNode):
        imu = Imu()
        ns_to_stamp(t0, imu.header.stamp)
        probe.imu.publish(imu)
        assert spin_until(executor, lambda: node.imu.received == 1)
    else:
        for i in range(5):
            probe.curve.publish(curve_message(t0 + i * 10**7, -0.3, -0.02))
        assert spin_until(executor, lambda: node.estimators['wheel_fl'].live)


def _is_reset(node: EstimatorNode) -> bool:
    if isinstance(node, WheelSpeedNode):
        return node.validator.last_stamp_ns is None
    if isinstance(node, SlipEstimatorNode):
        return math.isnan(node.imu.latest_before(1000 * 10**9)) and node._last_stamp_ns is None
    return not any(e.live for e in node.estimators.values())


@pytest.mark.parametrize('cls', [WheelSpeedNode, SlipEstimatorNode, MuMaxClassifierNode])
def test_ros_time_going_back_restarts_the_node(catalogue: Catalogue, ros_context: Context,
                                               cls: type[EstimatorNode]) -> None:
    node = cls(context=ros_context,
               parameter_overrides=[Parameter('use_sim_time', value=True)])
    probe = Probe(ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    for n in (node, probe.node):
        executor.add_node(n)
    try:
        assert spin_until(executor, lambda: (
            probe.clock.get_subscription_count() >= 1
            and probe.wheels.get_subscription_count() + probe.imu.get_subscription_count()
            + probe.curve.get_subscription_count() >= 1
            and node.diagnostics.publisher.get_subscription_count() >= 1)), 'discovery'
        probe.clock.publish(clock_at(1000))
        assert spin_until(executor, lambda: node.get_clock().now().nanoseconds >= 1000 * 10**9)
        _prepare(node, probe, executor)
        assert not _is_reset(node)
        probe.clock.publish(clock_at(10))  # a looping replay starts again
        assert spin_until(executor, lambda: node.restarts == 1)
        assert node.last_restart == 'ROS time jumped back 990.000 s'
        assert _is_reset(node)
        assert spin_until(executor, lambda: probe.said(node, 'restarted: ROS time jumped back'))
        assert node.defects == 0
        catalogue.answer('correct')
    finally:
        executor.shutdown()
        probe.node.destroy_node()
        node.destroy_node()


# --- a looping replay through the composed pipeline ------------------------------------------

def test_looping_replay_restarts_every_node_and_decides_as_offline(
        catalogue: Catalogue, ros_context: Context) -> None:
    rec: VehicleRecording = drive(0)
    loops = 2
    nodes = make_nodes(context=ros_context)
    wheel, slip, classifier = nodes
    probe = Probe(ros_context)
    executor = EventsExecutor(context=ros_context)
    for n in (*nodes, probe.node):
        executor.add_node(n)
    try:
        # the composed stages hand samples on by direct calls: only the input is a topic
        assert spin_until(executor, lambda: (
            probe.wheels.get_subscription_count() >= 1
            and classifier.road_pub.get_subscription_count() >= 1)), 'discovery'
        published = 0
        for _ in range(loops):
            for i in range(rec.wheel_stamps_ns.size):
                probe.wheels.publish(wheel_message(int(rec.wheel_stamps_ns[i]),
                                                   rec.omega_radps[i]))
                published += 1
                if published % 10 == 0:
                    assert spin_until(executor, lambda p=published: (
                        wheel.received.total >= p
                        and slip.wheel_rate.total + slip.rejected >= wheel.validator.accepted
                    )), f'message {published} lost'
        assert spin_until(executor, lambda: (
            wheel.received.total >= published
            and classifier.sample_rate.total >= slip.point_rate.total))
        classifier.finish()
        offline = evaluate(rec) * loops
        assert spin_until(executor, lambda: len(probe.estimates) >= len(offline))
        assert [e['surface'] for e in probe.estimates] == [
            e.decision.surface or '' for e in offline]
        np.testing.assert_allclose([float(e['k']) for e in probe.estimates],
                                   [e.k for e in offline], rtol=1e-9)
        for node in nodes:
            assert node.restarts == loops - 1, node.get_name()
            assert node.defects == 0, node.last_defect
            assert spin_until(executor, lambda n=node: probe.said(n, 'restarted: ')), (
                f'{node.get_name()} did not report its restart')
        v = wheel.validator
        assert wheel.received.total == published == v.accepted + v.dropped
        catalogue.answer('correct')
    finally:
        executor.shutdown()
        for n in (probe.node, *reversed(nodes)):
            n.destroy_node()


# --- a parameter change in the middle of a braking -------------------------------------------

def slip_points(rec: VehicleRecording, config: EstimatorConfig) -> list[SlipSample]:
    """The braked wheel's (mu, s) stream of ``rec``, as the slip estimator node makes it."""
    observer = SlipCurveObserver(config)
    out = []
    for sample in wheel_samples(rec, config):
        point = observer.push(sample)
        if point is not None:
            out.append(SlipSample(point.stamp_ns, float(point.mu[0]), float(point.slip[0])))
    return out


def test_parameter_change_mid_braking_is_never_half_applied(
        catalogue: Catalogue, ros_context: Context) -> None:
    old = EstimatorConfig()
    points = slip_points(drive(0), old)
    node = MuMaxClassifierNode(context=ros_context)
    probe = Probe(ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    for n in (node, probe.node):
        executor.add_node(n)
    estimator = node.estimators['wheel_fl']
    try:
        assert spin_until(executor, lambda: probe.curve.get_subscription_count() >= 1)
        sent = 0
        while not (estimator.live and estimator.rls.n >= 30):
            p = points[sent]
            probe.curve.publish(curve_message(p.stamp_ns, p.mu, p.s))
            sent += 1
            assert spin_until(executor, lambda s=sent: node.sample_rate.total >= s)
        # an invalid change is refused whole, with the schema's reason
        refused = node.set_parameters_atomically([Parameter('classifier.mu_cut', value=0.3),
                                                  Parameter('events.mu_end', value=0.5)])
        assert not refused.successful
        assert 'events.mu_end' in refused.reason
        assert node.config == old and estimator.config == old
        changes = [Parameter('classifier.mu_cut', value=0.3),
                   Parameter('events.mu_end', value=0.05),
                   Parameter('events.min_demand', value=0.3),
                   Parameter('regression.min_points', value=25)]
        # one at a time, as `ros2 param set` does: each change alone is whole too
        assert all(r.successful for r in node.set_parameters(changes))
        new = node.config
        # the live event: new classifier at once, old segmentation and fit until it ends
        assert estimator.config.classifier == new.classifier
        assert estimator.config.events == old.events
        assert estimator.config.regression == old.regression
        assert estimator.detector.params == old.events
        assert estimator.pending_config == new
        for p in points[sent:]:
            probe.curve.publish(curve_message(p.stamp_ns, p.mu, p.s))
            sent += 1
            assert spin_until(executor, lambda s=sent: node.sample_rate.total >= s)
        node.finish()
        # offline: the whole event with the old events/regression and the new classifier
        mixed = old.replace(classifier=new.classifier)
        offline = EventEstimator(mixed, 'wheel_fl', keep_samples=False)
        expected = [e for e in (offline.push(p) for p in points) if e is not None]
        expected += [e for e in [offline.finish()] if e is not None]
        assert node.decisions == len(expected) == 1
        got = node.last_decision
        assert got is not None
        assert got.decision == expected[0].decision and got.k == expected[0].k
        assert got.n_samples == expected[0].n_samples
        # after the event, the new values hold everywhere
        assert node.estimators['wheel_fl'].config == new
        catalogue.answer('correct')
    finally:
        executor.shutdown()
        probe.node.destroy_node()
        node.destroy_node()


# --- defects in callbacks --------------------------------------------------------------------

def test_a_defect_in_a_callback_is_counted_and_the_node_goes_on(
        catalogue: Catalogue, ros_context: Context, monkeypatch: pytest.MonkeyPatch) -> None:
    node = WheelSpeedNode(context=ros_context)
    probe = Probe(ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    for n in (node, probe.node):
        executor.add_node(n)
    check = node.validator.check
    calls = []

    def broken(*args: Any) -> Any:
        calls.append(1)
        if len(calls) == 1:
            msg = 'a bug'
            raise ZeroDivisionError(msg)
        return check(*args)

    monkeypatch.setattr(node.validator, 'check', broken)
    try:
        assert spin_until(executor, lambda: probe.wheels.get_subscription_count() >= 1)
        for i in range(2):
            probe.wheels.publish(wheel_message(10**9 + i * 10**7, [60.0] * 4))
            assert spin_until(executor, lambda i=i: node.received.total >= i + 1)
        assert node.defects == 1 and node.validator.accepted == 1
        assert node.last_defect == 'wheel speeds: ZeroDivisionError: a bug'
        v = node.validator
        assert node.received.total == v.accepted + v.dropped == 2
        level, message, values = node._health()
        assert level == ERROR and '1 defects: wheel speeds: ZeroDivisionError' in message
        assert values['defects'] == 1
        catalogue.answer('invalid', node.last_defect)
    finally:
        executor.shutdown()
        probe.node.destroy_node()
        node.destroy_node()
