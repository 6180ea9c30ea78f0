"""The estimator as separate processes, fed by `tirefriction replay`, as on a vehicle computer.

The three node executables start as their own processes; a bag holding two
brakings is replayed into them; the decisions must arrive on the output
topics and on /diagnostics, and agree with `tirefriction evaluate` on the bag.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from std_msgs.msg import String
from test_pipeline_equivalence import assert_same_decisions, recordings, spin_until

from tirefriction_ros.bagio import write_recording
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.core.recording import VehicleRecording
from tirefriction_ros.interfaces import ROAD_ESTIMATE_STATUS
from tirefriction_ros.nodes.common import LATCHED_QOS
from tirefriction_ros.tools.evaluate import evaluate_bags

if TYPE_CHECKING:
    from collections.abc import Iterator

    from rclpy.context import Context

BIN = Path(sys.executable).parent
NODES = ('wheel_speed_node', 'slip_estimator_node', 'mu_max_classifier_node')


def two_brakings(path: Path) -> Path:
    """One bag with a dry and then a soapy braking, 2 s apart."""
    first, last = recordings()[0], recordings()[3]
    shift = first.wheel_stamps_ns[-1] + 2_000_000_000 - last.wheel_stamps_ns[0]
    joined = VehicleRecording(
        wheel_names=first.wheel_names,
        wheel_stamps_ns=np.concatenate([first.wheel_stamps_ns, last.wheel_stamps_ns + shift]),
        omega_radps=np.concatenate([first.omega_radps, last.omega_radps]),
    )
    write_recording(path, joined)
    return path


@pytest.fixture
def node_processes() -> Iterator[list[subprocess.Popen[str]]]:
    procs = [subprocess.Popen([str(BIN / name)], stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True) for name in NODES]
    try:
        yield procs
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()


def test_replay_into_separate_processes(ros_context: Context, tmp_path: Path,
                                        node_processes: list[subprocess.Popen[str]]) -> None:
    from rclpy.executors import SingleThreadedExecutor

    bag = two_brakings(tmp_path / 'two_brakings')
    probe = Node('multiprocess_probe', context=ros_context)
    estimates: list[dict[str, str]] = []
    diagnostics: list[dict[str, str]] = []
    health: set[str] = set()
    surfaces: list[str] = []
    mu_max: list[Vector3Stamped] = []

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == ROAD_ESTIMATE_STATUS:
                diagnostics.append({kv.key: kv.value for kv in status.values})
            else:
                health.add(status.name)

    probe.create_subscription(DiagnosticArray, '/tirefriction/road_estimate', lambda m:
                              estimates.extend({kv.key: kv.value for kv in s.values}
                                               for s in m.status), LATCHED_QOS)
    probe.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 50)
    probe.create_subscription(String, '/tirefriction/surface', lambda m: surfaces.append(m.data),
                              LATCHED_QOS)
    probe.create_subscription(Vector3Stamped, '/tirefriction/mu_max', mu_max.append,
                              LATCHED_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(probe)
    try:
        assert spin_until(executor, lambda: (
            set(NODES) <= set(probe.get_node_names())
            and probe.count_subscribers('/vehicle/wheel_speeds') >= 1
            and probe.count_publishers('/tirefriction/road_estimate') >= 1
        ), timeout_s=30.0), 'the node processes did not come up'
        replay = subprocess.Popen([str(BIN / 'tirefriction'), 'replay', str(bag), '--rate', '4',
                                   '--quiet'], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  text=True)
        deadline = time.monotonic() + 60.0
        while replay.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert replay.returncode == 0, replay.stderr.read() if replay.stderr else ''
        assert spin_until(executor, lambda: len(estimates) >= 2 and len(diagnostics) >= 2
                          and len(surfaces) >= 2, timeout_s=15.0), (estimates, diagnostics)
        # every node reports its health on /diagnostics
        assert {f'{n}: health' for n in NODES} <= health or spin_until(
            executor, lambda: {f'{n}: health' for n in NODES} <= health, timeout_s=5.0)
    finally:
        executor.shutdown()
        probe.destroy_node()
    for proc in node_processes:
        assert proc.poll() is None, f'a node died:\n{proc.stdout.read() if proc.stdout else ""}'
    (offline,) = evaluate_bags([bag], EstimatorConfig(), quiet=True)
    assert_same_decisions(estimates, offline.estimates)
    assert diagnostics == estimates
    assert surfaces == ['dry', 'lubricated']
    assert [round(m.vector.x, 6) for m in mu_max] == [
        e.decision.mu_max for e in offline.estimates]
