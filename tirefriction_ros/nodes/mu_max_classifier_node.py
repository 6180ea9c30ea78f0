"""mu_max classifier node: slip-curve points in, one road estimate per event out.

One `EventEstimator` per braked wheel (``wheels.braked``) segments that
wheel's (mu, s) stream, fits the slip slope of Eq. (7) of [1]_ while an
event is live and classifies k_cut when it ends, as the offline evaluation
does. With ``vehicle.driven_axle`` set, each driven wheel also has a
traction estimator, decided at ``traction.mu_cut``; the road-estimate
status says which (``kind``: ``braking`` or ``traction``).

Topics
------
Subscribes ``/tirefriction/slip_curve`` (sensor_msgs/JointState: position =
slip, velocity = mu, columns found by wheel name; the ``ground_speed``
entry's effort is the ground speed's standard deviation, which leaves a
braking undecided above ``observer.max_speed_std_mps``, as offline; without
that entry it counts as 0). Publishes:

- ``/tirefriction/k_cut`` (geometry_msgs/Vector3Stamped), per sample of a
  live event: frame_id = wheel, x = current k (NaN before a fit), y = delta,
  z = friction demand so far; for observers, so published while
  ``publish_intermediate`` is true and it has subscribers;
- ``/tirefriction/road_estimate`` (diagnostic_msgs/DiagnosticArray, latched with the last
  100 events),
  per event, stamped with the event's last sample: one DiagnosticStatus named
  ``tirefriction: road estimate``, also sent once to ``/diagnostics``;
- ``/tirefriction/mu_max`` (geometry_msgs/Vector3Stamped, latched): frame_id =
  wheel, x = mu_max (NaN when undecided), y = confidence, z = k;
- ``/tirefriction/surface`` (std_msgs/String, latched): the class name, or
  ``undecided``;
- ``/tirefriction/road_belief`` (diagnostic_msgs/DiagnosticArray, latched),
  after each event, stamped like it: one DiagnosticStatus named
  ``tirefriction: road belief``, the fused belief of every braked wheel's
  filter (`tirefriction_ros.core.belief.road_belief_state`) and of each side
  of the car, so that a split-mu road says which side is slippery.

The road-belief values are text: for ``fused``, ``left`` and ``right``,
``<side>_surface`` ('' before any usable braking), ``<side>_probability``,
``<side>_wheels`` (space separated) and ``<side>_p_<class>`` per class;
``slippery_side``, ``left`` or ``right`` when the sides' surfaces differ,
else ''.

The road-estimate values are text: ``wheel``; ``t_start`` and ``t_end`` in
seconds, exact to the nanosecond; ``mu_cut``, ``k``, ``delta``,
``confidence`` and ``demand`` in the shortest form that reads back as the
same float; ``surface`` and ``mu_max``, both ``''`` when undecided (null in
the ``evaluate`` JSON); ``n_samples``, ``end_reason`` and ``reason``;
``pooled_with``, the wheel in the same track whose braking the decision
pooled (`tirefriction_ros.core.tracks`), ``''`` when decided alone. A NaN
is ``''``.

With ``baseline.learn`` the node learns the vehicle's classes from the
brakings it sees, without labels (`tirefriction_ros.core.baseline`, the
fits of ``calibrate --unlabelled``), and decides with them: after each
braking with a slope at mu_cut it refits ``classifier.k_mean``, ``k_std``,
``k_threshold`` and ``k_noise_std``, and for method ``shape`` its (log k, b)
statistics from the brakings' curvature fits. With ``baseline.state_file``
the brakings are kept in that file, written atomically after each braking and reloaded at
start; a missing file starts a fresh baseline, and so does an unreadable or
corrupt one, with a warning that says why. The health status says what the
baseline holds (``baseline``).

In the composed pipeline the node takes its points from the slip estimator
by a direct call (``upstream=False``, no subscription to the slip curve;
see `on_point`).

A runtime parameter change never leaves an event half changed
(`EventEstimator.reconfigure`): new ``classifier`` values decide a live event;
new ``events`` and ``regression`` values wait until the live event ends; a
wheel no longer braked has its live event decided at once.

References
----------
.. [1] S. Mueller, M. Uchanski, K. Hedrick, ASME JDSMC 125 (2003) 607.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from tirefriction_ros.core.baseline import (
    BaselineStateError,
    OnlineBaseline,
    learnable,
    load_state,
    save_state,
)
from tirefriction_ros.core.belief import road_belief_state
from tirefriction_ros.core.estimator import WheelEstimators
from tirefriction_ros.interfaces import (
    HARDWARE_ID,
    K_CUT_TOPIC,
    MU_MAX_TOPIC,
    ROAD_BELIEF_STATUS,
    ROAD_BELIEF_TOPIC,
    ROAD_ESTIMATE_STATUS,
    ROAD_ESTIMATE_TOPIC,
    SLIP_CURVE_SPEED_NAME,
    SLIP_CURVE_TOPIC,
    SURFACE_TOPIC,
    UNDECIDED,
    ns_to_seconds,
    ns_to_seconds_text,
)
from tirefriction_ros.nodes.common import (
    EVENT_QOS,
    LATCHED_QOS,
    OK,
    PIPELINE_QOS,
    WARN,
    EstimatorNode,
    RateMeter,
    ns_to_stamp,
    run,
    stamp_to_ns,
    wait_for_acknowledgement,
)
from tirefriction_ros.nodes.names import MU_MAX_CLASSIFIER_NODE

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    from tirefriction_ros.core.belief import RoadBeliefState
    from tirefriction_ros.core.estimator import EventEstimate
    from tirefriction_ros.core.observer import SlipCurvePoint
    from tirefriction_ros.core.params import EstimatorConfig
    from tirefriction_ros.core.regression import SlopeFit



def status_text(value: object) -> str:
    """A record value as DiagnosticStatus text: '' for None, floats that read back exactly."""
    if value is None:
        return ''
    if isinstance(value, float):
        # repr is the shortest text that reads back as the same float
        return repr(value) if math.isfinite(value) else ''
    return str(value)


def road_estimate_values(estimate: EventEstimate) -> dict[str, str]:
    """The values of the road-estimate status: `EventEstimate.to_record` as text."""
    values = {key: status_text(value) for key, value in estimate.to_record().items()}
    # stamps exact to the nanosecond; a float of seconds would round them
    values['t_start'] = ns_to_seconds_text(estimate.t_start_ns)
    values['t_end'] = ns_to_seconds_text(estimate.t_end_ns)
    return values


def road_estimate_status(estimate: EventEstimate) -> DiagnosticStatus:
    """The ``tirefriction: road estimate`` DiagnosticStatus of one event."""
    d = estimate.decision
    who = estimate.wheel if estimate.kind == 'braking' else f'{estimate.wheel} {estimate.kind}'
    if d.decided:
        message = f'{who}: {d.surface}, mu_max {d.mu_max:.2f}'
    else:
        message = f'{who}: {UNDECIDED} ({d.reason})'
    values = road_estimate_values(estimate)
    return DiagnosticStatus(
        level=bytes([OK]), name=ROAD_ESTIMATE_STATUS, message=message, hardware_id=HARDWARE_ID,
        values=[KeyValue(key=k, value=v) for k, v in values.items()],
    )


def road_belief_values(state: RoadBeliefState) -> dict[str, str]:
    """The values of the road-belief status, as text."""
    values: dict[str, str] = {}
    for side, belief in (('fused', state.fused), ('left', state.left),
                         ('right', state.right)):
        values[f'{side}_surface'] = belief.surface or ''
        values[f'{side}_probability'] = status_text(float(belief.probability))
        values[f'{side}_wheels'] = ' '.join(belief.wheels)
        for surface, p in zip(state.surfaces, belief.belief, strict=True):
            values[f'{side}_p_{surface}'] = status_text(float(p))
    values['slippery_side'] = state.slippery_side or ''
    return values


def road_belief_status(state: RoadBeliefState) -> DiagnosticStatus:
    """The ``tirefriction: road belief`` DiagnosticStatus."""
    fused = state.fused
    if fused.surface is None:
        message = 'no usable braking yet'
    else:
        message = f'{fused.surface} ({fused.probability:.2f})'
        if state.slippery_side is not None:
            message += f'; {state.slippery_side} side slippery'
    return DiagnosticStatus(
        level=bytes([OK]), name=ROAD_BELIEF_STATUS, message=message, hardware_id=HARDWARE_ID,
        values=[KeyValue(key=k, value=v) for k, v in road_belief_values(state).items()],
    )


class MuMaxClassifierNode(EstimatorNode):
    """Segment braking events, fit k_cut and classify the road, per braked wheel.

    Parameters
    ----------
    upstream : bool, optional
        Subscribe to ``/tirefriction/slip_curve``. Default True; the
        composed pipeline calls `on_point` instead.
    **kwargs
        Passed to `rclpy.node.Node` (``context``, ``parameter_overrides``, ...).
    """

    node_name = MU_MAX_CLASSIFIER_NODE

    def __init__(self, *, upstream: bool = True, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._columns: tuple[tuple[str, ...], dict[str, int]] = ((), {})
        self.baseline = OnlineBaseline(self.config.baseline, self.config.classifier)
        self.baseline_saved = 0
        self._load_baseline()
        self.estimators = WheelEstimators(self.effective_config(), keep_samples=False)
        self.last_decision: EventEstimate | None = None
        self.decisions = 0
        self.undecided = 0
        self.rejected = 0
        self.malformed = 0
        self._last_stamp_ns: int | None = None
        self.sample_rate = RateMeter()
        self.k_cut_pub = self.create_publisher(Vector3Stamped, K_CUT_TOPIC, PIPELINE_QOS)
        self.road_pub = self.create_publisher(DiagnosticArray, ROAD_ESTIMATE_TOPIC, EVENT_QOS)
        self.mu_max_pub = self.create_publisher(Vector3Stamped, MU_MAX_TOPIC, LATCHED_QOS)
        self.surface_pub = self.create_publisher(String, SURFACE_TOPIC, LATCHED_QOS)
        self.belief_pub = self.create_publisher(DiagnosticArray, ROAD_BELIEF_TOPIC, LATCHED_QOS)
        self.curve_sub = self.create_subscription(
            JointState, SLIP_CURVE_TOPIC, self.guard(self.on_slip_curve, 'slip curve'),
            PIPELINE_QOS,
        ) if upstream else None

    def effective_config(self) -> EstimatorConfig:
        """The configuration the estimators decide with: the learnt baseline on the parameters."""
        if not self.config.baseline.learn:
            return self.config
        return self.config.replace(classifier=self.baseline.apply(self.config.classifier))

    def _load_baseline(self) -> None:
        path = self.config.baseline.state_file
        if not (self.config.baseline.learn and path):
            return
        try:
            state = load_state(path)
            if state is None:
                self.get_logger().info(f'no baseline state in {path!r} yet: a fresh baseline')
                return
            self.baseline.restore(state)
        except BaselineStateError as err:
            self.get_logger().warning(f'baseline state ignored, starting a fresh baseline: {err}')
            return
        self.get_logger().info(
            f'baseline reloaded from {path!r}: {self.baseline_status()}')

    def baseline_status(self) -> str:
        """What the baseline holds, in words."""
        if not self.config.baseline.learn:
            return 'off'
        n = len(self.baseline.slopes)
        fitted = self.baseline.fitted
        if fitted is None:
            why = f' ({self.baseline.last_error})' if self.baseline.last_error else ''
            return f'{n} of {self.config.baseline.min_brakings} brakings for a first fit{why}'
        means = ', '.join(f'{s} {m:.1f}' for s, m in zip(fitted.surfaces, fitted.k_mean,
                                                        strict=True))
        shape = '' if self.baseline.shape_learnt else ', slope classes only'
        return f'learnt from {n} brakings: k_mean {means}{shape}'

    def learn(self, estimate: EventEstimate) -> None:
        """Teach the baseline one braking; refit, decide with the new classes, save the state."""
        if not (self.config.baseline.learn and learnable(estimate, self.config)):
            return
        fitted = self.baseline.push(estimate.k, estimate.k_std, estimate.shape)
        if fitted is not None:
            done = self.estimators.reconfigure(self.effective_config())
            for estimate_done in done:
                self.publish_decision(estimate_done)
        path = self.config.baseline.state_file
        if path:
            try:
                save_state(path, self.baseline.state())
            except OSError as err:
                self.get_logger().error(f'cannot write the baseline state {path!r}: {err}',
                                        throttle_duration_sec=60.0)
            else:
                self.baseline_saved += 1

    def reconfigure(self, config: EstimatorConfig) -> None:
        """Apply an accepted parameter change without half-changing a live event.

        New classes or a new mu_cut start a fresh baseline: the slopes kept
        were taken at the old one.
        """
        old = self.baseline
        if (config.classifier.surfaces != old.template.surfaces
                or config.classifier.mu_cut != old.template.mu_cut
                or config.baseline != old.params):
            self.baseline = OnlineBaseline(config.baseline, config.classifier)
            if config.classifier.surfaces == old.template.surfaces and (
                    config.classifier.mu_cut == old.template.mu_cut):
                self.baseline.slopes.extend(old.slopes)
                self.baseline.refit()
        else:
            self.baseline.template = config.classifier
        done = self.estimators.reconfigure(self.effective_config())
        for estimate in done:
            self.publish_decision(estimate)

    def restart_stage(self) -> None:
        """On time going back: decide the live events (`finish`) and start afresh."""
        self.finish()
        self._last_stamp_ns = None

    def on_slip_curve(self, msg: JointState) -> None:
        """Feed each braked wheel's (mu, s) to its estimator; publish k_cut and decisions.

        A message stamped before the last one means that upstream restarted
        (a looping replay): the live events are decided and a new stream
        begins. A message stamped like the last one, or lacking a braked
        wheel, is counted in ``malformed``.
        """
        self.sample_rate.tick()
        stamp_ns = stamp_to_ns(msg.header.stamp)
        column = self._column(msg.name)
        usable = min(len(msg.position), len(msg.velocity))
        missing = [w for w in self.estimators.wheels if column.get(w, usable) >= usable]
        if missing:
            self.malformed += 1
            self.rejected += len(missing)
            return
        speed = column.get(SLIP_CURVE_SPEED_NAME)
        speed_std = 0.0
        if speed is not None and speed < len(msg.effort):
            speed_std = float(msg.effort[speed])
        if self._new_stamp(stamp_ns):
            self._push(stamp_ns, column, msg.velocity, msg.position, speed_std)

    def on_point(self, point: SlipCurvePoint, names: Sequence[str]) -> None:
        """Take one point from the slip estimator directly (composed pipeline).

        The samples carry the point's ground-speed uncertainty, as offline
        (`tirefriction_ros.core.pipeline.FrictionPipeline.push_point`).
        """
        self.sample_rate.tick()
        column = self._column(names)
        missing = [w for w in self.estimators.wheels if w not in column]
        if missing:
            self.malformed += 1
            self.rejected += len(missing)
            return
        if self._new_stamp(point.stamp_ns):
            self._push(point.stamp_ns, column, point.mu, point.slip, point.speed_std_mps)

    def _new_stamp(self, stamp_ns: int) -> bool:
        """Check the stamp order; restart when it went back. False for a repeated stamp."""
        last_ns = self._last_stamp_ns
        if stamp_ns == last_ns:
            self.malformed += 1
            return False
        if last_ns is not None and stamp_ns < last_ns:
            back_s = ns_to_seconds(last_ns - stamp_ns)
            self.restart(f'slip-curve stamps went back {back_s:.3f} s')
        self._last_stamp_ns = stamp_ns
        return True

    def _column(self, names: Sequence[str]) -> dict[str, int]:
        """Column of each name; cached for the last list of names."""
        key = tuple(names)
        if key != self._columns[0]:
            self._columns = (key, {name: i for i, name in enumerate(key)})
        return self._columns[1]

    def _push(self, stamp_ns: int, column: Mapping[str, int], mu: Sequence[float],
              slip: Sequence[float], speed_std_mps: float) -> None:
        for estimate in self.estimators.push(stamp_ns, column, mu, slip, speed_std_mps):
            self.publish_decision(estimate)
        if self.observed(self.k_cut_pub):
            for wheel, estimator in self.estimators.every():
                if estimator.live:
                    self.publish_k_cut(wheel, stamp_ns, estimator.current_fit())

    def finish(self) -> list[EventEstimate]:
        """End the stream: decide the live events and start afresh, as at the end of a bag."""
        done = self.estimators.finish()
        for estimate in done:
            self.publish_decision(estimate)
        self.estimators = WheelEstimators(self.effective_config(), keep_samples=False)
        return done

    def publish_k_cut(self, wheel: str, stamp_ns: int, fit: SlopeFit) -> None:
        """Publish the running fit of a live event."""
        msg = Vector3Stamped()
        msg.header.frame_id = wheel
        ns_to_stamp(stamp_ns, msg.header.stamp)
        msg.vector.x, msg.vector.y, msg.vector.z = float(fit.k), float(fit.delta), fit.mu_cut
        self.k_cut_pub.publish(msg)

    def publish_decision(self, estimate: EventEstimate) -> None:
        """Publish one event's decision on the road-estimate topics and /diagnostics."""
        d = estimate.decision
        self.last_decision = estimate
        self.decisions += 1
        self.undecided += not d.decided
        status = road_estimate_status(estimate)
        array = DiagnosticArray(status=[status])
        ns_to_stamp(estimate.t_end_ns, array.header.stamp)
        mu_max = Vector3Stamped()
        mu_max.header.frame_id = estimate.wheel
        ns_to_stamp(estimate.t_end_ns, mu_max.header.stamp)
        mu_max.vector.x = math.nan if d.mu_max is None else float(d.mu_max)
        mu_max.vector.y = float(d.confidence)
        mu_max.vector.z = float(estimate.k)
        self.road_pub.publish(array)
        self.mu_max_pub.publish(mu_max)
        self.surface_pub.publish(String(data=d.surface or UNDECIDED))
        self.diagnostics.publish([status])
        self.get_logger().info(status.message)
        self.publish_belief(estimate.t_end_ns)
        self.learn(estimate)

    def road_belief(self) -> RoadBeliefState:
        """The fused road belief of every estimated wheel's filter now (brakings and traction)."""
        return road_belief_state(
            self.config.classifier.surfaces, self.estimators.beliefs, self.config.wheels.names,
        )

    def publish_belief(self, stamp_ns: int) -> None:
        """Publish the fused road belief on ``/tirefriction/road_belief``."""
        array = DiagnosticArray(status=[road_belief_status(self.road_belief())])
        ns_to_stamp(stamp_ns, array.header.stamp)
        self.belief_pub.publish(array)

    def health(self) -> tuple[int, str, Mapping[str, Any]]:
        """Counts, live events and the last decision for the health status."""
        values: dict[str, Any] = {
            'sample_rate_hz': self.sample_rate.rate_hz,
            'samples': self.sample_rate.total,
            'rejected': self.rejected,
            'malformed': self.malformed,
            'live_events': ' '.join(w if e.kind == 'braking' else f'{w}/{e.kind}'
                                    for w, e in self.estimators.every() if e.live),
            'decisions': self.decisions,
            'undecided': self.undecided,
            'baseline': self.baseline_status(),
        }
        if self.last_decision is not None:
            last = road_estimate_values(self.last_decision)
            values.update({f'last_{key}': last[key] for key in (
                'wheel', 't_end', 'surface', 'mu_max', 'k', 'confidence', 'reason')})
        if self.malformed:
            return WARN, (f'{self.malformed} slip-curve messages dropped: a braked wheel '
                          'missing or a repeated stamp'), values
        if self.last_decision is None:
            return OK, 'no decision yet', values
        return OK, road_estimate_status(self.last_decision).message, values

    def destroy_node(self) -> None:
        """Let reliable subscribers get the decisions they missed, then destroy the node."""
        wait_for_acknowledgement(self, [self.road_pub, self.k_cut_pub], 'decisions')
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> None:
    """Run the mu_max classifier node."""
    run(MuMaxClassifierNode, args)


if __name__ == '__main__':
    main()
