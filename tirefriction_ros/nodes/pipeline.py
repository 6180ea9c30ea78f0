"""The whole live estimator in one process: wheel speeds, slip estimator, classifier.

The three nodes share one executor, the one `make_executor` picks (the
EventsExecutor, measured fastest by ``bench/executors.py``), spun by
`tirefriction_ros.nodes.common.spin` so that Ctrl-C and SIGTERM stay
responsive. rclpy has no intra-process transport, so a topic between nodes
of one process still costs a serialisation, a DDS write, a wake-up and a
deserialisation; here the stages hand samples to each other by direct calls
instead (validator, then observer, then the event estimators), and
``/vehicle/wheel_speeds`` is the only hop. The intermediate topics
(``/tirefriction/wheel_speeds``, ``slip_curve``, ``ground_speed``,
``acceleration``, ``k_cut``) are published for observers while the
``publish_intermediate`` parameter is true (the default) and they have
subscribers. Each node keeps its own name and parameters; one parameter file
with a section per node configures them all::

    ros2 run tirefriction_ros tirefriction_pipeline --ros-args --params-file params.yaml
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.nodes.common import run_nodes
from tirefriction_ros.nodes.mu_max_classifier_node import MuMaxClassifierNode
from tirefriction_ros.nodes.slip_estimator_node import SlipEstimatorNode
from tirefriction_ros.nodes.wheel_speed_node import WheelSpeedNode

if TYPE_CHECKING:
    from collections.abc import Sequence

    from rclpy.node import Node

#: The pipeline's nodes, upstream first.
NODE_CLASSES = (WheelSpeedNode, SlipEstimatorNode, MuMaxClassifierNode)


def make_nodes(**kwargs: Any) -> list[Node]:
    """Create the pipeline's nodes, upstream first, linked by direct calls.

    ``kwargs`` go to every node.

    Raises
    ------
    ConfigError
        If a node's parameters are invalid; the nodes made so far are destroyed.
    """
    nodes: list[Node] = []
    try:
        wheel = WheelSpeedNode(**kwargs)
        nodes.append(wheel)
        slip = SlipEstimatorNode(upstream=False, **kwargs)
        nodes.append(slip)
        classifier = MuMaxClassifierNode(upstream=False, **kwargs)
        nodes.append(classifier)
    except ConfigError:
        for node in nodes:
            node.destroy_node()
        raise
    # the hand-off: validator -> observer -> event estimators, by direct calls
    wheel.connect(slip.on_validated)
    slip.connect(classifier.on_point)
    return nodes


def main(args: Sequence[str] | None = None) -> None:
    """Run the composed pipeline on one executor until Ctrl-C or shutdown."""
    run_nodes(make_nodes, args)


if __name__ == '__main__':
    main()
