"""The composed pipeline: one hop, and the intermediate topics for whoever listens.

In one process the stages hand samples to each other by direct calls; the
intermediate topics are published only while ``publish_intermediate`` is
true and they have subscribers.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from geometry_msgs.msg import Vector3Stamped
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_fixtures import spin_until
from sensor_msgs.msg import JointState
from test_pipeline_equivalence import recordings, wheel_message

from tirefriction_ros.nodes.common import PIPELINE_QOS, SENSOR_QOS
from tirefriction_ros.nodes.pipeline import make_nodes

if TYPE_CHECKING:
    from collections.abc import Callable

    from rclpy.context import Context


def test_composed_pipeline_hands_off_and_publishes_intermediate_topics_on_demand(
        ros_context: Context) -> None:
    nodes = make_nodes(context=ros_context)
    wheel, slip, classifier = nodes
    probe = Node('handoff_probe', context=ros_context)
    pub = probe.create_publisher(JointState, '/vehicle/wheel_speeds', SENSOR_QOS)
    got: dict[str, int] = {'wheel_speeds': 0, 'slip_curve': 0, 'k_cut': 0}

    def count(key: str) -> Callable[[object], None]:
        return lambda _msg: got.__setitem__(key, got[key] + 1)

    executor = EventsExecutor(context=ros_context)
    for node in (*nodes, probe):
        executor.add_node(node)
    rec = recordings()[0]
    try:
        assert slip.wheel_sub is None and classifier.curve_sub is None
        # nobody listens: the intermediate topics are not published
        assert not wheel.observed(wheel.publisher) and not slip.observed(slip.curve_pub)
        probe.create_subscription(JointState, '/tirefriction/wheel_speeds',
                                  count('wheel_speeds'), PIPELINE_QOS)
        probe.create_subscription(JointState, '/tirefriction/slip_curve',
                                  count('slip_curve'), PIPELINE_QOS)
        probe.create_subscription(Vector3Stamped, '/tirefriction/k_cut', count('k_cut'),
                                  PIPELINE_QOS)
        assert spin_until(executor, lambda: (
            pub.get_subscription_count() >= 1 and wheel.observed(wheel.publisher)
            and slip.observed(slip.curve_pub)
            and classifier.observed(classifier.k_cut_pub)), timeout_s=20.0), 'discovery'
        half = rec.wheel_stamps_ns.size // 2
        for i in range(half):
            pub.publish(wheel_message(rec, i))
            assert spin_until(executor, lambda n=i + 1: slip.wheel_rate.total >= n)
        assert spin_until(executor, lambda: (
            got['wheel_speeds'] == wheel.validator.accepted
            and got['slip_curve'] == slip.point_rate.total)), got
        assert classifier.sample_rate.total == slip.point_rate.total > 0
        # turned off: the stages still run, the slip curve is no longer published
        slip.set_parameters([Parameter('publish_intermediate', value=False)])
        assert not slip.observed(slip.curve_pub)
        points, curves = slip.point_rate.total, got['slip_curve']
        for i in range(half, rec.wheel_stamps_ns.size):
            pub.publish(wheel_message(rec, i))
            assert spin_until(executor, lambda n=i + 1: slip.wheel_rate.total >= n)
        spin_until(executor, lambda: False, timeout_s=0.5)
        assert slip.point_rate.total > points
        assert classifier.sample_rate.total == slip.point_rate.total
        assert got['slip_curve'] == curves
        assert got['wheel_speeds'] == wheel.validator.accepted, 'the other nodes still publish'
        assert got['k_cut'] > 0
    finally:
        executor.shutdown()
        for node in (probe, *reversed(nodes)):
            node.destroy_node()
