"""What every node shares: parameters from the config schema, diagnostics, stamps, spin.

Parameters are declared from the dataclass schema of
`tirefriction_ros.core.schema`, so a node, a parameter file and the offline
tools are validated by the same code. A runtime change is checked by
rebuilding the parameter group; an invalid value is refused with the
schema's message as the reason.
"""

from __future__ import annotations

import functools
import gc
import importlib
import math
import re
import signal
import sys
import threading
import time
from collections import deque
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType, JumpThreshold
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.signals import SignalHandlerOptions

from tirefriction_ros import interfaces
from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.core.params import GROUPS, EstimatorConfig
from tirefriction_ros.interfaces import DIAGNOSTICS_TOPIC, HARDWARE_ID, NS_PER_S, ns_to_seconds
from tirefriction_ros.nodes.names import NODE_GROUPS

if TYPE_CHECKING:
    from collections.abc import Callable, Iterable, Mapping, Sequence

    from builtin_interfaces.msg import Time
    from rclpy.clock import TimeJump
    from rclpy.parameter import Parameter
    from rclpy.publisher import Publisher

    from tirefriction_ros.core.schema import ParamGroup


G = TypeVar('G', bound='ParamGroup')

#: Vehicle inputs: best effort, as sensor drivers publish. The depth absorbs the times the
#: process is not scheduled: 1000 is 10 s at 100 Hz and 0.5 s at 2 kHz. Measured side by
#: side (``bench/executors.py --depths 50 1000``, 2 kHz, a loaded 2-core machine): depth 50
#: lost 45 to 907 of 2820 points per run, depth 1000 none, at the same CPU per message.
SENSOR_QOS = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=QoSReliabilityPolicy.BEST_EFFORT,
    durability=QoSDurabilityPolicy.VOLATILE,
)
#: The vehicle streams' QoS may be changed at start with ROS 2 QoS overrides, for example
#: ``-p qos_overrides./vehicle/wheel_speeds.subscription.reliability:=reliable``: history,
#: depth and reliability of each publisher and subscription of the vehicle topics.
SENSOR_QOS_OVERRIDES = QoSOverridingOptions.with_default_policies()


def sensor_qos() -> QoSProfile:
    """A fresh copy of `SENSOR_QOS`, for an endpoint that takes QoS overrides.

    rclpy applies the overrides to the profile it is given, in place: a shared
    profile would carry one endpoint's overrides to the next.
    """
    return QoSProfile(
        history=SENSOR_QOS.history,
        depth=SENSOR_QOS.depth,
        reliability=SENSOR_QOS.reliability,
        durability=SENSOR_QOS.durability,
    )


#: Between the project's own nodes: reliable, so no sample of an event is lost.
#: Deep enough to hold the backlog of a 1000-deep input (the demo's lossless vehicle streams):
#: the EventsExecutor serves events in arrival order, so a stage's output waits behind every
#: input that came before it.
PIPELINE_QOS = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST,
    depth=2000,
    reliability=QoSReliabilityPolicy.RELIABLE,
    durability=QoSDurabilityPolicy.VOLATILE,
)
#: The last decision, kept for late joiners.
LATCHED_QOS = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=QoSReliabilityPolicy.RELIABLE,
    durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
)
#: One message per braking event, the decisions: latched as well, with a history deep enough
#: that a reader which stalls gets every event once it catches up. At depth 1 a decision that
#: a stalled reader had not yet acknowledged was replaced by the next one: the demo's
#: recorder, stopped for 0.6 s of every 1.6 s, lost 7 of 28. A late joiner gets as many of the
#: last `EVENT_HISTORY` as its own depth holds.
EVENT_HISTORY = 100
EVENT_QOS = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST,
    depth=EVENT_HISTORY,
    reliability=QoSReliabilityPolicy.RELIABLE,
    durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
)


#: Longest wait at a node's stop for subscribers to acknowledge what it published, s. A reader
#: that resumed after a stall got a message it had missed up to 6 s later (two heartbeats of
#: Fast DDS, 3 s apart).
ACK_TIMEOUT_S = 10.0


def wait_for_acknowledgement(node: Node, publishers: Sequence[Publisher], what: str) -> bool:
    """Wait until reliable subscribers have acknowledged everything ``publishers`` sent.

    A subscriber that dropped a message (its process stalled) gets it again
    after the publisher's next heartbeats; a node destroyed before then
    loses it for that subscriber. No wait when all is acknowledged, at most
    `ACK_TIMEOUT_S` otherwise, with a log line naming ``what`` is waited for.
    Returns whether everything was acknowledged.
    """
    if not node.context.ok() or all(p.wait_for_all_acked(Duration(seconds=0)) for p in publishers):
        return True
    node.get_logger().info(f'waiting for subscribers to acknowledge the last {what}')
    deadline = time.monotonic() + ACK_TIMEOUT_S
    # in short slices: the wait holds the GIL
    while not all(p.wait_for_all_acked(Duration(seconds=0.1)) for p in publishers):
        if time.monotonic() > deadline:
            node.get_logger().warning(
                f'a subscriber did not acknowledge all of the {what} in {ACK_TIMEOUT_S:g} s')
            return False
    return True


def stamp_to_ns(stamp: Time) -> int:
    """A ROS time stamp as integer nanoseconds."""
    return interfaces.stamp_to_ns(stamp.sec, stamp.nanosec)


def ns_to_stamp(stamp_ns: int, stamp: Time) -> Time:
    """Fill ``stamp`` with integer nanoseconds and return it."""
    stamp.sec, stamp.nanosec = interfaces.ns_to_stamp(stamp_ns)
    return stamp


#: A ROS message type name; anything else (from a bag's metadata) is never imported.
_MSGTYPE = re.compile(r'[A-Za-z][A-Za-z0-9_]*/msg/[A-Za-z][A-Za-z0-9_]*')


def message_class(msgtype: str) -> type | None:
    """The rclpy message class of ``'pkg/msg/Name'``, or None without a Python interface.

    Only a well-formed type name is looked up, as the ``pkg.msg`` module of an
    installed interface package; the name may come from a bag file.
    """
    if not _MSGTYPE.fullmatch(msgtype):
        return None
    package, _, name = msgtype.rpartition('/')
    try:
        return getattr(importlib.import_module(package.replace('/', '.')), name, None)
    except ImportError:
        return None


def descriptor(name: str, meta: Mapping[str, Any]) -> ParameterDescriptor:
    """A ROS parameter descriptor from a schema field's metadata."""
    desc = ParameterDescriptor(name=name, description=str(meta.get('description', '')),
                               read_only=bool(meta.get('read_only', False)))
    low, high = meta.get('low'), meta.get('high')
    if low is not None and high is not None:
        if meta.get('integer'):
            desc.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        else:
            desc.floating_point_range = [
                FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)
            ]
    return desc


def _ros_value(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def declare_group(node: Node, group: type[G]) -> G:
    """Declare every parameter of ``group`` on ``node``; return the values it started with.

    Ranges and read-only flags go into the descriptors, so rclpy refuses a
    runtime change outside them.

    Raises
    ------
    ConfigError
        If a value given at start is invalid; the node logs it as fatal.
    """
    for name, default, meta in group.specs():
        node.declare_parameter(name, _ros_value(default), descriptor(name, meta))
    values = {name: node.get_parameter(name).value for name, _, _ in group.specs()}
    try:
        return group.from_flat(values)
    except ConfigError as err:
        node.get_logger().fatal(f'invalid parameters: {err}')
        raise


class SchemaParameters:
    """Declare a node's parameters from schema groups and keep a validated config.

    Parameters
    ----------
    node : Node
        The node that owns the parameters.
    groups : sequence of ParamGroup subclasses
        The groups this node uses.
    on_change : callable, optional
        Called with the new `EstimatorConfig` after an accepted runtime change.

    Attributes
    ----------
    config : EstimatorConfig
        The current configuration; groups the node does not declare keep
        their defaults.
    """

    def __init__(
        self,
        node: Node,
        groups: Sequence[type[ParamGroup]],
        on_change: Callable[[EstimatorConfig], None] | None = None,
    ) -> None:
        self.node = node
        self.groups = tuple(groups)
        self.on_change = on_change
        self.names: list[str] = []
        for group in self.groups:
            for name, default, meta in group.specs():
                node.declare_parameter(name, _ros_value(default), descriptor(name, meta))
                self.names.append(name)
        try:
            self.config = self._build(self.values())
        except ConfigError as err:
            # a bad parameter file must stop the node with the reason, not a traceback
            node.get_logger().fatal(f'invalid parameters: {err}')
            raise
        node.add_on_set_parameters_callback(self._on_set)

    def values(self) -> dict[str, Any]:
        """The node's current values of every declared parameter."""
        return {name: self.node.get_parameter(name).value for name in self.names}

    def _build(self, values: Mapping[str, Any]) -> EstimatorConfig:
        flat = EstimatorConfig().to_flat()
        flat.update(values)
        return EstimatorConfig.from_flat(flat)

    def _on_set(self, params: Iterable[Parameter]) -> SetParametersResult:
        values = self.values()
        params = list(params)
        if not any(p.name in values for p in params):
            return SetParametersResult(successful=True)  # none of the schema's
        for p in params:
            if p.name in values:
                values[p.name] = p.value
        try:
            config = self._build(values)
        except ConfigError as err:
            return SetParametersResult(successful=False, reason=str(err))
        self.config = config
        if self.on_change is not None:
            self.on_change(config)
        return SetParametersResult(successful=True)


def groups_named(*prefixes: str) -> tuple[type[ParamGroup], ...]:
    """Schema groups by prefix, for example ``groups_named('vehicle', 'wheels')``."""
    by_prefix = {g.prefix: g for g in GROUPS}
    return tuple(by_prefix[p] for p in prefixes)


class RateMeter:
    """Messages per second over a sliding window of wall time, for the health report.

    A tick only counts (no clock read per message); the rate comes from the
    counts noted at the reads of `rate_hz`, once a second by the health
    timer: the messages since the newest note at least ``window_s`` old (or
    since the meter was made), over the time since then.
    """

    def __init__(self, window_s: float = 2.0) -> None:
        self.window_s = window_s
        self.total = 0
        self._notes: deque[tuple[float, int]] = deque([(time.monotonic(), 0)])

    def tick(self) -> None:
        """Count one message."""
        self.total += 1

    @property
    def rate_hz(self) -> float:
        """Messages per second in the window."""
        now = time.monotonic()
        notes = self._notes
        notes.append((now, self.total))
        cutoff = now - self.window_s
        while len(notes) > 2 and notes[1][0] <= cutoff:
            notes.popleft()
        since, count = notes[0]
        span = now - since
        return (self.total - count) / span if span > 0 else 0.0


def key_values(values: Mapping[str, Any]) -> list[KeyValue]:
    """DiagnosticStatus values; floats keep 6 significant digits, NaN becomes ''."""
    out = []
    for key, value in values.items():
        if value is None or (isinstance(value, float) and not math.isfinite(value)):
            text = ''
        elif isinstance(value, float):
            text = f'{value:.6g}'
        else:
            text = str(value)
        out.append(KeyValue(key=str(key), value=text))
    return out


class Diagnostics:
    """Publish a node's health on /diagnostics once a second, plus any extra statuses.

    Parameters
    ----------
    node : Node
        The publishing node.
    report : callable
        Returns ``(level, message, values)`` for the node's health status.
    period_s : float, optional
        Health period, s. Default 1.
    """

    def __init__(
        self,
        node: Node,
        report: Callable[[], tuple[int, str, Mapping[str, Any]]],
        period_s: float = 1.0,
    ) -> None:
        self.node = node
        self.report = report
        self.name = f'{node.get_name()}: health'
        self.publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        # wall time, so that health is reported even while a simulated clock stands still
        self.timer = node.create_timer(
            period_s, self.publish_health, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    def publish_health(self) -> None:
        """Publish the health status now."""
        level, message, values = self.report()
        self.publish([self.status(self.name, level, message, values)])

    @staticmethod
    def status(name: str, level: int, message: str, values: Mapping[str, Any]) -> DiagnosticStatus:
        """Build one DiagnosticStatus."""
        return DiagnosticStatus(
            level=bytes([level]), name=name, message=message, hardware_id=HARDWARE_ID,
            values=key_values(values),
        )

    def publish(self, statuses: Sequence[DiagnosticStatus]) -> None:
        """Publish statuses in one DiagnosticArray stamped now."""
        array = DiagnosticArray(status=list(statuses))
        array.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(array)


# DiagnosticStatus levels are bytes constants in rclpy; these are their integer values
OK, WARN, ERROR = 0, 1, 2

#: The node parameter that turns the intermediate topics for observers on or off.
PUBLISH_INTERMEDIATE = 'publish_intermediate'
#: How long a publisher's "has subscribers" answer is kept, s (see `EstimatorNode.observed`).
OBSERVED_CHECK_S = 0.2


#: A backward step of input stamps or ROS time longer than this restarts a stage, s.
#: Shorter ones are reordering or jitter: the wheel-speed checks drop such samples.
RESTART_BACK_S = 0.1


class EstimatorNode(Node):
    """Base of the estimator's nodes: schema parameters, `reconfigure`, health, restarts.

    A subclass names itself in ``node_name`` (a key of
    `tirefriction_ros.nodes.names.NODE_GROUPS`), builds its stage from
    ``self.config`` after calling this constructor, and implements `health`
    and, where its stage holds state, `reconfigure` and `restart_stage`.

    Two kinds of trouble are handled here for every node:

    - a defect: a callback wrapped with `guard` that raises is counted in
      ``defects`` and logged, and the node goes on with the next message;
    - time going backwards, as when a replay loops: ROS time (``/clock``
      with ``use_sim_time``) stepping back by more than `RESTART_BACK_S`, or
      a subclass that sees its input stamps do so, calls `restart`, which
      resets the stage as for a new bag, counts it in ``restarts`` and says
      so on ``/diagnostics`` at once (WARN, the reason as the message) and in
      the next health status.

    Parameters
    ----------
    **kwargs
        Passed to `rclpy.node.Node` (``context``, ``parameter_overrides``, ...).

    Attributes
    ----------
    config : EstimatorConfig
        The current, validated configuration.
    parameters : SchemaParameters
        The declared parameters.
    diagnostics : Diagnostics
        The health publisher, once a second on ``/diagnostics``.
    publish_intermediate : bool
        The ``publish_intermediate`` parameter: publish the intermediate
        topics that only observers read (see `observed`).
    defects, restarts : int
        Callbacks that raised; stage restarts.
    last_defect, last_restart : str
        The latest of each, '' before any.
    """

    node_name: ClassVar[str]

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(self.node_name, **kwargs)
        # declared before the schema's on-set callback exists, which would run for it
        self.publish_intermediate = bool(self.declare_parameter(
            PUBLISH_INTERMEDIATE, True, ParameterDescriptor(
                name=PUBLISH_INTERMEDIATE, description=(
                    'Publish the intermediate topics for observers. In the composed pipeline '
                    'the stages hand samples to each other directly, and an intermediate '
                    'topic is published only while it has subscribers.'))).value)
        self.add_post_set_parameters_callback(self._on_transport)
        self._observed: dict[Publisher, tuple[float, bool]] = {}
        self.defects = 0
        self.last_defect = ''
        self.restarts = 0
        self.last_restart = ''
        self._reported = (0, 0)
        self.parameters = SchemaParameters(
            self, NODE_GROUPS[self.node_name], on_change=self._on_config
        )
        self.config = self.parameters.config
        self.diagnostics = Diagnostics(self, self._health)
        back = Duration(nanoseconds=-int(RESTART_BACK_S * NS_PER_S))
        self._jump_handle = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=None, min_backward=back, on_clock_change=False),
            post_callback=self.guard(self._on_time_jump, 'time jump'),
        )

    def guard(self, callback: Callable[..., None], what: str) -> Callable[..., None]:
        """``callback`` wrapped so that an exception is counted and logged, not raised."""

        @functools.wraps(callback)
        def guarded(*args: Any) -> None:
            try:
                callback(*args)
            except Exception as err:  # a defect must not stop the node
                self.defects += 1
                self.last_defect = f'{what}: {type(err).__name__}: {err}'
                self.get_logger().error(
                    f'{self.last_defect} (defect {self.defects})', throttle_duration_sec=5.0
                )

        return guarded

    def _on_time_jump(self, jump: TimeJump) -> None:
        delta_s = ns_to_seconds(jump.delta.nanoseconds)
        self.restart(f'ROS time jumped back {-delta_s:.3f} s')

    def restart(self, reason: str, *, stage: bool = True) -> None:
        """Reset the stage as for a new stream, count it and report ``reason``.

        ``stage=False`` when the stage has restarted itself already.
        """
        if stage:
            self.restart_stage()
        self.restarts += 1
        self.last_restart = reason
        self.get_logger().warning(f'restarted: {reason}')
        values = {**self.health()[2], **self._counters()}
        self.diagnostics.publish(
            [Diagnostics.status(self.diagnostics.name, WARN, f'restarted: {reason}', values)]
        )

    def restart_stage(self) -> None:
        """Forget the stage's stream state (a subclass with state overrides this)."""

    def _on_transport(self, params: Sequence[Parameter]) -> None:
        for p in params:
            if p.name == PUBLISH_INTERMEDIATE:
                self.publish_intermediate = bool(p.value)

    def observed(self, publisher: Publisher) -> bool:
        """Whether to publish an intermediate topic now: asked for, and someone listens.

        It saves the message, its serialisation and the DDS write when nobody
        reads. The subscription count is asked of rcl at most every
        `OBSERVED_CHECK_S` per publisher, not per message, so a new
        subscriber is served from its first `OBSERVED_CHECK_S`.
        """
        if not self.publish_intermediate:
            return False
        now = time.monotonic()
        found = self._observed.get(publisher)
        if found is None or now - found[0] >= OBSERVED_CHECK_S:
            found = (now, publisher.get_subscription_count() > 0)
            self._observed[publisher] = found
        return found[1]

    def _on_config(self, config: EstimatorConfig) -> None:
        self.config = config
        self.reconfigure(config)

    def reconfigure(self, config: EstimatorConfig) -> None:
        """Apply an accepted parameter change to the node's stage (``config`` is set)."""

    def health(self) -> tuple[int, str, Mapping[str, Any]]:
        """The node's health status: level, message and values."""
        raise NotImplementedError

    def _counters(self) -> dict[str, Any]:
        return {'restarts': self.restarts, 'last_restart': self.last_restart,
                'defects': self.defects, 'last_defect': self.last_defect}

    def _health(self) -> tuple[int, str, Mapping[str, Any]]:
        """`health` with the restart and defect counts; WARN for those since the last."""
        level, message, node_values = self.health()
        values = {**node_values, **self._counters()}
        restarts, defects = self._reported
        if self.defects > defects:
            level = max(level, ERROR)
            message = f'{self.defects - defects} defects: {self.last_defect}; {message}'
        if self.restarts > restarts:
            level = max(level, WARN)
            message = f'restarted: {self.last_restart}; {message}'
        self._reported = (self.restarts, self.defects)
        return level, message, values


def make_executor() -> rclpy.executors.Executor:
    """The executor every process uses: the EventsExecutor, measured fastest (bench/)."""
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


def spin(executor: rclpy.executors.Executor, stop: threading.Event | None = None) -> None:
    """Spin until the executor's context shuts down or ``stop`` is set.

    ``EventsExecutor.spin()`` of the Jazzy PyPI wheels blocks in C++ without
    running callbacks or letting Python's signal handlers in; ``spin_once``
    in a loop runs them and sees ``stop`` within 0.1 s.
    """
    while executor.context.ok() and not (stop is not None and stop.is_set()):
        executor.spin_once(timeout_sec=0.1)


def settle_heap() -> None:
    """Move everything made at start-up out of the garbage collector's sight.

    The modules, message classes and nodes (a few hundred thousand objects)
    live as long as the process. Left in the collector's oldest generation,
    every full collection walks them all, a pause of many milliseconds that
    holds up whatever message arrives meanwhile. `gc.freeze` after one
    collection keeps them out of every later collection; cyclic garbage
    made while running is collected as before.
    """
    gc.collect()
    gc.freeze()


def run(make_node: Callable[[], Node], args: Sequence[str] | None = None) -> None:
    """Init rclpy, spin one node until Ctrl-C or shutdown, then clean up."""
    run_nodes(lambda: [make_node()], args)


def run_nodes(make_nodes: Callable[[], Sequence[Node]],
              args: Sequence[str] | None = None) -> None:
    """Init rclpy, spin nodes on one executor until Ctrl-C or shutdown, then clean up.

    Jazzy's ``rclpy.init`` is not a context manager, hence the explicit
    try/finally: the nodes are destroyed before ``rclpy.try_shutdown``. A
    configuration error ends the process with status 1 and the reason on
    stderr. Each node logs ``started`` once it is spinning.

    SIGINT and SIGTERM only set a flag that the spin loop sees within 0.1 s.
    rclpy's own handlers would shut the context down under a running
    ``spin_once`` (an RCLError) and raise KeyboardInterrupt at any line,
    also in the middle of the clean-up.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    nodes: Sequence[Node] = ()
    try:
        nodes = make_nodes()
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        settle_heap()
        for node in nodes:
            # the line a script can wait for: from here on the node serves its callbacks
            node.get_logger().info('started')
        spin(executor, stop)
    except ExternalShutdownException:
        pass  # a launch shutdown is a normal exit
    except ConfigError as err:
        print(f'tirefriction: error: {err}', file=sys.stderr)
        raise SystemExit(1) from None
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
