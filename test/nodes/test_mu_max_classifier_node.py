"""The classifier node against the offline estimator, fed the offline observer's points."""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_fixtures import spin_until
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.interfaces import ROAD_ESTIMATE_STATUS
from tirefriction_ros.nodes.common import LATCHED_QOS, OK, PIPELINE_QOS, ns_to_stamp
from tirefriction_ros.nodes.mu_max_classifier_node import MuMaxClassifierNode, road_estimate_values
from tirefriction_ros.sim.scenario import load_campaign, simulate_event

if TYPE_CHECKING:
    from collections.abc import Iterator

    from rclpy.context import Context

    from tirefriction_ros.core.estimator import EventEstimate
    from tirefriction_ros.core.observer import SlipCurvePoint

CAMPAIGN = Path(__file__).resolve().parents[2] / 'config' / 'campaign_paper.yaml'
BURST = 20




@functools.cache
def offline(dry: int, soapy: int) -> tuple[tuple[list[EventEstimate], list[SlipCurvePoint]], ...]:
    """Events and observer points of a small seeded campaign, bag by bag."""
    campaign = load_campaign(CAMPAIGN)
    first, second = campaign.surfaces
    campaign = dataclasses.replace(campaign, surfaces=(
        dataclasses.replace(first, count=dry), dataclasses.replace(second, count=soapy)))
    config = EstimatorConfig()
    return tuple(
        estimate_recording(simulate_event(campaign, spec).recording, config, keep_points=True)
        for spec in campaign.events()
    )


def curve_message(point: SlipCurvePoint, names: tuple[str, ...]) -> JointState:
    msg = JointState(
        name=list(names), position=point.slip.tolist(), velocity=point.mu.tolist(),
        effort=point.nz_n.tolist(),
    )
    ns_to_stamp(point.stamp_ns, msg.header.stamp)
    return msg


class Rig:
    """A classifier node, a source of slip-curve points and collectors of its outputs."""

    def __init__(self, context: Context) -> None:
        self.node = MuMaxClassifierNode(context=context)
        self.probe = Node('classifier_probe', context=context)
        self.source = self.probe.create_publisher(
            JointState, '/tirefriction/slip_curve', PIPELINE_QOS
        )
        self.estimates: list[DiagnosticArray] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.k_cut: list[Vector3Stamped] = []
        self.probe.create_subscription(
            DiagnosticArray, '/tirefriction/road_estimate', self.estimates.append, 50
        )
        self.probe.create_subscription(
            DiagnosticArray, '/diagnostics', self.diagnostics.append, 50
        )
        self.probe.create_subscription(
            Vector3Stamped, '/tirefriction/k_cut', self.k_cut.append, PIPELINE_QOS
        )
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        assert spin_until(self.executor, lambda: (
            self.source.get_subscription_count() >= 1
            and self.node.road_pub.get_subscription_count() >= 1
            and self.node.k_cut_pub.get_subscription_count() >= 1
            and self.node.diagnostics.publisher.get_subscription_count() >= 1
        )), 'discovery timed out'

    def feed(self, points: list[SlipCurvePoint]) -> None:
        names = self.node.config.wheels.names
        for start in range(0, len(points), BURST):
            for point in points[start:start + BURST]:
                self.source.publish(curve_message(point, names))
            target = self.node.sample_rate.total + len(points[start:start + BURST])
            assert spin_until(self.executor, lambda t=target: self.node.sample_rate.total >= t), (
                f'classifier received {self.node.sample_rate.total} of {target} points'
            )

    def live_values(self) -> list[dict[str, str]]:
        return [{kv.key: kv.value for kv in a.status[0].values} for a in self.estimates]

    def close(self) -> None:
        self.executor.shutdown()
        self.probe.destroy_node()
        self.node.destroy_node()


@pytest.fixture
def rig(ros_context: Context) -> Iterator[Rig]:
    rig = Rig(ros_context)
    yield rig
    rig.close()


def test_decisions_equal_offline_event_for_event(rig: Rig) -> None:
    bags = offline(1, 1)
    expected: list[EventEstimate] = []
    for events, points in bags:
        rig.feed(points)
        rig.node.finish()
        expected.extend(events)
    n = len(expected)
    assert spin_until(rig.executor, lambda: len(rig.estimates) >= n), (
        f'{len(rig.estimates)} of {n} road estimates arrived'
    )
    assert n == 2
    # the node is fed the offline points bit for bit, so the text must match exactly
    assert rig.live_values() == [road_estimate_values(e) for e in expected]
    for array, estimate in zip(rig.estimates, expected, strict=True):
        assert array.status[0].name == ROAD_ESTIMATE_STATUS
        assert (array.header.stamp.sec, array.header.stamp.nanosec) == divmod(
            estimate.t_end_ns, 1_000_000_000)
    assert spin_until(rig.executor, lambda: sum(
        s.name == ROAD_ESTIMATE_STATUS for a in rig.diagnostics for s in a.status) >= n)
    on_diagnostics = [
        s for a in rig.diagnostics for s in a.status if s.name == ROAD_ESTIMATE_STATUS
    ]
    assert on_diagnostics == [a.status[0] for a in rig.estimates]


def test_k_cut_follows_the_live_event(rig: Rig) -> None:
    events, points = offline(1, 1)[0]
    rig.feed(points)
    event = events[0]
    assert spin_until(rig.executor, lambda: len(rig.estimates) == 1)
    inside = [m for m in rig.k_cut if event.t_start_ns <= (
        m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec) <= event.t_end_ns]
    assert len(inside) == len(rig.k_cut) > 0
    assert {m.header.frame_id for m in rig.k_cut} == {event.wheel}
    demand = np.array([m.vector.z for m in rig.k_cut])
    assert np.all(np.diff(demand) >= 0.0), 'the demand so far never falls'
    np.testing.assert_allclose(demand[-1], event.demand, rtol=1e-12, atol=0.0)
    assert math.isfinite(rig.k_cut[-1].vector.x)


def test_invalid_threshold_is_refused_with_a_reason(rig: Rig) -> None:
    before = rig.node.config.classifier
    result = rig.node.set_parameters([Parameter('classifier.k_threshold', value=[20.0, 30.0])])[0]
    assert not result.successful
    assert 'classifier.k_threshold' in result.reason
    assert rig.node.config.classifier == before
    result = rig.node.set_parameters([Parameter('events.mu_end', value=0.2)])[0]
    assert not result.successful
    assert 'events.mu_end' in result.reason


def test_new_threshold_applies_to_a_live_event_and_decision_is_latched(
    rig: Rig, ros_context: Context
) -> None:
    events, points = offline(1, 1)[0]
    event = events[0]
    assert event.decision.surface == 'dry'
    middle = next(i for i, p in enumerate(points) if p.stamp_ns > event.t_start_ns) + 50
    rig.feed(points[:middle])
    assert rig.node.estimators[event.wheel].live
    # every dry slope lies below this boundary, so the event must come out lubricated
    results = rig.node.set_parameters([Parameter('classifier.method', value='paper'),
                                       Parameter('classifier.k_threshold', value=[500.0])])
    assert all(r.successful for r in results), [r.reason for r in results]
    rig.feed(points[middle:])
    assert spin_until(rig.executor, lambda: len(rig.estimates) == 1)
    live = rig.live_values()[0]
    assert live['surface'] == 'lubricated'
    assert live['t_start'] == road_estimate_values(event)['t_start'], 'the event was kept'
    assert live['k'] == road_estimate_values(event)['k'], 'the fit was kept'

    late = Node('late_joiner', context=ros_context)
    got: dict[str, object] = {}
    late.create_subscription(
        DiagnosticArray, '/tirefriction/road_estimate', lambda m: got.setdefault('road', m),
        LATCHED_QOS,
    )
    late.create_subscription(
        Vector3Stamped, '/tirefriction/mu_max', lambda m: got.setdefault('mu_max', m),
        LATCHED_QOS,
    )
    late.create_subscription(
        String, '/tirefriction/surface', lambda m: got.setdefault('surface', m), LATCHED_QOS
    )
    rig.executor.add_node(late)
    try:
        assert spin_until(rig.executor, lambda: len(got) == 3), f'late joiner got {sorted(got)}'
    finally:
        rig.executor.remove_node(late)
        late.destroy_node()
    assert {kv.key: kv.value for kv in got['road'].status[0].values} == live
    assert got['surface'].data == 'lubricated'
    assert got['mu_max'].header.frame_id == event.wheel
    np.testing.assert_allclose(
        [got['mu_max'].vector.x, got['mu_max'].vector.z], [0.6, event.k], rtol=1e-12, atol=0.0
    )
    level, message, values = rig.node.health()
    assert level == OK
    assert values['decisions'] == 1
    assert values['last_surface'] == 'lubricated'
    assert 'lubricated' in message
