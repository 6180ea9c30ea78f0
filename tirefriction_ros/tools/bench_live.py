"""The live side of `tirefriction bench`: outside publisher, sink, processes under test.

Every process here is separate, as on a vehicle computer:

- the **publisher** (a spawned process) offers wheel speeds on the best-effort
  ``/vehicle/wheel_speeds`` at a set rate; each message carries the wall-clock
  time it is sent as its ``header.stamp`` (``time.time_ns``, the same clock
  in every process of the machine), so a stamp kept end to end gives the
  latency of whatever carries it;
- the **system under test**: the bare relay (`relay_main`, JointState in,
  JointState out, on the executor the pipeline uses), the composed pipeline
  (``tirefriction_pipeline``), the three node executables as separate
  processes, or the three nodes in one process talking over DDS
  (`dds_composed_main`, the composed layout before the stages handed samples
  to each other directly);
- the **sink** (a spawned process) takes the relay's output, the slip curve
  and the decisions as raw CDR (no Python message objects) and notes the
  stamp and the wall-clock arrival of each.

The orchestration and the figures are in `tirefriction_ros.tools.bench`.
"""

from __future__ import annotations

import struct
import sys
import time
from typing import TYPE_CHECKING

from tirefriction_ros.interfaces import NS_PER_S

if TYPE_CHECKING:
    from multiprocessing.connection import Connection

#: The relay's output topic.
RELAY_TOPIC = '/bench/relay'
#: Closest spacing of two sent messages, ns: above the 50 us under which the validator,
#: at ``ingestion.nominal_rate_hz`` 10000, thins bursts.
MIN_SPACING_NS = 80_000
#: ``header.stamp`` of a serialised stamped message: after the 4-byte CDR encapsulation header.
_STAMP = struct.Struct('<iI')
_STAMP_OFFSET = 4


def _init() -> None:
    import rclpy

    rclpy.init()


def publisher_main(names: tuple[str, ...], conn: Connection) -> None:
    """The outside publisher: on ``('run', rate_hz, rows)`` send one message per row.

    The rows (wheel speeds, rad/s) are serialised before the clock starts;
    sending patches the wall-clock stamp into the bytes, so the publisher
    itself costs little and can offer several kHz. The schedule is
    ``start + i / rate``: a message that is due is sent at once, a late one
    without waiting, but never closer than `MIN_SPACING_NS` to the one
    before. The reply is the list of send stamps, ns.
    """
    import rclpy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from tirefriction_ros.interfaces import WHEEL_SPEEDS_TOPIC
    from tirefriction_ros.nodes.common import SENSOR_QOS

    _init()
    node = rclpy.create_node('bench_publisher')
    pub = node.create_publisher(JointState, WHEEL_SPEEDS_TOPIC, SENSOR_QOS)
    try:
        while True:
            command = conn.recv()
            if command[0] == 'stop':
                break
            if command[0] == 'subscribers':
                conn.send(pub.get_subscription_count())
                continue
            _, rate_hz, rows = command
            frames = [bytearray(serialize_message(JointState(name=list(names),
                                                             velocity=row.tolist())))
                      for row in rows]
            sent = [0] * len(frames)
            period_ns = int(NS_PER_S / rate_hz)
            start = time.monotonic_ns()
            last = start - MIN_SPACING_NS
            for i, frame in enumerate(frames):
                # on schedule, but a late message never follows the last one closer than
                # MIN_SPACING_NS: the validator would thin such a burst (a lost point that
                # the publisher, not the pipeline, caused)
                due = max(start + i * period_ns, last + MIN_SPACING_NS)
                wait_ns = due - time.monotonic_ns()
                if wait_ns > 0:
                    time.sleep(wait_ns / NS_PER_S)
                last = time.monotonic_ns()
                now = time.time_ns()
                _STAMP.pack_into(frame, _STAMP_OFFSET, *divmod(now, NS_PER_S))
                pub.publish(bytes(frame))
                sent[i] = now
            conn.send(sent)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


class _Sink:
    """Stamps and arrival times of the relay output, the slip curve and the decisions."""

    def __init__(self) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState

        from tirefriction_ros.interfaces import ROAD_ESTIMATE_TOPIC, SLIP_CURVE_TOPIC
        from tirefriction_ros.nodes.common import LATCHED_QOS, PIPELINE_QOS

        self.node = rclpy.create_node('bench_sink')
        self.records: dict[str, list[tuple[int, int]]] = {
            'relay': [], 'slip_curve': [], 'decision': []}
        depth = PIPELINE_QOS.__class__(depth=5000, reliability=PIPELINE_QOS.reliability,
                                       history=PIPELINE_QOS.history,
                                       durability=PIPELINE_QOS.durability)
        self.node.create_subscription(JointState, RELAY_TOPIC, self._relay, depth, raw=True)
        self.node.create_subscription(JointState, SLIP_CURVE_TOPIC, self._curve, depth, raw=True)
        self.node.create_subscription(DiagnosticArray, ROAD_ESTIMATE_TOPIC, self._decision,
                                      LATCHED_QOS, raw=True)

    def _note(self, key: str, data: bytes) -> None:
        now = time.time_ns()
        sec, nanosec = _STAMP.unpack_from(data, _STAMP_OFFSET)
        self.records[key].append((sec * NS_PER_S + nanosec, now))

    def _relay(self, data: bytes) -> None:
        self._note('relay', data)

    def _curve(self, data: bytes) -> None:
        self._note('slip_curve', data)

    def _decision(self, data: bytes) -> None:
        self._note('decision', data)


def sink_main(conn: Connection) -> None:
    """The sink: spin and collect; answer ``'publishers'``, ``'records'`` and ``'stop'``."""
    import rclpy

    from tirefriction_ros.interfaces import ROAD_ESTIMATE_TOPIC, SLIP_CURVE_TOPIC
    from tirefriction_ros.nodes.common import make_executor

    _init()
    sink = _Sink()
    executor = make_executor()
    executor.add_node(sink.node)
    try:
        while True:
            executor.spin_once(timeout_sec=0.02)
            if not conn.poll():
                continue
            command = conn.recv()
            if command == 'stop':
                break
            if command == 'publishers':
                conn.send({topic: sink.node.count_publishers(topic) for topic in (
                    RELAY_TOPIC, SLIP_CURVE_TOPIC, ROAD_ESTIMATE_TOPIC)})
            elif command == 'records':
                conn.send({key: list(value) for key, value in sink.records.items()})
    finally:
        executor.shutdown()
        sink.node.destroy_node()
        rclpy.try_shutdown()


def relay_main(args: list[str] | None = None) -> None:
    """The ceiling: JointState in on the sensor QoS, the same message out on the pipeline QoS."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from tirefriction_ros.interfaces import WHEEL_SPEEDS_TOPIC
    from tirefriction_ros.nodes.common import PIPELINE_QOS, SENSOR_QOS, run

    class Relay(Node):
        def __init__(self) -> None:
            super().__init__('bench_relay')
            self.pub = self.create_publisher(JointState, RELAY_TOPIC, PIPELINE_QOS)
            self.sub = self.create_subscription(
                JointState, WHEEL_SPEEDS_TOPIC, self.pub.publish, SENSOR_QOS)

    run(Relay, args)


def dds_composed_main(args: list[str] | None = None) -> None:
    """The three nodes in one process, linked through DDS as separate processes are."""
    from tirefriction_ros.nodes.common import run_nodes
    from tirefriction_ros.nodes.mu_max_classifier_node import MuMaxClassifierNode
    from tirefriction_ros.nodes.slip_estimator_node import SlipEstimatorNode
    from tirefriction_ros.nodes.wheel_speed_node import WheelSpeedNode

    run_nodes(lambda: [WheelSpeedNode(), SlipEstimatorNode(), MuMaxClassifierNode()], args)


if __name__ == '__main__':
    role = sys.argv[1] if len(sys.argv) > 1 else ''
    rest = sys.argv[2:]
    if role == 'relay':
        relay_main(rest)
    elif role == 'dds-composed':
        dds_composed_main(rest)
    else:
        sys.exit(f'usage: python -m {__spec__.name if __spec__ else __name__} '
                 'relay|dds-composed [--ros-args ...]')
