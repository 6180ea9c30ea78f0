"""Live nodes and offline evaluation give the same decisions on the same recordings.

A small seeded campaign (2 dry and 2 soapy events) is simulated in memory.
Its wheel speeds and IMU samples are published into the live nodes with
their original stamps, one recording after another with a time offset
between them, and the classifier's road estimates are compared with
`estimate_recording` on the same recordings, event for event.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_fixtures import spin_until
from sensor_msgs.msg import Imu, JointState

from tirefriction_ros.core.params import EstimatorConfig, ObserverParams
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.interfaces import ROAD_ESTIMATE_STATUS
from tirefriction_ros.nodes.common import PIPELINE_QOS, ns_to_stamp
from tirefriction_ros.nodes.mu_max_classifier_node import MuMaxClassifierNode
from tirefriction_ros.nodes.pipeline import make_nodes
from tirefriction_ros.nodes.slip_estimator_node import SlipEstimatorNode
from tirefriction_ros.nodes.wheel_speed_node import WheelSpeedNode
from tirefriction_ros.sim.scenario import load_campaign, simulate_event

if TYPE_CHECKING:

    from rclpy.context import Context

    from tirefriction_ros.core.estimator import EventEstimate
    from tirefriction_ros.core.recording import VehicleRecording

CAMPAIGN = Path(__file__).resolve().parents[2] / 'config' / 'campaign_paper.yaml'
#: Recording i is shifted to start near T0 + i * SPACING: epoch-sized stamps, far apart.
T0_NS = 1_700_000_000_000_000_000
SPACING_NS = 100_000_000_000
BURST = 10




@functools.cache
def recordings() -> tuple[VehicleRecording, ...]:
    """Two dry and two soapy seeded events, shifted to epoch stamps 100 s apart."""
    campaign = load_campaign(CAMPAIGN)
    dry, soapy = campaign.surfaces
    campaign = dataclasses.replace(campaign, surfaces=(
        dataclasses.replace(dry, count=2), dataclasses.replace(soapy, count=2)))
    out = []
    for i, spec in enumerate(campaign.events()):
        rec = simulate_event(campaign, spec).recording
        shift = T0_NS + i * SPACING_NS
        out.append(dataclasses.replace(
            rec, wheel_stamps_ns=rec.wheel_stamps_ns + shift,
            imu_stamps_ns=rec.imu_stamps_ns + shift,
        ))
    return tuple(out)


def stamp_text_ns(text: str) -> int:
    sec, frac = text.split('.')
    return int(sec) * 1_000_000_000 + int(frac.ljust(9, '0'))


def number(text: str) -> float:
    return float(text) if text else math.nan


def assert_same_decisions(live: list[dict[str, str]], offline: list[EventEstimate]) -> None:
    assert len(live) == len(offline), f'{len(live)} live and {len(offline)} offline events'
    for i, (values, event) in enumerate(zip(live, offline, strict=True)):
        case = f'event {i} ({event.wheel}, t_start {event.t_start:.2f} s)'
        d = event.decision
        assert values['wheel'] == event.wheel, case
        assert stamp_text_ns(values['t_start']) == event.t_start_ns, case
        assert stamp_text_ns(values['t_end']) == event.t_end_ns, case
        assert values['surface'] == (d.surface or ''), case
        assert values['end_reason'] == event.end_reason.value, case
        assert int(values['n_samples']) == event.n_samples, case
        np.testing.assert_allclose(
            [number(values[k]) for k in ('k', 'mu_cut', 'confidence', 'delta', 'mu_max')],
            [event.k, event.mu_cut, d.confidence, event.delta,
             math.nan if d.mu_max is None else d.mu_max],
            rtol=1e-9, atol=0.0, err_msg=case,
        )


class Probe:
    """Publishes the vehicle inputs and collects the road estimates."""

    def __init__(self, context: Context, wheel_topic: str) -> None:
        self.node = Node('equivalence_probe', context=context)
        self.wheels = self.node.create_publisher(JointState, wheel_topic, PIPELINE_QOS)
        self.imu = self.node.create_publisher(Imu, '/vehicle/imu', PIPELINE_QOS)
        self.estimates: list[dict[str, str]] = []
        self.on_diagnostics: list[dict[str, str]] = []
        self.node.create_subscription(
            DiagnosticArray, '/tirefriction/road_estimate', self._on_estimate, 50
        )
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)

    def _on_estimate(self, msg: DiagnosticArray) -> None:
        self.estimates.extend({kv.key: kv.value for kv in s.values} for s in msg.status)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        self.on_diagnostics.extend(
            {kv.key: kv.value for kv in s.values} for s in msg.status
            if s.name == ROAD_ESTIMATE_STATUS
        )


def wheel_message(rec: VehicleRecording, i: int) -> JointState:
    msg = JointState(name=list(rec.wheel_names), velocity=rec.omega_radps[i].tolist())
    ns_to_stamp(int(rec.wheel_stamps_ns[i]), msg.header.stamp)
    return msg


def imu_message(rec: VehicleRecording, i: int) -> Imu:
    msg = Imu()
    ns_to_stamp(int(rec.imu_stamps_ns[i]), msg.header.stamp)
    msg.linear_acceleration.x = float(rec.imu_accel_mps2[i])
    return msg


def test_slip_and_classifier_nodes_decide_as_offline(ros_context: Context) -> None:
    config = EstimatorConfig(observer=ObserverParams(use_imu=True))
    slip = SlipEstimatorNode(
        context=ros_context, parameter_overrides=[Parameter('observer.use_imu', value=True)]
    )
    classifier = MuMaxClassifierNode(context=ros_context)
    probe = Probe(ros_context, '/tirefriction/wheel_speeds')
    executor = SingleThreadedExecutor(context=ros_context)
    for node in (slip, classifier, probe.node):
        executor.add_node(node)
    try:
        assert spin_until(executor, lambda: (
            probe.wheels.get_subscription_count() >= 1
            and probe.imu.get_subscription_count() >= 1
            and slip.curve_pub.get_subscription_count() >= 1
            and classifier.road_pub.get_subscription_count() >= 1
        )), 'discovery timed out'
        expected: list[EventEstimate] = []
        for rec in recordings():
            n = rec.wheel_stamps_ns.size
            base, imu_base = slip.wheel_rate.total, slip.imu.received
            for start in range(0, n, BURST):
                stop = min(start + BURST, n)
                # the IMU samples of a burst first, so each wheel sample finds its own
                for i in range(start, stop):
                    probe.imu.publish(imu_message(rec, i))
                assert spin_until(executor, lambda t=imu_base + stop: (
                    slip.imu.received >= t)), 'IMU lost'
                for i in range(start, stop):
                    probe.wheels.publish(wheel_message(rec, i))
                assert spin_until(executor, lambda t=base + stop: (
                    slip.wheel_rate.total >= t)), 'wheel speeds lost'
            assert spin_until(executor, lambda: (
                classifier.sample_rate.total == slip.point_rate.total)), 'points lost'
            # the end of a bag: flush live events, start afresh for the next one
            classifier.finish()
            slip.reset()
            events, _ = estimate_recording(rec, config)
            expected.extend(events)
        assert len(expected) == 4
        assert spin_until(executor, lambda: (
            len(probe.estimates) >= 4 and len(probe.on_diagnostics) >= 4))
        assert_same_decisions(probe.estimates, expected)
        assert probe.on_diagnostics == probe.estimates, 'the same status on /diagnostics'
        assert {e['surface'] for e in probe.estimates} >= {'dry', 'lubricated'}
    finally:
        executor.shutdown()
        for node in (probe.node, classifier, slip):
            node.destroy_node()


def test_composed_pipeline_decides_as_offline(ros_context: Context) -> None:
    nodes = make_nodes(context=ros_context)
    wheel, slip, classifier = nodes
    assert isinstance(wheel, WheelSpeedNode)
    assert isinstance(slip, SlipEstimatorNode)
    assert isinstance(classifier, MuMaxClassifierNode)
    probe = Probe(ros_context, '/vehicle/wheel_speeds')
    # the executor the pipeline ships with
    executor = EventsExecutor(context=ros_context)
    for node in (*nodes, probe.node):
        executor.add_node(node)
    try:
        # one hop: the stages hand samples to each other directly
        assert slip.wheel_sub is None and classifier.curve_sub is None
        assert spin_until(executor, lambda: (
            probe.wheels.get_subscription_count() >= 1
            and classifier.road_pub.get_subscription_count() >= 1
        )), 'discovery timed out'
        expected: list[EventEstimate] = []
        published = 0
        for rec in (recordings()[0], recordings()[3]):
            for i in range(rec.wheel_stamps_ns.size):
                probe.wheels.publish(wheel_message(rec, i))
                published += 1
                # paced: the best-effort input sees one message at a time
                assert spin_until(executor, lambda p=published: slip.wheel_rate.total >= p), (
                    f'message {published} lost: {wheel.received.total} reached the '
                    f'wheel-speed node, {slip.wheel_rate.total} the slip estimator'
                )
            assert spin_until(executor, lambda: (
                classifier.sample_rate.total == slip.point_rate.total)), 'points lost'
            classifier.finish()
            slip.reset()
            events, _ = estimate_recording(rec, EstimatorConfig())
            expected.extend(events)
        assert wheel.received.total == wheel.validator.accepted == published
        assert slip.wheel_rate.total == published
        assert spin_until(executor, lambda: len(probe.estimates) >= len(expected))
        assert_same_decisions(probe.estimates, expected)
        assert [e['surface'] for e in probe.estimates] == ['dry', 'lubricated']
    finally:
        executor.shutdown()
        for node in (probe.node, *reversed(nodes)):
            node.destroy_node()


PIPELINE = [sys.executable, '-m', 'tirefriction_ros.nodes.pipeline']


def test_pipeline_executable_stops_cleanly_on_ctrl_c(ros_context: Context) -> None:
    probe = Node('executable_probe', context=ros_context)
    proc = subprocess.Popen(PIPELINE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        names = {'wheel_speed_node', 'slip_estimator_node', 'mu_max_classifier_node'}
        deadline = time.monotonic() + 15.0
        while not names <= set(probe.get_node_names()) or (
                probe.count_subscribers('/vehicle/wheel_speeds') < 1):
            assert time.monotonic() < deadline, 'the pipeline did not come up'
            assert proc.poll() is None, proc.stderr.read() if proc.stderr else ''
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=10.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        probe.destroy_node()
    assert proc.returncode == 0, err
    assert 'Traceback' not in err, err


def test_pipeline_executable_refuses_bad_parameters() -> None:
    proc = subprocess.run(
        [*PIPELINE, '--ros-args', '-p', 'classifier.k_threshold:=[1.0, 2.0]'],
        capture_output=True, text=True, timeout=30.0, check=False,
    )
    assert proc.returncode == 1, proc.stderr
    assert 'tirefriction: error: classifier.k_threshold' in proc.stderr
    assert 'Traceback' not in proc.stderr, proc.stderr
