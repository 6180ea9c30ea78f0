"""Wheel-speed ingestion: check the vehicle's wheel speeds and pass on the good ones.

Subscribes ``/vehicle/wheel_speeds`` (sensor_msgs/JointState), runs every
message through `tirefriction_ros.core.validation.WheelSpeedValidator` and
publishes the accepted ones on ``/tirefriction/wheel_speeds`` with the wheels
in ``wheels.names`` order, velocities in rad/s and the source stamp unchanged.
Health, with drop counts per reason, goes to ``/diagnostics`` once a second.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

from sensor_msgs.msg import JointState

from tirefriction_ros.core.validation import DropReason, WheelSpeedValidator
from tirefriction_ros.interfaces import (
    VALIDATED_WHEEL_SPEEDS_TOPIC,
    WHEEL_SPEEDS_TOPIC,
    ns_to_seconds_text,
)
from tirefriction_ros.nodes.common import (
    ERROR,
    OK,
    PIPELINE_QOS,
    SENSOR_QOS,
    WARN,
    EstimatorNode,
    RateMeter,
    run,
    stamp_to_ns,
)
from tirefriction_ros.nodes.names import WHEEL_SPEED_NODE

if TYPE_CHECKING:
    from collections.abc import Sequence

    from tirefriction_ros.core.params import EstimatorConfig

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
        self.received = RateMeter()
        self._last_receive_s: float | None = None
        self._dropped_at_report = 0
        self.publisher = self.create_publisher(
            JointState, VALIDATED_WHEEL_SPEEDS_TOPIC, PIPELINE_QOS
        )
        self.subscription = self.create_subscription(
            JointState, WHEEL_SPEEDS_TOPIC, self.guard(self.on_wheel_speeds, 'wheel speeds'),
            SENSOR_QOS,
        )

    def reconfigure(self, config: EstimatorConfig) -> None:
        """Apply an accepted parameter change; the validator keeps its counters."""
        self.validator.reconfigure(config)

    def restart_stage(self) -> None:
        """Forget the stamp and angle references; the counters stay."""
        self.validator.reset()

    def on_wheel_speeds(self, msg: JointState) -> None:
        """Check one message and republish it if accepted (a defect counts as a drop)."""
        self.received.tick()
        self._last_receive_s = time.monotonic()
        stamp_ns = stamp_to_ns(msg.header.stamp)
        last_ns = self.validator.last_stamp_ns
        try:
            verdict = self.validator.check(stamp_ns, msg.name, msg.velocity, msg.position)
        except Exception:
            # keep received = accepted + dropped, then let the guard count the defect
            self.validator.counts[DEFECT] += 1
            raise
        if verdict.restarted and last_ns is not None:
            # the validator has already started the new stream
            self.restart(f'wheel-speed stamps went back {(last_ns - stamp_ns) / 1e9:.3f} s',
                         stage=False)
        if verdict.omega_radps is None:
            reason = verdict.reason.value if verdict.reason is not None else ''
            self.get_logger().debug(f'dropped wheel speeds: {reason}')
            return
        out = JointState()
        out.header.stamp = msg.header.stamp
        out.header.frame_id = msg.header.frame_id
        out.name = list(self.validator.wheels.names)
        out.velocity = verdict.omega_radps.tolist()
        self.publisher.publish(out)

    def health(self) -> tuple[int, str, dict[str, Any]]:
        """Health for `Diagnostics`: level, message and values."""
        v = self.validator
        received = self.received.total
        # the priming sample of position mode is expected, not a fault
        dropped = v.dropped - v.counts[DropReason.PRIMING.value]
        recent = dropped - self._dropped_at_report
        self._dropped_at_report = dropped
        last = self._last_receive_s
        silent_s = 0.0 if last is None else time.monotonic() - last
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


def main(args: Sequence[str] | None = None) -> None:
    """Run the wheel-speed node until Ctrl-C."""
    run(WheelSpeedNode, args)


if __name__ == '__main__':
    main()
