"""Record the vehicle inputs and the estimator's outputs to a rosbag2 (MCAP) bag.

Every topic of the ``topics`` parameter is subscribed once a publisher of it
appears, with the publisher's message type and a QoS that matches all of
its publishers (reliable only if they all are, transient-local only if they
all are), as ``ros2 bag record`` does. Messages are taken serialized
(``raw=True``) and written unchanged; the bag time of a message is its
receive time on the node's ROS clock, so with ``use_sim_time`` it is the
simulated time. Header stamps stay inside the messages.

SIGINT and SIGTERM end the node the same way: the signal only sets a flag,
the message in hand is written whole, the messages already waiting in the
subscriptions are written too (`BagRecorderNode.drain`: on a busy machine
the executor may be seconds behind), and the bag is closed (summary,
``metadata.yaml``, chunk CRCs) before the process exits. Against SIGKILL or
a power loss, the pending chunk goes to disk at least every
``flush_period_s`` (0.5 s by default), on a wall-time timer that runs even
when no message arrives; ``tirefriction reindex`` then rebuilds the bag from
what is on disk. Health, with the
messages, rate and bytes of each topic, goes to ``/diagnostics`` once a
second.
"""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from tirefriction_ros.bagio import BagFormatError, BagRecorder
from tirefriction_ros.bagio.params import RecorderParams
from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.nodes.common import (
    OK,
    WARN,
    Diagnostics,
    RateMeter,
    declare_group,
    make_executor,
    message_class,
)
from tirefriction_ros.nodes.names import BAG_RECORDER_NODE

if TYPE_CHECKING:
    from collections.abc import Sequence

    from rclpy.subscription import Subscription
    from rclpy.topic_endpoint_info import TopicEndpointInfo

#: How often the graph is searched for publishers of topics not yet subscribed, s.
DISCOVERY_PERIOD_S = 0.5
#: Messages a subscription holds while the recorder is busy: over a second of a 100 Hz stream
#: played at 8x real time, so that a reliable publisher loses nothing on a busy machine.
QUEUE_DEPTH = 1000


def adapted_qos(publishers: Sequence[TopicEndpointInfo]) -> QoSProfile:
    """A subscription QoS that every one of ``publishers`` can serve."""
    reliability, durability = QoSReliabilityPolicy, QoSDurabilityPolicy
    reliable = all(p.qos_profile.reliability == reliability.RELIABLE for p in publishers)
    latched = all(p.qos_profile.durability == durability.TRANSIENT_LOCAL for p in publishers)
    return QoSProfile(
        history=QoSHistoryPolicy.KEEP_LAST,
        depth=QUEUE_DEPTH,
        reliability=reliability.RELIABLE if reliable else reliability.BEST_EFFORT,
        durability=durability.TRANSIENT_LOCAL if latched else durability.VOLATILE,
    )


class _Recorded:
    """One recorded topic: its type, subscription and counters."""

    def __init__(self, msgtype: str) -> None:
        self.msgtype = msgtype
        self.subscription: Subscription | None = None
        self.meter = RateMeter()
        self.bytes = 0


class BagRecorderNode(Node):
    """Write the serialized messages of ``topics`` to the bag ``output``.

    Parameters
    ----------
    **kwargs
        Passed to `rclpy.node.Node`, for example ``context`` or
        ``parameter_overrides``.

    Raises
    ------
    ConfigError
        If ``output`` exists already or ``topics`` is empty.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(BAG_RECORDER_NODE, **kwargs)
        params = declare_group(self, RecorderParams)
        self.output = Path(params.output or f'bags/recording_{time.strftime("%Y%m%d_%H%M%S")}')
        self.topics = params.topics
        self.flush_period_s = params.flush_period_s
        try:
            self.recorder: BagRecorder | None = BagRecorder(
                self.output, flush_period_s=self.flush_period_s
            )
        except BagFormatError as err:
            self.get_logger().fatal(f'invalid parameters: output: {err}')
            raise ConfigError(str(err)) from None
        self.stats: dict[str, _Recorded] = {}
        self._skipped: set[str] = set()
        self.get_logger().info(f'recording {len(self.topics)} topics to {self.output}')
        # wall time: with use_sim_time the ROS clock stands still until /clock arrives,
        # and /clock may be among the topics still to be found
        self.discovery_timer = self.create_timer(
            DISCOVERY_PERIOD_S, self.discover, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        # wall time too: the flush bounds what a crash loses in real seconds
        self.flush_timer = self.create_timer(
            self.flush_period_s, self.flush, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self.diagnostics = Diagnostics(self, self.report)
        self.discover()

    def flush(self) -> None:
        """Put the messages received since the last flush on disk."""
        if self.recorder is not None:
            self.recorder.flush()

    def discover(self) -> None:
        """Subscribe every wanted topic that has publishers and no subscription yet."""
        for topic in self.topics:
            if topic in self.stats or topic in self._skipped:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if publishers:
                self._subscribe(topic, publishers)

    def _subscribe(self, topic: str, publishers: Sequence[TopicEndpointInfo]) -> None:
        msgtype = publishers[0].topic_type
        cls = message_class(msgtype)
        if cls is None or self.recorder is None:
            self.get_logger().error(f'cannot record {topic}: no Python interface for {msgtype}')
            self._skipped.add(topic)
            return
        try:
            self.recorder.add_connection(topic, msgtype)
        except BagFormatError as err:
            self.get_logger().error(str(err))
            self._skipped.add(topic)
            return
        stats = _Recorded(msgtype)
        self.stats[topic] = stats

        def on_message(data: bytes) -> None:
            self._write(topic, stats, data)

        stats.subscription = self.create_subscription(
            cls, topic, on_message, adapted_qos(publishers), raw=True
        )
        self.get_logger().info(f'recording {topic} ({msgtype})')

    def _write(self, topic: str, stats: _Recorded, data: bytes) -> None:
        if self.recorder is None:
            return
        # bag time = receive time on the ROS clock (simulated time under use_sim_time)
        self.recorder.write(topic, stats.msgtype, data, self.get_clock().now().nanoseconds)
        stats.meter.tick()
        stats.bytes += len(data)

    def drain(self) -> int:
        """Write the messages already waiting in the subscriptions; return how many.

        They are taken straight from each subscription, at most `QUEUE_DEPTH`
        per topic (what its history can hold, so a publisher that goes on
        cannot keep the node here), and written in the order they were
        received. Called once the node stops spinning.
        """
        waiting: list[tuple[int, str, _Recorded, bytes]] = []
        for topic, stats in self.stats.items():
            sub = stats.subscription
            if sub is None:
                continue
            for _ in range(QUEUE_DEPTH):
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    break
                data, info = taken
                waiting.append((info['received_timestamp'], topic, stats, data))
        waiting.sort(key=lambda w: w[0])
        for _, topic, stats, data in waiting:
            self._write(topic, stats, data)
        return len(waiting)

    def report(self) -> tuple[int, str, dict[str, Any]]:
        """Health for `Diagnostics`: level, message and values."""
        missing = [t for t in self.topics if t not in self.stats]
        if self._skipped:
            level, message = WARN, f'cannot record {sorted(self._skipped)!r}'
        else:
            level, message = OK, f'recording {len(self.stats)} of {len(self.topics)} topics'
        values: dict[str, Any] = {
            'output': str(self.output), 'waiting_for': ' '.join(missing),
            'flush_period_s': self.flush_period_s,
        }
        for topic, s in self.stats.items():
            values[f'{topic}.messages'] = s.meter.total
            values[f'{topic}.rate_hz'] = s.meter.rate_hz
            values[f'{topic}.bytes'] = s.bytes
        values['messages'] = sum(s.meter.total for s in self.stats.values())
        values['bytes'] = sum(s.bytes for s in self.stats.values())
        return level, message, values

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        if self.recorder is not None:
            recorder, self.recorder = self.recorder, None
            recorder.close()
            self.get_logger().info(f'wrote {recorder.message_count} messages to {self.output}')
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> None:
    """Record until SIGINT or SIGTERM, then close the bag.

    Unlike `tirefriction_ros.nodes.common.run`, rclpy's signal handlers are
    replaced by ones that only set a flag: a KeyboardInterrupt raised in the
    middle of a write could leave a chunk with a message index but no
    message. The executor is spun in short slices so the flag is seen within
    0.1 s.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    node = None
    try:
        node = BagRecorderNode()
        executor = make_executor()
        executor.add_node(node)
        node.get_logger().info('started')  # as `run_nodes` logs it
        while rclpy.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
        if rclpy.ok():
            node.get_logger().info(f'wrote {node.drain()} waiting messages at the stop')
    except ExternalShutdownException:
        pass  # a launch shutdown is a normal exit
    except ConfigError as err:
        print(f'tirefriction: error: {err}')
        raise SystemExit(1) from None
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
