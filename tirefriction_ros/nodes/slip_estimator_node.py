"""Slip estimator node: validated wheel speeds in, slip-curve points out.

Every wheel sample goes through one `SlipCurveObserver`, the class the
offline evaluation runs, so a recording gives the same points live and
offline. The optional IMU acceleration and reference speed of a sample are
the last ones stamped at or before the wheel stamp among those received so
far (the rule of `tirefriction_ros.core.batch.latest_before`); an aid that
arrives after its wheel sample is not used for it. An implausible IMU
sample counts as absent (`tirefriction_ros.core.batch.imu_before`).

Topics
------
Subscribes ``/tirefriction/wheel_speeds`` (sensor_msgs/JointState),
``/vehicle/imu`` (sensor_msgs/Imu, ``linear_acceleration.x``),
``/vehicle/reference_speed`` (geometry_msgs/TwistStamped, ``twist.linear.x``)
and ``/vehicle/brake_torque`` (sensor_msgs/JointState, ``effort`` in N m per
wheel; the latest message with every wheel).
Publishes, per observer point and stamped with the source stamp of its
wheel sample:

- ``/tirefriction/slip_curve`` (sensor_msgs/JointState): name = wheel names,
  position = slip, velocity = mu, effort = normal force in N; then one more
  entry named ``ground_speed``: velocity = ground speed in m/s, effort = its
  standard deviation in m/s (position 0), which the classifier's variance
  gate needs (a reader that looks its wheels up by name is not disturbed);
- ``/tirefriction/ground_speed`` (geometry_msgs/TwistStamped): speed in m/s;
- ``/tirefriction/acceleration`` (geometry_msgs/AccelStamped): m/s^2.

The ground speed and acceleration are for observers: published while
``publish_intermediate`` is true and they have subscribers. In the composed
pipeline (`tirefriction_ros.nodes.pipeline`) the node takes its samples from
the wheel-speed node by a direct call (``upstream=False``, no subscription to
``/tirefriction/wheel_speeds``) and hands each point to the classifier
(`connect`); the slip curve is then a topic for observers too.
"""

from __future__ import annotations

import bisect
import math
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from geometry_msgs.msg import AccelStamped, TwistStamped
from sensor_msgs.msg import Imu, JointState

from tirefriction_ros.core.baseline import BaselineStateError, save_state
from tirefriction_ros.core.observer import (
    AID_MAX_AGE_S,
    IMU_MAX_AGE_S,
    SlipCurveObserver,
    WheelSample,
    plausible_imu,
)
from tirefriction_ros.core.tonering import RingMemory, RingStateError
from tirefriction_ros.interfaces import (
    ACCELERATION_TOPIC,
    BRAKE_TORQUE_TOPIC,
    GROUND_SPEED_TOPIC,
    IMU_TOPIC,
    NS_PER_S,
    REFERENCE_SPEED_TOPIC,
    SLIP_CURVE_SPEED_NAME,
    SLIP_CURVE_TOPIC,
    VALIDATED_WHEEL_SPEEDS_TOPIC,
    ns_to_seconds,
)
from tirefriction_ros.nodes.cdr import JointStateWriter
from tirefriction_ros.nodes.common import (
    OK,
    PIPELINE_QOS,
    RESTART_BACK_S,
    SENSOR_QOS_OVERRIDES,
    WARN,
    EstimatorNode,
    RateMeter,
    ns_to_stamp,
    run,
    sensor_qos,
    stamp_to_ns,
)
from tirefriction_ros.nodes.names import SLIP_ESTIMATOR_NODE

if TYPE_CHECKING:
    from collections.abc import Callable, Mapping, Sequence

    from numpy.typing import NDArray

    from tirefriction_ros.core.observer import SlipCurvePoint
    from tirefriction_ros.core.params import EstimatorConfig


class SlipCurveSink(Protocol):
    """Takes one observer point, with the wheel names of its columns."""

    def __call__(self, point: SlipCurvePoint, names: Sequence[str]) -> None:
        """Take the point."""


class AidBuffer:
    """Recent samples of an optional aid, looked up by the last one at or before a stamp.

    A sample stamped more than `RESTART_BACK_S` before the newest one starts
    a new stream (a looping replay): the buffer is cleared first. A lookup
    finds nothing (NaN) when the last sample is older than ``max_age_s``, as
    `tirefriction_ros.core.batch.latest_before` does offline.

    Parameters
    ----------
    maxlen : int, optional
        Samples kept; the oldest go first. Default 1000 (10 s at 100 Hz).
    max_age_s : float, optional
        Age limit of a lookup, s. Default `AID_MAX_AGE_S`.
    usable : callable, optional
        Whether a value counts; one that does not is counted and dropped, as
        if it had not come (`tirefriction_ros.core.batch.imu_before` offline).
        Default: every value counts, a non-finite one included (a lookup then
        finds NaN and the observer falls back, as offline).

    Attributes
    ----------
    received, restarts, non_finite, unusable : int
        Samples added; clears by a backward stamp; non-finite values among
        them; values dropped by ``usable``.
    """

    def __init__(self, maxlen: int = 1000, max_age_s: float = AID_MAX_AGE_S,
                 usable: Callable[[float], bool] | None = None) -> None:
        self.maxlen = maxlen
        self.max_age_s = max_age_s
        self.usable = usable
        self._stamps: list[int] = []
        self._values: list[float] = []
        self.received = 0
        self.restarts = 0
        self.non_finite = 0
        self.unusable = 0

    def add(self, stamp_ns: int, value: float) -> None:
        """Insert a sample in stamp order; equal stamps keep their arrival order."""
        self.received += 1
        self.non_finite += not math.isfinite(value)
        if self.usable is not None and not self.usable(value):
            self.unusable += 1
            return
        if self._stamps and stamp_ns < self._stamps[-1] - RESTART_BACK_S * NS_PER_S:
            self.restarts += 1
            self.clear()
        index = bisect.bisect_right(self._stamps, stamp_ns)
        self._stamps.insert(index, stamp_ns)
        self._values.insert(index, value)
        if len(self._stamps) > self.maxlen:
            del self._stamps[0], self._values[0]

    def latest_before(self, at_ns: int) -> float:
        """The last value stamped at or before ``at_ns`` and not older than the limit; NaN."""
        index = bisect.bisect_right(self._stamps, at_ns) - 1
        if index < 0 or at_ns - self._stamps[index] > self.max_age_s * NS_PER_S:
            return math.nan
        return self._values[index]

    def drop_after(self, stamp_ns: int) -> None:
        """Forget the samples stamped after ``stamp_ns`` (those of a stream that ended)."""
        index = bisect.bisect_right(self._stamps, stamp_ns)
        del self._stamps[index:], self._values[index:]

    def latest_stamp_before(self, at_ns: int) -> int | None:
        """The stamp of the value `latest_before` gives, ns; None if none."""
        index = bisect.bisect_right(self._stamps, at_ns) - 1
        return self._stamps[index] if index >= 0 else None

    def clear(self) -> None:
        """Forget every sample."""
        self._stamps.clear()
        self._values.clear()


def wheel_speeds(msg: JointState, names: Sequence[str]) -> NDArray[np.float64] | None:
    """The velocities of ``names`` in that order, rad/s; None if one is missing or not finite.

    The wheel-speed node publishes only checked speeds; this guards against
    another publisher on the topic.
    """
    if len(msg.velocity) != len(msg.name):
        return None
    if list(msg.name) == list(names):
        omega = np.asarray(msg.velocity, dtype=np.float64)
    else:
        column = {name: i for i, name in enumerate(msg.name)}
        if any(name not in column for name in names):
            return None
        omega = np.asarray([msg.velocity[column[name]] for name in names], dtype=np.float64)
    if not np.all(np.isfinite(omega) & (omega >= 0.0)):
        return None
    return omega


class SlipEstimatorNode(EstimatorNode):
    """Run the slip-curve observer (Eq. 2, 4, 9-11) on the validated wheel speeds.

    Parameters
    ----------
    upstream : bool, optional
        Subscribe to ``/tirefriction/wheel_speeds``. Default True; the
        composed pipeline calls `on_validated` instead.
    **kwargs
        Passed to `rclpy.node.Node` (``context``, ``parameter_overrides``, ...).
    """

    node_name = SLIP_ESTIMATOR_NODE

    def __init__(self, *, upstream: bool = True, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.downstream: SlipCurveSink | None = None
        self.ring_memory = self._load_rings()
        self._saved_folds = self._folds()
        self.observer = SlipCurveObserver(self.config, ring_memory=self.ring_memory)
        self.imu = AidBuffer(max_age_s=IMU_MAX_AGE_S, usable=plausible_imu)
        self.reference = AidBuffer()
        self.wheel_rate = RateMeter()
        self.point_rate = RateMeter()
        self.rejected = 0
        self.with_imu = 0
        self.with_reference = 0
        self._last_stamp_ns: int | None = None
        self.curve_pub = self.create_publisher(JointState, SLIP_CURVE_TOPIC, PIPELINE_QOS)
        self._curve_writer = JointStateWriter([*self.config.wheels.names, SLIP_CURVE_SPEED_NAME])
        self.speed_pub = self.create_publisher(TwistStamped, GROUND_SPEED_TOPIC, PIPELINE_QOS)
        self.accel_pub = self.create_publisher(AccelStamped, ACCELERATION_TOPIC, PIPELINE_QOS)
        self.wheel_sub = self.create_subscription(
            JointState, VALIDATED_WHEEL_SPEEDS_TOPIC,
            self.guard(self.on_wheel_speeds, 'wheel speeds'), PIPELINE_QOS,
        ) if upstream else None
        self.imu_sub = self.create_subscription(
            Imu, IMU_TOPIC, self.guard(self.on_imu, 'IMU'), sensor_qos(),
            qos_overriding_options=SENSOR_QOS_OVERRIDES,
        )
        self.reference_sub = self.create_subscription(
            TwistStamped, REFERENCE_SPEED_TOPIC, self.guard(self.on_reference, 'reference'),
            sensor_qos(), qos_overriding_options=SENSOR_QOS_OVERRIDES,
        )
        self.brake_nm: np.ndarray | None = None
        self.brake_sub = self.create_subscription(
            JointState, BRAKE_TORQUE_TOPIC, self.guard(self.on_brake_torque, 'brake torque'),
            sensor_qos(), qos_overriding_options=SENSOR_QOS_OVERRIDES,
        )

    def reconfigure(self, config: EstimatorConfig) -> None:
        """Apply an accepted parameter change; the observer keeps what stays valid."""
        self.observer.reconfigure(config)

    def connect(self, downstream: SlipCurveSink) -> None:
        """Hand every point to ``downstream`` in this process, not through DDS."""
        self.downstream = downstream

    def _load_rings(self) -> RingMemory | None:
        """The tone rings kept in ``observer.tone_ring_state_file``; None without that file."""
        obs = self.config.observer
        path = obs.tone_ring_state_file
        if not (obs.tone_ring_correction and path):
            return None
        teeth, wheels = obs.tone_ring_teeth, len(self.config.wheels.names)
        try:
            memory = RingMemory.read(path, teeth, wheels)
            if memory is not None:
                known = int(memory.known.sum())
                self.get_logger().info(
                    f'tone rings reloaded from {path!r}: {known} of {wheels} wheels known')
                return memory
            self.get_logger().info(f'no tone-ring state in {path!r} yet: learning afresh')
        except (BaselineStateError, RingStateError) as err:
            self.get_logger().warning(f'tone-ring state ignored, learning afresh: {err}')
        return RingMemory(teeth, wheels)

    def _folds(self) -> int:
        return -1 if self.ring_memory is None else int(self.ring_memory.folds.sum())

    def _save_rings(self) -> None:
        """Write the ring memory to its state file once it has learnt something new."""
        folds = self._folds()
        if folds == self._saved_folds or self.ring_memory is None:
            return
        self._saved_folds = folds
        path = self.config.observer.tone_ring_state_file
        try:
            save_state(path, self.ring_memory.to_state())
        except OSError as err:
            self.get_logger().warning(f'tone-ring state not saved to {path!r}: {err}')

    def _new_stream(self) -> None:
        """A fresh observer; what the old one learnt of the rings goes into the memory first."""
        self.observer.finish()
        self.observer = SlipCurveObserver(self.config, ring_memory=self.ring_memory)
        self._save_rings()

    def reset(self) -> None:
        """Start a new stream: a fresh observer and no aid samples, as for a new bag."""
        self._new_stream()
        self.imu.clear()
        self.reference.clear()
        self.brake_nm = None
        self._last_stamp_ns = None

    def restart_stage(self) -> None:
        """On ROS time going back: start a new stream (`reset`)."""
        self.reset()

    def on_imu(self, msg: Imu) -> None:
        """Keep the forward acceleration, m/s^2."""
        self.imu.add(stamp_to_ns(msg.header.stamp), float(msg.linear_acceleration.x))

    def on_reference(self, msg: TwistStamped) -> None:
        """Keep the external ground speed, m/s."""
        self.reference.add(stamp_to_ns(msg.header.stamp), float(msg.twist.linear.x))

    def on_brake_torque(self, msg: JointState) -> None:
        """Keep the latest brake torque of every wheel, N m (``effort``, by name)."""
        column = {name: i for i, name in enumerate(msg.name) if i < len(msg.effort)}
        if all(name in column for name in self.config.wheels.names):
            self.brake_nm = np.array(
                [msg.effort[column[n]] for n in self.config.wheels.names], dtype=np.float64
            )

    def on_wheel_speeds(self, msg: JointState) -> None:
        """Push one validated wheel-speed message through the observer."""
        omega = wheel_speeds(msg, self.config.wheels.names)
        if omega is None:
            self.rejected += 1
            return
        self.push_wheel_speeds(stamp_to_ns(msg.header.stamp), omega)

    def on_validated(self, stamp_ns: int, names: Sequence[str],
                     omega_radps: NDArray[np.float64]) -> None:
        """Take one accepted sample from the wheel-speed node directly (composed pipeline)."""
        mine = self.config.wheels.names
        if tuple(names) != tuple(mine):
            column = {name: i for i, name in enumerate(names)}
            if any(name not in column for name in mine):
                self.rejected += 1
                return
            omega_radps = omega_radps[[column[name] for name in mine]]
        self.push_wheel_speeds(stamp_ns, omega_radps)

    def push_wheel_speeds(self, stamp_ns: int, omega_radps: NDArray[np.float64]) -> None:
        """Push one wheel sample (``wheels.names`` order, rad/s) and publish its point."""
        last_ns = self._last_stamp_ns
        if stamp_ns == last_ns:
            self.rejected += 1
            return
        if last_ns is not None and stamp_ns < last_ns:
            # upstream restarted (a looping replay): a new stream from this sample on
            self._new_stream()
            self.imu.drop_after(stamp_ns)
            self.reference.drop_after(stamp_ns)
            self.brake_nm = None
            back_s = ns_to_seconds(last_ns - stamp_ns)
            self.restart(f'wheel-speed stamps went back {back_s:.3f} s', stage=False)
        self._last_stamp_ns = stamp_ns
        self.wheel_rate.tick()
        sample = WheelSample(
            stamp_ns, omega_radps, self.imu.latest_before(stamp_ns),
            self.reference.latest_before(stamp_ns),
            self.reference.latest_stamp_before(stamp_ns), self.brake_nm,
        )
        self.with_imu += math.isfinite(sample.accel_mps2)
        self.with_reference += math.isfinite(sample.ref_speed_mps)
        point = self.observer.push(sample)
        if self.ring_memory is not None:
            self._save_rings()
        if point is not None:
            self.publish_point(point)

    def publish_point(self, point: SlipCurvePoint) -> None:
        """Hand the point on; publish the slip-curve, ground-speed and acceleration topics."""
        self.point_rate.tick()
        names = self.config.wheels.names
        downstream = self.downstream
        if downstream is not None:
            downstream(point, names)
        # without a hand-off the slip curve is the link to the classifier: always published
        if downstream is None or self.observed(self.curve_pub):
            writer = self._curve_writer
            if writer.names[:-1] != tuple(names):
                writer = self._curve_writer = JointStateWriter([*names, SLIP_CURVE_SPEED_NAME])
            # serialised straight into a buffer: no message object, no per-element checks;
            # the last entry carries the ground speed (velocity) and its std (effort)
            self.curve_pub.publish(writer.write(
                point.stamp_ns, [*point.slip.tolist(), 0.0],
                [*point.mu.tolist(), float(point.speed_mps)],
                [*point.nz_n.tolist(), float(point.speed_std_mps)]))
        if self.observed(self.speed_pub):
            speed = TwistStamped()
            ns_to_stamp(point.stamp_ns, speed.header.stamp)
            speed.twist.linear.x = float(point.speed_mps)
            self.speed_pub.publish(speed)
        if self.observed(self.accel_pub):
            accel = AccelStamped()
            ns_to_stamp(point.stamp_ns, accel.header.stamp)
            accel.accel.linear.x = float(point.accel_mps2)
            self.accel_pub.publish(accel)

    def health(self) -> tuple[int, str, Mapping[str, Any]]:
        """Rates, counts and aid use for the health status."""
        obs = self.config.observer
        values = {
            'wheel_rate_hz': self.wheel_rate.rate_hz,
            'point_rate_hz': self.point_rate.rate_hz,
            'wheel_samples': self.wheel_rate.total,
            'points': self.point_rate.total,
            'rejected': self.rejected,
            'glitches': self.observer.glitches,
            'stuck_samples': self.observer.stuck_samples,
            'use_imu': obs.use_imu,
            'imu_messages': self.imu.received,
            'imu_non_finite': self.imu.non_finite,
            'imu_implausible': self.imu.unusable,
            'samples_with_imu': self.with_imu,
            'use_reference_speed': obs.use_reference_speed,
            'reference_messages': self.reference.received,
            'samples_with_reference': self.with_reference,
        }
        if self.wheel_rate.total == 0:
            return WARN, 'no wheel speeds yet', values
        if self.wheel_rate.rate_hz == 0.0:
            return WARN, 'wheel speeds stopped', values
        if obs.use_imu and self.imu.received == 0:
            return WARN, 'observer.use_imu is set but no IMU message arrived', values
        if obs.use_reference_speed and self.reference.received == 0:
            return WARN, 'observer.use_reference_speed is set but no reference arrived', values
        return OK, 'estimating', values


def main(args: Sequence[str] | None = None) -> None:
    """Run the slip estimator node."""
    run(SlipEstimatorNode, args)


if __name__ == '__main__':
    main()
