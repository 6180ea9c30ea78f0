"""The composed pipeline's live decisions equal `tirefriction evaluate` on the bag it recorded.

One seeded campaign timeline (four brakings, a pause between them, as the
vehicle simulator plays them) is published into the three estimator nodes
and the recorder node, all on one EventsExecutor in this process. The bag
the recorder wrote is then evaluated offline, and the decisions must agree
event for event.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import numpy as np
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from test_pipeline_equivalence import (
    Probe,
    assert_same_decisions,
    recordings,
    spin_until,
    wheel_message,
)

from tirefriction_ros.cli import main
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.nodes.bag_recorder_node import BagRecorderNode
from tirefriction_ros.nodes.pipeline import make_nodes
from tirefriction_ros.tools.evaluate import evaluate_bags

if TYPE_CHECKING:
    from pathlib import Path

    from rclpy.context import Context


def test_live_decisions_equal_evaluate_on_the_recorded_bag(ros_context: Context,
                                                           tmp_path: Path) -> None:
    bag = tmp_path / 'recorded'
    nodes = make_nodes(context=ros_context)
    wheel, slip, classifier = nodes
    recorder = BagRecorderNode(context=ros_context, parameter_overrides=[
        Parameter('output', value=str(bag)),
        Parameter('topics', value=['/vehicle/wheel_speeds', '/tirefriction/road_estimate']),
    ])
    probe = Probe(ros_context, '/vehicle/wheel_speeds')
    executor = EventsExecutor(context=ros_context)
    for node in (*nodes, recorder, probe.node):
        executor.add_node(node)
    try:
        assert spin_until(executor, lambda: (
            probe.wheels.get_subscription_count() >= 2  # the pipeline and the recorder
            and classifier.road_pub.get_subscription_count() >= 2
        ), timeout_s=20.0), 'discovery timed out'
        published = 0
        for rec in recordings():
            for i in range(rec.wheel_stamps_ns.size):
                probe.wheels.publish(wheel_message(rec, i))
                published += 1
                assert spin_until(executor, lambda p=published: slip.wheel_rate.total >= p)
        assert spin_until(executor, lambda: len(probe.estimates) >= 4, timeout_s=10.0)
        # the estimates are recorded too; give the recorder the last of them
        spin_until(executor, lambda: False, timeout_s=0.5)
    finally:
        executor.shutdown()
        for node in (probe.node, recorder, *reversed(nodes)):
            node.destroy_node()  # the recorder closes its bag here
    assert wheel.received.total == published
    (result,) = evaluate_bags([bag], EstimatorConfig(), quiet=True)
    assert_same_decisions(probe.estimates, result.estimates)
    # and through the command line, as a user would run it
    out = tmp_path / 'evaluate.json'
    assert main(['evaluate', str(bag), '--json', str(out), '--quiet']) == 0
    events = json.loads(out.read_text())['events']
    assert [e['surface'] for e in events] == [e['surface'] or None for e in probe.estimates]
    np.testing.assert_allclose([e['k'] for e in events],
                               [float(e['k']) for e in probe.estimates], rtol=1e-9)

