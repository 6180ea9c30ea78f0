"""Wheel-speed ingestion: check the vehicle's wheel speeds and pass on the good ones.

Subscribes ``/vehicle/wheel_speeds`` (sensor_msgs/JointState), runs every
message through `tirefriction_ros.core.validation.WheelSpeedValidator` and
publishes the accepted ones on ``/tirefriction/wheel_speeds`` with the wheels
in ``wheels.names`` order, velocities in rad/s and the source stamp unchanged.
Health, with drop counts per reason, goes to ``/diagnostics`` once a second.

In the composed pipeline (`tirefriction_ros.nodes.pipeline`) the node hands
each accepted sample straight to the slip estimator (`connect`), and
``/tirefriction/wheel_speeds`` becomes a topic for observers: published
while ``publish_intermediate`` is true and it has subscribers.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any, Protocol

from sensor_msgs.msg import JointState

from tirefriction_ros.core.validation import DropReason, WheelSpeedValidator
from tirefriction_ros.interfaces import (
    VALIDATED_WHEEL_SPEEDS_TOPIC,
    WHEEL_SPEEDS_TOPIC,
    ns_to_seconds,
    ns_to_seconds_text,
    stamp_to_ns,
)
from tirefriction_ros.nodes.cdr import JointStateFields, read_joint_state
from tirefriction_ros.nodes.common import (
    ERROR,
    OK,
    PIPELINE_QOS,
    SENSOR_QOS_OVERRIDES,
    WARN,
    EstimatorNode,
    RateMeter,
    run,
    sensor_qos,
)
from tirefriction_ros.nodes.names import WHEEL_SPEED_NODE

if TYPE_CHECKING:
    from collections.abc import Sequence

    import numpy as np
    from numpy.typing import NDArray

    from tirefriction_ros.core.params import EstimatorConfig


class WheelSpeedsSink(Protocol):
    """Takes one accepted sample: stamp in ns, wheel names, speeds in rad/s in that order."""

    def __call__(self, stamp_ns: int, names: Sequence[str],
                 omega_radps: NDArray[np.float64]) -> None:
        """Take the sample."""

#: Drop reason of a message whose check raised (a defect, counted in ``defects`` too).
DEFECT = 'defect'
#: Silence after which a node that had been receiving reports WARN, s.
STALE_S = 1.0


class WheelSpeedNode(EstimatorNode):
    """Validate ``/vehicle/wheel_speeds`` and republish the accepted samples.

    Parameters
    ----------
    **kwargs
        Passed to `rclpy.node.Node`, for example ``context`` or
        ``parameter_overrides``.
    """

    node_name = WHEEL_SPEED_NODE

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.validator = WheelSpeedValidator(self.config.wheels, self.config.ingestion)
        self.downstream: WheelSpeedsSink | None = None
        self.received = RateMeter()
        self._last_receive_s: float | None = None
        self._received_at_report = 0
        self._dropped_at_report = 0
        self.publisher = self.create_publisher(
            JointState, VALIDATED_WHEEL_SPEEDS_TOPIC, PIPELINE_QOS
        )
        self.subscription = self.create_subscription(
            JointState, WHEEL_SPEEDS_TOPIC, self.guard(self.on_wheel_speeds, 'wheel speeds'),
            sensor_qos(), qos_overriding_options=SENSOR_QOS_OVERRIDES, raw=True,
        )

    def reconfigure(self, config: EstimatorConfig) -> None:
        """Apply an accepted parameter change; the validator keeps its counters."""
        self.validator.reconfigure(config)

    def connect(self, downstream: WheelSpeedsSink) -> None:
        """Hand every accepted sample to ``downstream`` in this process, not through DDS."""
        self.downstream = downstream

    def restart_stage(self) -> None:
        """Forget the stamp and angle references; the counters stay."""
        self.validator.reset()

    def on_wheel_speeds(self, msg: bytes | JointState) -> None:
        """Check one message and republish it if accepted (a defect counts as a drop).

        The subscription hands over the serialised message (`read_joint_state`
        picks out the fields, without a Python message object); a JointState
        object is taken too.
        """
        self.received.tick()
        last_ns = self.validator.last_stamp_ns
        try:
            fields = read_joint_state(msg) if isinstance(msg, bytes) else _fields(msg)
            stamp_ns = stamp_to_ns(fields.sec, fields.nanosec)
            verdict = self.validator.check(stamp_ns, fields.name, fields.velocity,
                                           fields.position)
        except Exception:
            # keep received = accepted + dropped, then let the guard count the defect
            self.validator.counts[DEFECT] += 1
            raise
        if verdict.restarted and last_ns is not None:
            # the validator has already started the new stream
            back_s = ns_to_seconds(last_ns - stamp_ns)
            self.restart(f'wheel-speed stamps went back {back_s:.3f} s', stage=False)
        omega = verdict.omega_radps
        if omega is None:
            reason = verdict.reason.value if verdict.reason is not None else ''
            self.get_logger().debug(f'dropped wheel speeds: {reason}')
            return
        downstream = self.downstream
        if downstream is not None:
            downstream(stamp_ns, self.validator.wheels.names, omega)
        # without a hand-off this topic is the link to the slip estimator: always published
        if downstream is None or self.observed(self.publisher):
            out = JointState()
            out.header.stamp.sec = fields.sec
            out.header.stamp.nanosec = fields.nanosec
            out.header.frame_id = fields.frame_id
            out.name = list(self.validator.wheels.names)
            out.velocity = omega.tolist()
            self.publisher.publish(out)

    def health(self) -> tuple[int, str, dict[str, Any]]:
        """Health for `Diagnostics`: level, message and values."""
        v = self.validator
        received = self.received.total
        # the priming sample of position mode is expected, not a fault
        dropped = v.dropped - v.counts[DropReason.PRIMING.value]
        recent = dropped - self._dropped_at_report
        self._dropped_at_report = dropped
        # the time of the first report that saw new messages: no clock read per message
        now = time.monotonic()
        if received != self._received_at_report:
            self._received_at_report = received
            self._last_receive_s = now
        last = self._last_receive_s
        silent_s = 0.0 if last is None else now - last
        if received == 0:
            level, message = OK, 'waiting for wheel speeds'
        elif v.accepted == 0:
            level, message = ERROR, f'{received} messages received, none accepted'
        elif silent_s > STALE_S:
            level, message = WARN, f'no wheel speeds for {silent_s:.1f} s'
        elif recent > 0:
            level, message = WARN, f'{recent} messages dropped in the last period'
        else:
            level, message = OK, 'receiving'
        values: dict[str, Any] = {
            'rate_hz': self.received.rate_hz,
            'received': received,
            'accepted': v.accepted,
            'dropped': v.dropped,
        }
        values.update({f'dropped.{r.value}': v.counts[r.value] for r in DropReason})
        values[f'dropped.{DEFECT}'] = v.counts[DEFECT]
        values['gaps'] = v.gaps
        values['ignored_names'] = sum(v.unknown_names.values())
        last = v.last_stamp_ns
        values['last_stamp'] = '' if last is None else ns_to_seconds_text(last)
        return level, message, values


def _fields(msg: JointState) -> JointStateFields:
    stamp = msg.header.stamp
    return JointStateFields(stamp.sec, stamp.nanosec, msg.header.frame_id, msg.name,
                            msg.position, msg.velocity, msg.effort)


def main(args: Sequence[str] | None = None) -> None:
    """Run the wheel-speed node until Ctrl-C."""
    run(WheelSpeedNode, args)


if __name__ == '__main__':
    main()
