"""What every node shares: parameters from the config schema, diagnostics, stamps, spin.

Parameters are declared from the dataclass schema of
`tirefriction_ros.core.schema`, so a node, a parameter file and the offline
tools are validated by the same code. A runtime change is checked by
rebuilding the parameter group; an invalid value is refused with the
schema's message as the reason.
"""

from __future__ import annotations

import functools
import importlib
import math
import re
import sys
import time
from typing import TYPE_CHECKING, Any, ClassVar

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

from tirefriction_ros import interfaces
from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.core.params import GROUPS, EstimatorConfig
from tirefriction_ros.interfaces import DIAGNOSTICS_TOPIC, HARDWARE_ID
from tirefriction_ros.nodes.names import NODE_GROUPS

if TYPE_CHECKING:
    from collections.abc import Callable, Iterable, Mapping, Sequence

    from builtin_interfaces.msg import Time
    from rclpy.clock import TimeJump
    from rclpy.parameter import Parameter

    from tirefriction_ros.core.schema import ParamGroup


#: Vehicle inputs: best effort, shallow, as sensor drivers publish.
SENSOR_QOS = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST,
    depth=50,
    reliability=QoSReliabilityPolicy.BEST_EFFORT,
    durability=QoSDurabilityPolicy.VOLATILE,
)
#: Between the project's own nodes: reliable, so no sample of an event is lost.
PIPELINE_QOS = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST,
    depth=200,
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
    desc = ParameterDescriptor(name=name, description=str(meta.get('description', '')))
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
    """Messages per second over a sliding window of wall time."""

    def __init__(self, window_s: float = 2.0) -> None:
        self.window_s = window_s
        self._times: list[float] = []
        self.total = 0

    def tick(self) -> None:
        """Count one message now."""
        now = time.monotonic()
        self._times.append(now)
        self.total += 1
        cutoff = now - self.window_s
        if self._times[0] < cutoff:
            self._times = [t for t in self._times if t >= cutoff]

    @property
    def rate_hz(self) -> float:
        """Messages per second in the window."""
        now = time.monotonic()
        recent = [t for t in self._times if t >= now - self.window_s]
        return len(recent) / self.window_s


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
    defects, restarts : int
        Callbacks that raised; stage restarts.
    last_defect, last_restart : str
        The latest of each, '' before any.
    """

    node_name: ClassVar[str]

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(self.node_name, **kwargs)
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
        back = Duration(nanoseconds=-int(RESTART_BACK_S * 1e9))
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
        delta_s = jump.delta.nanoseconds / 1e9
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


def spin(executor: rclpy.executors.Executor) -> None:
    """Spin until the executor's context shuts down.

    ``EventsExecutor.spin()`` of the Jazzy PyPI wheels blocks in C++ without
    running callbacks or letting Python's signal handlers in; ``spin_once``
    in a loop runs them and keeps Ctrl-C and SIGTERM responsive.
    """
    while executor.context.ok():
        executor.spin_once(timeout_sec=0.1)


def run(make_node: Callable[[], Node], args: Sequence[str] | None = None) -> None:
    """Init rclpy, spin one node until Ctrl-C or shutdown, then clean up."""
    run_nodes(lambda: [make_node()], args)


def run_nodes(make_nodes: Callable[[], Sequence[Node]],
              args: Sequence[str] | None = None) -> None:
    """Init rclpy, spin nodes on one executor until Ctrl-C or shutdown, then clean up.

    Jazzy's ``rclpy.init`` is not a context manager, hence the explicit
    try/finally: the nodes are destroyed before ``rclpy.try_shutdown``. A
    configuration error ends the process with status 1 and the reason on
    stderr.
    """
    rclpy.init(args=args)
    nodes: Sequence[Node] = ()
    try:
        nodes = make_nodes()
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # Ctrl-C or a launch shutdown is a normal exit
    except ConfigError as err:
        print(f'tirefriction: error: {err}', file=sys.stderr)
        raise SystemExit(1) from None
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
