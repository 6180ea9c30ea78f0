"""The latched road-belief topic of the classifier node: overall, and per side of the car."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_fixtures import spin_until

from tirefriction_ros.core.observer import SlipCurvePoint
from tirefriction_ros.core.params import ClassifierParams
from tirefriction_ros.interfaces import ROAD_BELIEF_STATUS, ROAD_BELIEF_TOPIC
from tirefriction_ros.nodes.common import LATCHED_QOS
from tirefriction_ros.nodes.mu_max_classifier_node import MuMaxClassifierNode

if TYPE_CHECKING:
    from rclpy.context import Context

NAMES = ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')


def split_mu_points(seed: int, brakings: int) -> list[SlipCurvePoint]:
    """Crescendo brakings of both front wheels: the left on a soapy slope, the right dry."""
    rng = np.random.default_rng(seed)
    p = ClassifierParams()
    k_left, k_right = p.k_mean[0], p.k_mean[1]
    points = []
    t = 0
    for _ in range(brakings):
        ramp = np.concatenate([np.zeros(50), -np.linspace(0.0, 0.5, 250), np.zeros(60)])
        for m in ramp:
            mu = np.zeros(4)
            mu[:2] = m + rng.normal(0.0, 0.003, 2)
            slip = np.zeros(4)
            slip[0] = mu[0] / k_left + rng.normal(0.0, 3e-4)
            slip[1] = mu[1] / k_right + rng.normal(0.0, 3e-4)
            points.append(SlipCurvePoint(t, 20.0, -5.0, slip, np.zeros(4), np.full(4, 4e3), mu))
            t += 10_000_000
        t += 3_000_000_000
    return points


def test_split_mu_brakings_say_the_left_side_is_slippery_on_a_latched_topic(
    ros_context: Context,
) -> None:
    node = MuMaxClassifierNode(context=ros_context, upstream=False, parameter_overrides=[
        Parameter('wheels.braked', value=['wheel_fl', 'wheel_fr'])])
    late = Node('belief_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    try:
        for point in split_mu_points(7, 3):
            node.on_point(point, NAMES)
        node.finish()
        assert node.decisions == 6
        # a subscriber that joins after the last event still gets the belief (latched)
        got: list[DiagnosticArray] = []
        late.create_subscription(DiagnosticArray, ROAD_BELIEF_TOPIC, got.append, LATCHED_QOS)
        executor.add_node(node)
        executor.add_node(late)
        assert spin_until(executor, lambda: len(got) >= 1), 'no latched road belief'
        assert len(got) == 1, 'depth 1: only the latest belief'
        status = got[0].status[0]
        assert status.name == ROAD_BELIEF_STATUS
        values = {kv.key: kv.value for kv in status.values}
        assert values['left_surface'] == 'lubricated'
        assert values['right_surface'] == 'dry'
        assert values['slippery_side'] == 'left'
        assert values['left_wheels'] == 'wheel_fl'
        assert values['right_wheels'] == 'wheel_fr'
        assert values['fused_wheels'] == 'wheel_fl wheel_fr'
        assert float(values['left_probability']) > 0.9
        assert float(values['right_probability']) > 0.9
        assert abs(float(values['left_p_lubricated']) + float(values['left_p_dry']) - 1) < 1e-12
        assert 'left side slippery' in status.message
    finally:
        executor.shutdown()
        late.destroy_node()
        node.destroy_node()


def test_one_braked_wheel_gives_its_own_fused_belief_and_no_slippery_side(
    ros_context: Context,
) -> None:
    node = MuMaxClassifierNode(context=ros_context, upstream=False)
    probe = Node('belief_probe', context=ros_context)
    got: list[DiagnosticArray] = []
    probe.create_subscription(DiagnosticArray, ROAD_BELIEF_TOPIC, got.append, 10)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    try:
        assert spin_until(executor, lambda: node.belief_pub.get_subscription_count() >= 1)
        events = []
        original = node.publish_decision
        node.publish_decision = lambda e: (events.append(e), original(e))[-1]  # type: ignore[method-assign]
        for point in split_mu_points(8, 2):
            node.on_point(point, NAMES)
        node.finish()
        assert spin_until(executor, lambda: len(got) >= 2)
        values = [{kv.key: kv.value for kv in a.status[0].values} for a in got]
        for value, event in zip(values, events, strict=True):
            assert value['fused_surface'] == event.fused_surface == 'lubricated'
            # the topic fuses the wheels' beliefs, the event carries its wheel's own: one
            # wheel, the same belief up to the order of the arithmetic
            assert float(value['fused_probability']) == pytest.approx(
                event.fused_probability, rel=1e-12)
            assert value['right_surface'] == '' and value['slippery_side'] == ''
        stamps = [a.header.stamp.sec * 1_000_000_000 + a.header.stamp.nanosec for a in got]
        assert stamps == [e.t_end_ns for e in events]
    finally:
        executor.shutdown()
        probe.destroy_node()
        node.destroy_node()


def test_the_composed_pipeline_publishes_the_road_belief(ros_context: Context) -> None:
    from tirefriction_ros.nodes.pipeline import make_nodes

    nodes = make_nodes(context=ros_context)
    try:
        classifier = next(n for n in nodes if isinstance(n, MuMaxClassifierNode))
        assert classifier.belief_pub.topic_name == ROAD_BELIEF_TOPIC
        qos = classifier.belief_pub.qos_profile
        assert qos.depth == 1
        assert qos.durability == LATCHED_QOS.durability
    finally:
        for node in reversed(nodes):
            node.destroy_node()
