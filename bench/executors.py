"""Executor benchmark: end-to-end throughput of the composed pipeline on each rclpy executor.

What it measures. A separate process (the vehicle) publishes N wheel-speed
messages, two seeded simulated brakings tiled to length, on the best-effort
``/vehicle/wheel_speeds`` at ``--rate-hz`` (default 2000 Hz, twenty times a
vehicle's 100 Hz; 0 publishes as fast as it can, which mostly measures the
input queue depth). This process runs WheelSpeedNode -> SlipEstimatorNode ->
MuMaxClassifierNode on one executor, handing samples on by direct calls as
``tirefriction_pipeline`` does, once
per executor type: SingleThreadedExecutor, MultiThreadedExecutor and
EventsExecutor, side by side in one run. The first two spin with
``spin_until_future_complete``; the EventsExecutor spins as
`tirefriction_ros.nodes.common.spin` does, ``spin_once`` in a loop, because
its ``spin()`` in the Jazzy wheels holds Python (no signals, a busy core).
For each it reports

- msg/s: slip-curve points delivered to the classifier, end to end, per
  second from the first publish to the last delivery (it cannot exceed the
  offered rate times points per message, about 0.94);
- lost: points the offline observer makes from the same stream minus the
  delivered ones (a dropped input message costs its point; ten or more in a
  row also restart the filters);
- CPU us/msg: CPU time of this process per delivered point;
- ratio: msg/s relative to the SingleThreadedExecutor.

Each executor runs ``--repeat`` times; the table shows the medians. The
result backs the choice in `tirefriction_ros.nodes.common.make_executor`.

    python bench/executors.py [-n 3000] [--repeat 3] [--rate-hz 2000] [--json OUT|-]
        [--executors NAME...] [--depths N...]

``--depths 50 500`` compares history depths of the best-effort input side by
side (the choice of `tirefriction_ros.nodes.common.SENSOR_QOS`).
"""

from __future__ import annotations

import os

# an isolated DDS domain on localhost, set before rclpy loads
os.environ.setdefault('ROS_DOMAIN_ID', str(101 + os.getpid() % 100))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')

import argparse
import dataclasses
import json
import multiprocessing
import statistics
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import rclpy
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.logging import LoggingSeverity
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.task import Future
from sensor_msgs.msg import JointState

from tirefriction_ros.core.observer import SlipCurveObserver, WheelSample
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.nodes.common import SENSOR_QOS, ns_to_stamp
from tirefriction_ros.nodes.mu_max_classifier_node import MuMaxClassifierNode
from tirefriction_ros.nodes.slip_estimator_node import SlipEstimatorNode
from tirefriction_ros.nodes.wheel_speed_node import WheelSpeedNode
from tirefriction_ros.sim.scenario import load_campaign, simulate_event

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from numpy.typing import NDArray
    from rclpy.context import Context
    from rclpy.executors import Executor

    from tirefriction_ros.core.observer import SlipCurvePoint

CAMPAIGN = Path(__file__).resolve().parents[1] / 'config' / 'campaign_paper.yaml'
EXECUTORS: dict[str, Callable[[Context], Executor]] = {
    'SingleThreadedExecutor': lambda c: SingleThreadedExecutor(context=c),
    'MultiThreadedExecutor': lambda c: MultiThreadedExecutor(context=c),
    'EventsExecutor': lambda c: EventsExecutor(context=c),
}
TILE_GAP_NS = 500_000_000


def make_stream(n: int) -> tuple[tuple[str, ...], NDArray[np.int64], NDArray[np.float64]]:
    """N wheel samples: two simulated brakings (seeded) repeated 0.5 s apart."""
    campaign = load_campaign(CAMPAIGN)
    dry, soapy = campaign.surfaces
    campaign = dataclasses.replace(campaign, surfaces=(
        dataclasses.replace(dry, count=1), dataclasses.replace(soapy, count=1)))
    tiles = [simulate_event(campaign, spec).recording for spec in campaign.events()]
    stamps: list[NDArray[np.int64]] = []
    omega: list[NDArray[np.float64]] = []
    end = 0
    while sum(s.size for s in stamps) < n:
        rec = tiles[len(stamps) % len(tiles)]
        shifted = rec.wheel_stamps_ns - rec.wheel_stamps_ns[0] + end + TILE_GAP_NS
        stamps.append(shifted)
        omega.append(rec.omega_radps)
        end = int(shifted[-1])
    return tiles[0].wheel_names, np.concatenate(stamps)[:n], np.concatenate(omega)[:n]


def expected_points(stamps: NDArray[np.int64], omega: NDArray[np.float64]) -> int:
    """Points the offline observer makes from the whole stream."""
    observer = SlipCurveObserver(EstimatorConfig())
    samples = (WheelSample(int(t), w) for t, w in zip(stamps, omega, strict=True))
    return sum(observer.push(sample) is not None for sample in samples)


def vehicle(
    names: tuple[str, ...], stamps: NDArray[np.int64], omega: NDArray[np.float64],
    rate_hz: float, go: Any, done: Any,
) -> None:
    """The source process: publish the stream when told to, then wait to be released."""
    rclpy.init()
    node = rclpy.create_node('bench_vehicle')
    pub = node.create_publisher(JointState, '/vehicle/wheel_speeds', SENSOR_QOS)
    messages = []
    for t, w in zip(stamps, omega, strict=True):
        msg = JointState(name=list(names), velocity=w.tolist())
        ns_to_stamp(int(t), msg.header.stamp)
        messages.append(msg)
    go.wait()
    start = time.perf_counter()
    for i, msg in enumerate(messages):
        if rate_hz > 0:
            delay = start + i / rate_hz - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        pub.publish(msg)
    done.wait()
    node.destroy_node()
    rclpy.try_shutdown()


class TimedClassifier(MuMaxClassifierNode):
    """The classifier node, noting the wall time of its last slip-curve sample."""

    last_s = 0.0

    def on_point(self, point: SlipCurvePoint, names: Sequence[str]) -> None:
        super().on_point(point, names)
        self.last_s = time.perf_counter()


class Monitor:
    """Ends the run from inside the executor: all points arrived, or none for ``quiet_s``."""

    def __init__(self, node: Node, classifier: TimedClassifier, expected: int,
                 quiet_s: float = 2.0) -> None:
        self.classifier, self.expected, self.quiet_s = classifier, expected, quiet_s
        self.future = Future()
        self.last, self.since = -1, time.monotonic()
        self.timer = node.create_timer(0.05, self.check)

    def check(self) -> None:
        total, now = self.classifier.sample_rate.total, time.monotonic()
        if total != self.last:
            self.last, self.since = total, now
        if not self.future.done() and (
                total >= self.expected or now - self.since > self.quiet_s):
            self.future.set_result(total)


def run_once(
    kind: str, stream: tuple[tuple[str, ...], NDArray[np.int64], NDArray[np.float64]],
    expected: int, rate_hz: float,
) -> dict[str, Any]:
    """Push the stream through the pipeline on one executor; return its counts and rate."""
    spawn = multiprocessing.get_context('spawn')
    go, done = spawn.Event(), spawn.Event()
    source = spawn.Process(target=vehicle, args=(*stream, rate_hz, go, done))
    source.start()
    context = rclpy.context.Context()
    rclpy.init(context=context)
    # wired as tirefriction_ros.nodes.pipeline.make_nodes wires them: direct hand-off
    wheel = WheelSpeedNode(context=context)
    slip = SlipEstimatorNode(upstream=False, context=context)
    classifier = TimedClassifier(upstream=False, context=context)
    wheel.connect(slip.on_validated)
    slip.connect(classifier.on_point)
    classifier.get_logger().set_level(LoggingSeverity.WARN)
    monitor_node = Node('bench_monitor', context=context)
    monitor = Monitor(monitor_node, classifier, expected)
    nodes = [wheel, slip, classifier, monitor_node]
    executor = EXECUTORS[kind](context)
    for node in nodes:
        executor.add_node(node)
    try:
        deadline = time.monotonic() + 20.0
        while wheel.subscription.get_publisher_count() < 1:
            if time.monotonic() > deadline:
                msg = 'discovery timed out'
                raise RuntimeError(msg)
            time.sleep(0.01)
        time.sleep(0.5)  # let both directions of discovery settle
        start, cpu = time.perf_counter(), time.process_time()
        go.set()
        # the monitor's timer completes the future
        if kind == 'EventsExecutor':
            # as the pipeline spins it (common.spin): its spin() blocks Python in these wheels
            while not monitor.future.done() and context.ok():
                executor.spin_once(timeout_sec=0.1)
        else:
            executor.spin_until_future_complete(monitor.future, timeout_sec=120.0)
        delivered = classifier.sample_rate.total
        cpu_s = time.process_time() - cpu
        elapsed = max(classifier.last_s - start, 1e-9)
        return {
            'published': int(stream[1].size),
            'accepted_by_wheel_speed_node': wheel.validator.accepted,
            'points_published': slip.point_rate.total,
            'delivered': delivered,
            'expected': expected,
            'lost': expected - delivered,
            'elapsed_s': elapsed,
            'msg_per_s': delivered / elapsed,
            'cpu_us_per_msg': 1e6 * cpu_s / max(delivered, 1),
        }
    finally:
        done.set()
        executor.shutdown()
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        source.join(timeout=10.0)


def sensor_qos(depth: int) -> QoSProfile:
    """The wheel-speed node's input QoS with another history depth."""
    return QoSProfile(depth=depth, history=SENSOR_QOS.history,
                      reliability=SENSOR_QOS.reliability, durability=SENSOR_QOS.durability)


def run(n: int, repeat: int, rate_hz: float, kinds: list[str] | None = None,
        depths: list[int] | None = None) -> dict[str, Any]:
    """Benchmark every executor (and input depth); return the document behind the table."""
    from tirefriction_ros.nodes import wheel_speed_node

    stream = make_stream(n)
    expected = expected_points(stream[1], stream[2])
    results: dict[str, Any] = {}
    shipped = wheel_speed_node.SENSOR_QOS
    for depth in depths or [shipped.depth]:
        # the wheel-speed node reads the module's profile when it subscribes
        wheel_speed_node.SENSOR_QOS = sensor_qos(depth)
        try:
            for kind in kinds or list(EXECUTORS):
                runs = [run_once(kind, stream, expected, rate_hz) for _ in range(repeat)]
                label = kind if depths is None else f'{kind}, depth {depth}'
                results[label] = {
                    'msg_per_s': statistics.median(r['msg_per_s'] for r in runs),
                    'lost': statistics.median(r['lost'] for r in runs),
                    'cpu_us_per_msg': statistics.median(r['cpu_us_per_msg'] for r in runs),
                    'input_depth': depth,
                    'runs': runs,
                }
        finally:
            wheel_speed_node.SENSOR_QOS = shipped
    base = next(iter(results.values()))['msg_per_s']
    for result in results.values():
        result['ratio'] = result['msg_per_s'] / base
    return {
        'messages': n, 'expected_points': expected, 'repeat': repeat, 'rate_hz': rate_hz,
        'cpus': os.cpu_count(), 'rmw': os.environ['RMW_IMPLEMENTATION'], 'executors': results,
    }


def format_table(doc: dict[str, Any]) -> str:
    """The side-by-side table."""
    rate = 'flat out' if doc['rate_hz'] <= 0 else f"{doc['rate_hz']:g} Hz"
    lines = [
        f"{doc['messages']} wheel-speed messages ({rate}), {doc['expected_points']} points "
        f"expected, median of {doc['repeat']}, {doc['cpus']} CPUs, {doc['rmw']}",
        f"{'executor':<34}{'msg/s':>8}{'lost':>7}{'CPU us/msg':>12}{'ratio':>7}",
    ]
    for kind, r in doc['executors'].items():
        lines.append(f"{kind:<34}{r['msg_per_s']:>8.0f}{r['lost']:>7.0f}"
                     f"{r['cpu_us_per_msg']:>12.0f}{r['ratio']:>7.2f}")
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('-n', '--messages', type=int, default=3000, help='messages to push')
    parser.add_argument('--repeat', type=int, default=3, help='runs per executor')
    parser.add_argument('--rate-hz', type=float, default=2000.0,
                        help='publish rate, Hz; 0 publishes as fast as possible')
    parser.add_argument('--json', metavar='OUT', help="write the results as JSON ('-': stdout)")
    parser.add_argument('--executors', nargs='+', choices=list(EXECUTORS), metavar='NAME',
                        help='executors to run (default: all)')
    parser.add_argument('--depths', nargs='+', type=int, metavar='N',
                        help='input history depths to compare (default: the shipped one)')
    args = parser.parse_args(argv)
    if args.messages < 100 or args.repeat < 1:
        parser.error('need --messages >= 100 and --repeat >= 1')
    doc = run(args.messages, args.repeat, args.rate_hz, args.executors, args.depths)
    print(format_table(doc))
    if args.json == '-':
        json.dump(doc, sys.stdout, indent=2)
        print()
    elif args.json:
        Path(args.json).write_text(json.dumps(doc, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
