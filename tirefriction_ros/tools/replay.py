"""`tirefriction replay`: publish a bag's topics with their recorded timing.

Every message is published at its log time, relative to the first, divided
by ``--rate``, by sleeping on the wall clock until it is due. Messages are
published as the serialized bytes stored in the bag, so their content is
unchanged. The wheel-speed and IMU topics are found as the offline tools
find them (`tirefriction_ros.bagio.resolve_topics`, ``--wheel-topic`` and
``--imu-topic``) and published on ``/vehicle/wheel_speeds`` and
``/vehicle/imu``; a foreign wheel report mapped in the wheel-speed mapping
(see `tirefriction_ros.bagio.foreign`) is converted to the canonical
sensor_msgs/JointState. Topics whose type has no Python interface are
skipped with a warning.

Publishers are reliable (transient-local for ``/vehicle/truth/mu_max``), so
that reliable and best-effort subscribers alike can match them. Before the
first message they get up to `DISCOVERY_S` to match the subscribers already
in the graph, plus `SETTLE_S` for those subscribers to see them (playback
starts after `DISCOVERY_S` if no subscriber shows up); after the last one,
reliable subscribers get up to `ACK_TIMEOUT_S` to acknowledge everything. So
nothing is lost to discovery or to an early exit. With ``--clock``,
``/clock`` carries the log time of each message before it is published.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import rclpy
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock

from tirefriction_ros.bagio import (
    BagFormatError,
    BagStream,
    WheelConverter,
    load_wheel_mappings,
    make_typestore,
    resolve_topics,
)
from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.interfaces import (
    CLOCK_TOPIC,
    IMU,
    IMU_TOPIC,
    JOINT_STATE,
    NS_PER_S,
    TRUTH_MU_MAX_TOPIC,
    WHEEL_SPEEDS_TOPIC,
)
from tirefriction_ros.nodes.common import LATCHED_QOS, PIPELINE_QOS, message_class, ns_to_stamp
from tirefriction_ros.tools.progress import Progress

if TYPE_CHECKING:
    import argparse
    from collections.abc import Callable, Mapping

    from rclpy.node import Node
    from rclpy.publisher import Publisher

    from tirefriction_ros.bagio import InputTopics, WheelMapping

#: Longest wait for publishers to match the graph's subscribers, s.
DISCOVERY_S = 5.0
#: Time given to subscribers to see the publishers that have matched them, s.
SETTLE_S = 0.25
#: Longest wait for reliable subscribers to acknowledge the last messages, s.
ACK_TIMEOUT_S = 2.0




@dataclass(frozen=True)
class _Route:
    """Where the messages of one bag topic go, and how they are converted."""

    publisher: Publisher
    convert: Callable[[bytes], bytes | None] | None = None


def _foreign(mapping: WheelMapping) -> Callable[[bytes], bytes | None]:
    """Serialized foreign wheel report -> serialized canonical JointState (None: no speed)."""
    store = make_typestore()
    converter = WheelConverter(mapping)

    def convert(data: bytes) -> bytes | None:
        state = converter.joint_state(store.deserialize_cdr(data, mapping.msgtype))
        return None if state is None else bytes(store.serialize_cdr(state, JOINT_STATE))

    return convert


def _routes(node: Node, topics: Mapping[str, str], inputs: InputTopics) -> dict[str, _Route]:
    """One publisher per output topic.

    The wheel-speed and IMU topics found in the bag are published on
    /vehicle/wheel_speeds and /vehicle/imu (a foreign wheel report converted
    to JointState); any other bag topic of those names is left out.
    """
    renamed = {inputs.wheel: (WHEEL_SPEEDS_TOPIC, JOINT_STATE)}
    if inputs.imu is not None:
        renamed[inputs.imu] = (IMU_TOPIC, IMU)
    # output topic -> the bag topic replayed on it
    taken = {out_topic: topic for topic, (out_topic, _) in renamed.items()}
    publishers: dict[str, Publisher] = {}
    routes: dict[str, _Route] = {}
    for topic, msgtype in sorted(topics.items()):
        out_topic, out_type = renamed.get(topic, (topic, msgtype))
        if topic not in renamed and topic in taken:
            node.get_logger().warning(f'skipping {topic}: {taken[topic]} is replayed on it')
            continue
        cls = message_class(out_type)
        if cls is None:
            node.get_logger().warning(f'skipping {topic}: no Python interface for {msgtype}')
            continue
        if out_topic not in publishers:
            qos = LATCHED_QOS if out_topic == TRUTH_MU_MAX_TOPIC else PIPELINE_QOS
            publishers[out_topic] = node.create_publisher(cls, out_topic, qos)
        convert = _foreign(inputs.mapping) if topic == inputs.wheel and inputs.mapping else None
        routes[topic] = _Route(publishers[out_topic], convert)
    return routes


def _wait_for_subscribers(node: Node, publishers: list[Publisher], timeout_s: float) -> None:
    """Wait until the graph's subscribers have matched, and then `SETTLE_S` more.

    A publisher sees a subscriber before the subscriber sees the publisher;
    a volatile subscriber ignores what was sent in between, hence the settling.
    """
    deadline = time.monotonic() + timeout_s
    settled_s: float | None = None
    while time.monotonic() < deadline:
        matched = [p.get_subscription_count() for p in publishers]
        known = [node.count_subscribers(p.topic_name) for p in publishers]
        if not (any(matched) and all(m >= k for m, k in zip(matched, known, strict=True))):
            settled_s = None
        elif settled_s is None:
            settled_s = time.monotonic() + SETTLE_S
        elif time.monotonic() >= settled_s:
            return
        time.sleep(0.01)


@dataclass
class _Played:
    published: int = 0
    lateness_s: float = 0.0
    elapsed_s: float = 0.0


def _play(
    stream: BagStream,
    routes: Mapping[str, _Route],
    rate: float,
    clock: Publisher | None,
    bar: Progress | None,
) -> _Played:
    played = _Played()
    start_s = time.perf_counter()
    first_ns: int | None = None
    clock_ns = -1
    for topic, log_ns, data in stream.messages():
        if bar is not None:
            bar.advance()
        route = routes.get(topic)
        if route is None:
            continue
        payload = data if route.convert is None else route.convert(data)
        if payload is None:
            continue
        if first_ns is not None:
            # due = start + (t_log - t_first) / rate, on the wall clock
            due_s = start_s + (log_ns - first_ns) / NS_PER_S / rate
            delay_s = due_s - time.perf_counter()
            if delay_s > 0:
                time.sleep(delay_s)
            played.lateness_s += time.perf_counter() - due_s
        if clock is not None and log_ns > clock_ns:
            clock_ns = log_ns
            tick = Clock()
            ns_to_stamp(log_ns, tick.clock)
            clock.publish(tick)
        route.publisher.publish(payload)
        played.published += 1
        if first_ns is None:
            # the clock starts once the first message is out, whatever that took
            first_ns, start_s = log_ns, time.perf_counter()
    played.elapsed_s = time.perf_counter() - start_s
    return played


def run_replay(args: argparse.Namespace) -> int:
    """Publish a bag's topics with their original timing; the `replay` subcommand.

    Parameters
    ----------
    args : argparse.Namespace
        ``bag`` (pathlib.Path), ``rate`` (float, speed factor), ``mapping``
        (pathlib.Path or None: the shipped wheel-speed mapping), ``wheel_topic``
        and ``imu_topic`` (str or None: found by type), ``clock`` (bool: also
        publish /clock) and ``quiet`` (bool: no progress bar).

    Returns
    -------
    int
        0, the exit status.

    Raises
    ------
    ConfigError
        If ``rate`` is not a positive number or the mapping is invalid.
    BagFormatError
        If the bag is missing, corrupt or truncated, its wheel-speed or IMU
        topic cannot be resolved, or it has no topic that can be published.
    """
    rate = float(args.rate)
    if not (math.isfinite(rate) and rate > 0):
        msg = f'--rate must be a positive number, got {args.rate!r}'
        raise ConfigError(msg)
    mappings = load_wheel_mappings(args.mapping)
    with BagStream(args.bag) as stream:
        inputs = resolve_topics(str(args.bag), stream.topics, mappings,
                                wheel_topic=args.wheel_topic, imu_topic=args.imu_topic)
        rclpy.init()
        node: Node | None = None
        try:
            node = rclpy.create_node('tirefriction_replay')
            routes = _routes(node, stream.topics, inputs)
            if not routes:
                msg = f'bag {str(args.bag)!r} has no topic to publish: {stream.topics!r}'
                raise BagFormatError(msg)
            clock = node.create_publisher(Clock, CLOCK_TOPIC, 10) if args.clock else None
            publishers = list({id(r.publisher): r.publisher for r in routes.values()}.values())
            _wait_for_subscribers(node, publishers, DISCOVERY_S)
            bar = None if args.quiet else Progress(f'replay {args.bag}', stream.message_count)
            played = _play(stream, routes, rate, clock, bar)
            for publisher in publishers:
                publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
        finally:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    mean_ms = 1e3 * played.lateness_s / max(played.published - 1, 1)
    print(f'replayed {played.published} messages of {len(routes)} topics in '
          f'{played.elapsed_s:.2f} s at {rate:g}x; mean lateness {mean_ms:.2f} ms')
    return 0
