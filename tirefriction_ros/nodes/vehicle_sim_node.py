"""Play a simulated braking campaign live: wheel speeds, IMU and the true mu_max.

The campaign's events are simulated one at a time in a background thread
(`tirefriction_ros.sim.background.BackgroundSimulation`), ahead of playback,
and played on one continuous simulated timeline: each event's stamps are offset
so that it starts ``gap_s`` after the previous one ended, and time only moves
forward, also across loops. A wall-clock timer at the sample rate times
``rate`` (at most 1 kHz) publishes every sample whose simulated time has
come. If the next event is not simulated yet, simulated time waits for it,
and a stalled process slows simulated time down instead of catching up in a
burst. The thread is a daemon that stops within milliseconds when asked, so
Ctrl-C ends the node at once, whatever is being simulated.

Topics:

- ``/vehicle/wheel_speeds`` (sensor_msgs/JointState, velocity in rad/s,
  header.stamp = simulated measurement time), sensor QoS (best effort, as a
  vehicle's drivers publish; QoS overrides may make it reliable, for lossless
  recording faster than real time);
- ``/vehicle/imu`` (sensor_msgs/Imu, linear_acceleration.x in m/s^2), if
  the campaign's vehicle has an IMU, with the same QoS;
- ``/vehicle/truth/mu_max`` (std_msgs/Float64), once at the start of each
  event, reliable and transient-local, if ``truth``;
- ``/clock`` (rosgraph_msgs/Clock), the simulated time, if ``publish_clock``:
  nodes started with ``use_sim_time`` then run at ``rate`` times real time;
- ``/diagnostics``: events done, simulated time, achieved real-time factor.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64

from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.interfaces import (
    CLOCK_TOPIC,
    FRAME_ID,
    IMU_TOPIC,
    NS_PER_S,
    TRUTH_MU_MAX_TOPIC,
    WHEEL_SPEEDS_TOPIC,
    ns_to_seconds,
)
from tirefriction_ros.nodes.common import (
    LATCHED_QOS,
    OK,
    SENSOR_QOS_OVERRIDES,
    WARN,
    Diagnostics,
    declare_group,
    ns_to_stamp,
    run,
    sensor_qos,
    wait_for_acknowledgement,
)
from tirefriction_ros.nodes.names import VEHICLE_SIM_NODE
from tirefriction_ros.resources import default_campaign_path
from tirefriction_ros.sim.background import BackgroundSimulation
from tirefriction_ros.sim.params import SimulatorParams
from tirefriction_ros.sim.scenario import load_campaign, with_overrides

if TYPE_CHECKING:
    from collections.abc import Sequence

    from rclpy.parameter import Parameter

    from tirefriction_ros.sim.scenario import SimulatedEvent

#: Shortest playback timer period, s.
MIN_PERIOD_S = 1e-3
#: Longest wall time one tick may advance simulated time by, ns; a stalled
#: process slows the simulation down instead of publishing a burst.
MAX_STEP_NS = 50_000_000


@dataclass
class _Playing:
    """The event being played and how far."""

    event: SimulatedEvent
    offset_ns: int
    wheel_i: int = 0
    imu_i: int = 0


class VehicleSimNode(Node):
    """Publish a campaign's simulated sensor streams in (scaled) real time.

    Parameters
    ----------
    **kwargs
        Passed to `rclpy.node.Node`, for example ``context`` or
        ``parameter_overrides``.

    Raises
    ------
    ConfigError
        If the campaign file is missing or invalid.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(VEHICLE_SIM_NODE, **kwargs)
        params = declare_group(self, SimulatorParams)
        path, seed_value = params.campaign, params.seed
        try:
            campaign = load_campaign(Path(path) if path else default_campaign_path())
        except ConfigError as err:
            self.get_logger().fatal(f'invalid parameters: campaign: {err}')
            raise
        # truth is always simulated; the `truth` parameter decides whether it is published
        self.campaign = with_overrides(campaign, seed_value if seed_value >= 0 else None, True)
        self.specs = self.campaign.events()
        self.simulation = BackgroundSimulation(self.campaign, self.specs)

        self.wheel_publisher = self.create_publisher(
            JointState, WHEEL_SPEEDS_TOPIC, sensor_qos(),
            qos_overriding_options=SENSOR_QOS_OVERRIDES,
        )
        self.imu_publisher = (
            self.create_publisher(
                Imu, IMU_TOPIC, sensor_qos(), qos_overriding_options=SENSOR_QOS_OVERRIDES
            ) if self.campaign.sensors.imu else None
        )
        self.truth_publisher = self.create_publisher(Float64, TRUTH_MU_MAX_TOPIC, LATCHED_QOS)
        self.clock_publisher = (
            self.create_publisher(ClockMsg, CLOCK_TOPIC, 10)
            if params.publish_clock else None
        )

        self.rate = params.rate
        self.started = 0            # events taken for playback, across loops
        self.events_done = 0
        self.done = False
        self.state = 'waiting for the simulation of the first event'
        self._playing: _Playing | None = None
        self._end_ns = 0            # simulated time at which the last event ended
        self.sim_ns = 0             # current simulated time
        self._wall_ns = time.monotonic_ns()
        self._report_at = (time.monotonic_ns(), 0)
        self.timer = self.create_timer(
            self._period_s(), self.tick, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self.add_post_set_parameters_callback(self.on_parameters)
        self.diagnostics = Diagnostics(self, self.report)
        self.get_logger().info(
            f'playing campaign {self.campaign.name!r} (seed {self.campaign.seed}): '
            f'{len(self.specs)} events at {self.rate:g}x real time'
        )

    def _period_s(self) -> float:
        return max(1.0 / (self.campaign.sensors.sample_rate_hz * self.rate), MIN_PERIOD_S)

    def on_parameters(self, params: Sequence[Parameter]) -> None:
        """Apply a new ``rate`` (ranges and read-only flags are checked by rclpy)."""
        for p in params:
            if p.name == 'rate':
                self.rate = float(p.value)
                self.timer.timer_period_ns = int(self._period_s() * NS_PER_S)

    def tick(self) -> None:
        """Advance simulated time and publish every sample that has come due."""
        wall_ns = time.monotonic_ns()
        step_ns = min(wall_ns - self._wall_ns, MAX_STEP_NS)
        self._wall_ns = wall_ns
        wanted = int(self.get_parameter('wait_for_subscribers').value)
        if self.sim_ns == 0 and self.wheel_publisher.get_subscription_count() < wanted:
            self.state = f'waiting for {wanted} subscribers'
            return
        p = self._playing or self._start_next()
        if p is None:
            self._publish_clock()
            return
        # t_sim += rate * dt_wall
        self.sim_ns += int(step_ns * self.rate)
        # the clock first, so that a sample is never received before its time
        self._publish_clock()
        rec = p.event.recording
        due_ns = self.sim_ns - p.offset_ns
        while p.wheel_i < rec.wheel_stamps_ns.size and rec.wheel_stamps_ns[p.wheel_i] <= due_ns:
            self._publish_wheels(p, p.wheel_i)
            p.wheel_i += 1
        while p.imu_i < rec.imu_stamps_ns.size and rec.imu_stamps_ns[p.imu_i] <= due_ns:
            self._publish_imu(p, p.imu_i)
            p.imu_i += 1
        if p.wheel_i == rec.wheel_stamps_ns.size and p.imu_i == rec.imu_stamps_ns.size:
            self._end_ns = p.offset_ns + int(rec.wheel_stamps_ns[-1])
            self.events_done += 1
            self._playing = None

    def _start_next(self) -> _Playing | None:
        """Take the next simulated event for playback; None if there is none yet."""
        if self.started >= len(self.specs) and not self.get_parameter('loop').value:
            self._finish()
            return None
        index = self.started % len(self.specs)
        try:
            event = self.simulation.result(index)
        except Exception as err:  # a failed event must not stop the campaign
            self.started += 1
            self.get_logger().error(f'event {index} failed to simulate: {err!r}')
            return None
        if event is None:
            # the simulation is behind: simulated time waits for it
            self.state = 'waiting for the simulation of the next event'
            return None
        self.started += 1
        gap_ns = int(float(self.get_parameter('gap_s').value) * NS_PER_S)
        self._playing = _Playing(event, offset_ns=self._end_ns + gap_ns)
        self.state = f'playing {event.spec.name}'
        truth = event.recording.truth_mu_max
        if truth is not None and self.get_parameter('truth').value:
            self.truth_publisher.publish(Float64(data=float(truth)))
        self.get_logger().info(
            f'event {event.spec.name}: mu_max {event.spec.mu_max:.3f}, '
            f'{event.recording.duration_s:.2f} s from '
            f't = {ns_to_seconds(self._playing.offset_ns):.3f} s'
        )
        return self._playing

    def _finish(self) -> None:
        if self.done:
            return
        self.done = True
        self.state = f'campaign done: {self.events_done} events'
        self.timer.cancel()
        self.simulation.stop(timeout_s=0.0)
        self.get_logger().info(
            f'campaign done: {self.events_done} events, '
            f'{ns_to_seconds(self.sim_ns):.3f} s simulated'
        )
        self.diagnostics.publish_health()
        if self.get_parameter('exit_when_done').value:
            self._exit_timer = self.create_timer(
                1.0, self._exit, clock=Clock(clock_type=ClockType.STEADY_TIME)
            )

    def _exit(self) -> None:
        self._acknowledged()
        # ends the spin loop of `run`, which then destroys the node
        rclpy.try_shutdown(context=self.context)

    def _acknowledged(self) -> None:
        streams = (self.wheel_publisher, self.imu_publisher, self.truth_publisher)
        wait_for_acknowledgement(self, [p for p in streams if p is not None], 'vehicle data')

    def _publish_wheels(self, p: _Playing, i: int) -> None:
        rec = p.event.recording
        msg = JointState()
        ns_to_stamp(p.offset_ns + int(rec.wheel_stamps_ns[i]), msg.header.stamp)
        msg.header.frame_id = FRAME_ID
        msg.name = list(rec.wheel_names)
        msg.velocity = rec.omega_radps[i].tolist()
        self.wheel_publisher.publish(msg)

    def _publish_imu(self, p: _Playing, i: int) -> None:
        if self.imu_publisher is None:
            return
        rec = p.event.recording
        msg = Imu()
        ns_to_stamp(p.offset_ns + int(rec.imu_stamps_ns[i]), msg.header.stamp)
        msg.header.frame_id = FRAME_ID
        # covariance[0] = -1 marks orientation and rate as not measured (sensor_msgs/Imu)
        msg.orientation_covariance[0] = -1.0
        msg.angular_velocity_covariance[0] = -1.0
        msg.linear_acceleration.x = float(rec.imu_accel_mps2[i])
        self.imu_publisher.publish(msg)

    def _publish_clock(self) -> None:
        if self.clock_publisher is not None and not self.done:
            msg = ClockMsg()
            ns_to_stamp(self.sim_ns, msg.clock)
            self.clock_publisher.publish(msg)

    def report(self) -> tuple[int, str, dict[str, Any]]:
        """Health for `Diagnostics`: level, message and values."""
        wall_ns = time.monotonic_ns()
        last_wall_ns, last_sim_ns = self._report_at
        self._report_at = (wall_ns, self.sim_ns)
        achieved = (self.sim_ns - last_sim_ns) / max(wall_ns - last_wall_ns, 1)
        level = WARN if self.state.startswith('waiting') and self.started else OK
        return level, self.state, {
            'campaign': self.campaign.name,
            'events_done': self.events_done,
            'events_total': len(self.specs),
            'sim_time_s': ns_to_seconds(self.sim_ns),
            'rate': self.rate,
            'real_time_factor': achieved,
        }

    def destroy_node(self) -> None:
        """Stop the simulation, let subscribers get what they missed, destroy the node.

        The simulation gets at most 1 s to stop; the subscribers, see
        `wait_for_acknowledgement`.
        """
        if self.simulation.running:
            if self.simulation.stop(timeout_s=1.0):
                self.get_logger().info('simulation stopped before the campaign was simulated')
            else:
                # a daemon thread: it does not keep the process alive
                self.get_logger().warning('simulation thread did not stop within 1 s')
        self._acknowledged()
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> None:
    """Run the vehicle simulator until Ctrl-C."""
    run(VehicleSimNode, args)


if __name__ == '__main__':
    main()
