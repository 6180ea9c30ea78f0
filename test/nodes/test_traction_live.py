"""Live == offline for the variance gate and for traction events.

The ground speed's standard deviation travels on ``/tirefriction/slip_curve``
(its ``ground_speed`` entry) and by the composed pipeline's direct hand-off,
so a braking whose observer speed is too uncertain is undecided live with
the reason it has offline. A front-wheel-drive car's traction events are
decided live as offline, with ``kind`` ``traction``.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_fixtures import spin_until
from sensor_msgs.msg import JointState

from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.nodes.common import PIPELINE_QOS, ns_to_stamp
from tirefriction_ros.nodes.mu_max_classifier_node import MuMaxClassifierNode
from tirefriction_ros.nodes.pipeline import make_nodes
from tirefriction_ros.nodes.slip_estimator_node import SlipEstimatorNode
from tirefriction_ros.sim.scenario import Campaign, campaign_from_dict, simulate_event

if TYPE_CHECKING:
    from rclpy.context import Context

    from tirefriction_ros.core.recording import VehicleRecording

#: The state estimator's speed, from the free rear wheels, and a gate tighter than its std.
GATE = {'observer.use_reference_speed': True, 'observer.max_speed_std_mps': 0.001}
#: A front-wheel-drive car accelerating; the rear wheels are the reference.
FWD = {'vehicle.driven_axle': 'front'}


def campaign(**tree: Any) -> Campaign:
    base: dict[str, Any] = {
        'name': 'live', 'seed': 8, 'speed_mps': [20.0, 20.0], 'ramp_s': [2.5, 2.5],
        'surfaces': [{'name': 'dry', 'count': 1, 'mu_max': [1.0, 1.0], 'stiffness': [33, 33]}],
    }
    base.update(tree)
    return campaign_from_dict(base)


@functools.cache
def gate_recording() -> VehicleRecording:
    c = campaign(sensors={'imu': False})  # the probe publishes only wheel speeds
    return simulate_event(c, c.events()[0]).recording


@functools.cache
def traction_recording() -> VehicleRecording:
    c = campaign(manoeuvre='traction', demand=[0.25, 0.25], ramp_s=[0.7, 0.7],
                 vehicle={'driven_axle': 'front'}, sensors={'imu': False})
    return simulate_event(c, c.events()[0]).recording


def overrides(values: dict[str, Any]) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


class Probe:
    def __init__(self, context: Context, topic: str) -> None:
        self.node = Node('traction_probe', context=context)
        self.wheels = self.node.create_publisher(JointState, topic, PIPELINE_QOS)
        self.estimates: list[dict[str, str]] = []
        self.node.create_subscription(
            DiagnosticArray, '/tirefriction/road_estimate',
            lambda m: self.estimates.extend({kv.key: kv.value for kv in s.values}
                                            for s in m.status), 50)


def run_live(context: Context, rec: VehicleRecording, values: dict[str, Any], *,
             composed: bool) -> list[dict[str, str]]:
    """Feed ``rec`` into the nodes (separate, or the composed pipeline); their estimates."""
    params = overrides(values)
    if composed:
        nodes = make_nodes(context=context, parameter_overrides=params)
        slip, classifier = nodes[1], nodes[2]
        probe = Probe(context, '/vehicle/wheel_speeds')
    else:
        slip = SlipEstimatorNode(context=context, parameter_overrides=params)
        classifier = MuMaxClassifierNode(context=context, parameter_overrides=params)
        nodes = [slip, classifier]
        probe = Probe(context, '/tirefriction/wheel_speeds')
    assert isinstance(slip, SlipEstimatorNode)
    assert isinstance(classifier, MuMaxClassifierNode)
    executor = SingleThreadedExecutor(context=context)
    for node in (*nodes, probe.node):
        executor.add_node(node)
    try:
        assert spin_until(executor, lambda: (
            probe.wheels.get_subscription_count() >= 1
            and classifier.road_pub.get_subscription_count() >= 1
            and (composed or slip.curve_pub.get_subscription_count() >= 1))), 'discovery'
        for i in range(rec.wheel_stamps_ns.size):
            msg = JointState(name=list(rec.wheel_names), velocity=rec.omega_radps[i].tolist())
            ns_to_stamp(int(rec.wheel_stamps_ns[i]), msg.header.stamp)
            probe.wheels.publish(msg)
            assert spin_until(executor, lambda n=i + 1: slip.wheel_rate.total >= n), i
        assert spin_until(executor, lambda: (
            classifier.sample_rate.total == slip.point_rate.total)), 'points lost'
        done = classifier.finish()
        assert spin_until(executor, lambda: len(probe.estimates) >= classifier.decisions)
        assert classifier.decisions >= len(done)
        return probe.estimates
    finally:
        executor.shutdown()
        for node in (probe.node, *reversed(nodes)):
            node.destroy_node()


def offline(rec: VehicleRecording, values: dict[str, Any]) -> list[dict[str, Any]]:
    events, _ = estimate_recording(rec, EstimatorConfig.from_flat(values))
    return [e.to_record() for e in events]


def same(live: list[dict[str, str]], expected: list[dict[str, Any]]) -> None:
    assert len(live) == len(expected), (live, expected)
    for values, record in zip(live, expected, strict=True):
        for key in ('wheel', 'kind', 'surface', 'reason', 'end_reason'):
            assert values[key] == (record[key] or ''), (key, values, record)
        assert float(values['speed_std_mps']) == record['speed_std_mps']


def test_uncertain_observer_speed_is_undecided_live_through_the_slip_curve_topic(
    ros_context: Context,
) -> None:
    expected = offline(gate_recording(), GATE)
    assert expected and all(
        r['reason'].startswith('ground speed too uncertain') for r in expected), expected
    same(run_live(ros_context, gate_recording(), GATE, composed=False), expected)


def test_uncertain_observer_speed_is_undecided_live_in_the_composed_pipeline(
    ros_context: Context,
) -> None:
    expected = offline(gate_recording(), GATE)
    same(run_live(ros_context, gate_recording(), GATE, composed=True), expected)


def test_traction_events_are_decided_live_as_offline(ros_context: Context) -> None:
    expected = offline(traction_recording(), FWD)
    assert {(r['wheel'], r['kind']) for r in expected} == {
        ('wheel_fl', 'traction'), ('wheel_fr', 'traction')}, expected
    assert all(r['surface'] is not None for r in expected), expected
    same(run_live(ros_context, traction_recording(), FWD, composed=False), expected)
