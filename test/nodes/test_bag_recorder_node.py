"""bag_recorder_node as its own process: a signal mid-stream or a stall loses no message."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import IO, TYPE_CHECKING

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_fixtures import spin_until
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from tirefriction_ros.bagio import make_typestore
from tirefriction_ros.nodes.bag_recorder_node import QUEUE_DEPTH, BagRecorderNode
from tirefriction_ros.nodes.common import EVENT_QOS, LATCHED_QOS, ns_to_stamp
from tirefriction_ros.nodes.mu_max_classifier_node import MuMaxClassifierNode

if TYPE_CHECKING:
    from collections.abc import Sequence

    from rclpy.context import Context

RECORDER = Path(sys.executable).with_name('bag_recorder_node')
WHEELS = '/vehicle/wheel_speeds'
TRUTH = '/vehicle/truth/mu_max'
DECISIONS = '/tirefriction/road_estimate'
T0 = 1_700_000_000_000_000_000
PERIOD_S = 0.01
#: Messages sent in the last this many seconds before the signal may be missing.
GRACE_S = 0.1




def start_recorder(tmp_path: Path, topics: Sequence[str]
                   ) -> tuple[Path, IO[str], subprocess.Popen[bytes]]:
    """The recorder as its own process, recording ``topics``: its bag, log and process."""
    bag = tmp_path / 'recording'
    log = (tmp_path / 'recorder.log').open('w')
    process = subprocess.Popen(
        [str(RECORDER), '--ros-args', '-p', f'output:={bag}',
         '-p', f"topics:=[{', '.join(repr(t) for t in topics)}]"],
        stdout=log, stderr=subprocess.STDOUT,
    )
    return bag, log, process


def interrupt(process: subprocess.Popen[bytes], log: Path) -> None:
    """SIGINT ``process``; it must exit with status 0 (``log`` says why not)."""
    process.send_signal(signal.SIGINT)
    assert process.wait(timeout=60) == 0, log.read_text()


def end(process: subprocess.Popen[bytes], log: IO[str]) -> None:
    """Kill ``process`` if it still runs, stopped or not, then close its log."""
    if process.poll() is None:
        process.send_signal(signal.SIGCONT)
        process.kill()
        process.wait()
    log.close()


def stop(process: subprocess.Popen[bytes]) -> None:
    """SIGSTOP ``process`` and wait until it is stopped: no thread of it runs from here on."""
    process.send_signal(signal.SIGSTOP)
    stat = Path(f'/proc/{process.pid}/stat')
    deadline = time.monotonic() + 10.0
    # the state follows the parenthesised command name
    while stat.read_text().rpartition(')')[2].split()[0] != 'T':
        assert time.monotonic() < deadline, 'the recorder did not stop'
        time.sleep(0.001)


def bag_stamps(bag: Path) -> tuple[dict[str, list[int]], dict[str, int]]:
    """Header stamps of the wheel speeds, by reader, and message counts per topic."""
    stamps: dict[str, list[int]] = {}
    with AnyReader([bag], default_typestore=make_typestore()) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        stamps['rosbags'] = [
            reader.deserialize(raw, c.msgtype).header.stamp.nanosec
            for c, _, raw in reader.messages() if c.topic == WHEELS
        ]
    with (bag / f'{bag.name}.mcap').open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        stamps['mcap'] = [
            m.header.stamp.nanosec
            for _, channel, _, m in reader.iter_decoded_messages(topics=[WHEELS])
        ]
    return stamps, counts


def decision(i: int) -> DiagnosticArray:
    """A stand-in road estimate, numbered ``i``."""
    return DiagnosticArray(status=[DiagnosticStatus(name='tirefriction: road estimate',
                                                    message=str(i))])


def bag_decisions(bag: Path) -> list[str]:
    """The numbers of the stand-in road estimates in ``bag``, in recorded order."""
    with AnyReader([bag], default_typestore=make_typestore()) as reader:
        return [reader.deserialize(raw, c.msgtype).status[0].message
                for c, _, raw in reader.messages() if c.topic == DECISIONS]


def test_drain_writes_the_messages_waiting_at_the_stop(ros_context: Context,
                                                       tmp_path: Path) -> None:
    """What the executor had not served yet when the node stopped still reaches the bag."""
    bag = tmp_path / 'recording'
    probe = Node('recorder_probe', context=ros_context)
    reliable = QoSProfile(depth=QUEUE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
    wheels = probe.create_publisher(JointState, WHEELS, reliable)
    decisions = probe.create_publisher(DiagnosticArray, DECISIONS, EVENT_QOS)
    recorder = BagRecorderNode(context=ros_context, parameter_overrides=[
        Parameter('output', value=str(bag)), Parameter('topics', value=[WHEELS, DECISIONS])])
    try:
        deadline = time.monotonic() + 10.0
        while len(recorder.stats) < 2 and time.monotonic() < deadline:
            recorder.discover()  # the recorder is never spun: nothing is served
            time.sleep(0.05)
        assert spin_until(SingleThreadedExecutor(context=ros_context), lambda: (
            wheels.get_subscription_count() == decisions.get_subscription_count() == 1))
        n = 300
        for i in range(n):
            msg = JointState(name=['wheel_fl'], velocity=[float(i)])
            ns_to_stamp(T0 + i * 1_000_000, msg.header.stamp)
            wheels.publish(msg)
            if i % 100 == 99:
                decisions.publish(decision(i // 100))
        for publisher in (wheels, decisions):
            assert publisher.wait_for_all_acked(Duration(seconds=10))
        assert recorder.drain() == n + 3
        assert recorder.drain() == 0
    finally:
        recorder.destroy_node()
        probe.destroy_node()
    stamps, counts = bag_stamps(bag)
    assert stamps['rosbags'] == [T0 % 1_000_000_000 + i * 1_000_000 for i in range(n)]
    assert bag_decisions(bag) == ['0', '1', '2']
    assert counts == {WHEELS: n, DECISIONS: 3}


def test_a_recorder_that_stalls_loses_no_decision(ros_context: Context, tmp_path: Path) -> None:
    """Stopped while a flood and the decisions are sent, then stopped for good at once.

    The flood overflows what the stalled reader's transport holds, so samples
    are dropped and sent again; a decision is sent again only if the
    publisher still has it (`EVENT_QOS`), and the backlog the executor has not
    served at the signal is written before the bag is closed.
    """
    bag, log, process = start_recorder(tmp_path, [WHEELS, DECISIONS])
    probe = Node('recorder_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(probe)
    n, every = 900, 90
    try:
        reliable = QoSProfile(depth=QUEUE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        wheels = probe.create_publisher(JointState, WHEELS, reliable)
        decisions = probe.create_publisher(DiagnosticArray, DECISIONS, EVENT_QOS)
        assert spin_until(executor, lambda: (
            wheels.get_subscription_count() == decisions.get_subscription_count() == 1), 30.0), \
            'the recorder did not subscribe'
        stop(process)
        for i in range(n):
            msg = JointState(name=['wheel_fl'], velocity=[float(i)] * 64)
            ns_to_stamp(T0 + i * 1_000_000, msg.header.stamp)
            wheels.publish(msg)
            if i % every == every - 1:
                decisions.publish(decision(i // every))
        process.send_signal(signal.SIGCONT)
        for publisher in (wheels, decisions):
            assert publisher.wait_for_all_acked(Duration(seconds=60))
        interrupt(process, tmp_path / 'recorder.log')
    finally:
        end(process, log)
        executor.remove_node(probe)
        probe.destroy_node()
    stamps, counts = bag_stamps(bag)
    assert bag_decisions(bag) == [str(i) for i in range(n // every)]
    assert stamps['rosbags'] == [T0 % 1_000_000_000 + i * 1_000_000 for i in range(n)]
    assert counts == {WHEELS: n, DECISIONS: n // every}


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_closes_bag_with_every_message(
    ros_context: Context, tmp_path: Path, signum: signal.Signals
) -> None:
    bag, log, process = start_recorder(tmp_path, [WHEELS, TRUTH])
    probe = Node('recorder_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(probe)
    try:
        wheels = probe.create_publisher(JointState, WHEELS, QoSProfile(depth=100))
        truth = probe.create_publisher(Float64, TRUTH, LATCHED_QOS)
        truth.publish(Float64(data=0.7))  # latched: recorded although sent before discovery
        assert spin_until(executor, lambda: wheels.get_subscription_count() > 0, 30.0), \
            'the recorder did not subscribe'
        sent: list[tuple[float, int]] = []  # (wall time, header stamp nanosec)
        signalled_at = None
        start = time.monotonic()
        for i in range(250):
            # a steady 100 Hz stream; the signal comes at 1.5 s, the stream goes on 1 s more
            time.sleep(max(0.0, start + i * PERIOD_S - time.monotonic()))
            msg = JointState(name=['wheel_fl'], velocity=[float(i)])
            ns_to_stamp(T0 + i * 1_000_000, msg.header.stamp)
            wheels.publish(msg)
            sent.append((time.monotonic(), msg.header.stamp.nanosec))
            if i == 150:
                process.send_signal(signum)
                signalled_at = time.monotonic()
        assert process.wait(timeout=15) == 0, (tmp_path / 'recorder.log').read_text()
    finally:
        end(process, log)
        executor.remove_node(probe)
        probe.destroy_node()
    assert signalled_at is not None
    stamps, counts = bag_stamps(bag)
    assert stamps['rosbags'] == stamps['mcap']
    recorded = stamps['rosbags']
    sent_stamps = [s for _, s in sent]
    must_have = [s for t, s in sent if t <= signalled_at - GRACE_S]
    # a gap-free prefix of what was sent, holding everything up to the signal - 100 ms ...
    assert recorded == sent_stamps[:len(recorded)]
    assert len(recorded) >= len(must_have), (len(recorded), len(must_have))
    # ... and nothing from long after it: the recorder did stop
    assert len(recorded) <= len([s for t, s in sent if t <= signalled_at + 0.5])
    assert counts[TRUTH] == 1


def test_the_classifier_stops_once_a_stalled_recorder_has_its_last_decision(
        ros_context: Context, tmp_path: Path) -> None:
    bag, log, process = start_recorder(tmp_path, [DECISIONS])
    classifier = MuMaxClassifierNode(context=ros_context, upstream=False)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(classifier)
    resumed: list[float] = []

    def resume() -> None:
        resumed.append(time.monotonic())
        process.send_signal(signal.SIGCONT)

    try:
        assert spin_until(executor, lambda: classifier.road_pub.get_subscription_count() == 1,
                          30.0), 'the recorder did not subscribe'
        classifier.road_pub.publish(decision(0))
        # acknowledged: the recorder's side of the match is complete too
        assert classifier.road_pub.wait_for_all_acked(Duration(seconds=30))
        stop(process)
        classifier.road_pub.publish(decision(1))
        threading.Timer(1.0, resume).start()
        executor.remove_node(classifier)
        classifier.destroy_node()
        destroyed_at = time.monotonic()
        assert resumed and destroyed_at > resumed[0], 'destroyed before the recorder could ack'
        interrupt(process, tmp_path / 'recorder.log')
    finally:
        end(process, log)
    assert bag_decisions(bag) == ['0', '1']


def test_sigkill_loses_at_most_the_last_flush_period(ros_context: Context, tmp_path: Path) -> None:
    """A recorder killed outright: after `tirefriction reindex`, both readers hold every
    message published more than 1 s before the kill (the flush period is 0.5 s)."""
    bag, log, process = start_recorder(tmp_path, [WHEELS])
    probe = Node('recorder_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(probe)
    sent: list[tuple[float, int]] = []  # (wall time, header stamp nanosec)
    try:
        wheels = probe.create_publisher(JointState, WHEELS, QoSProfile(depth=100))
        assert spin_until(executor, lambda: wheels.get_subscription_count() > 0, 30.0), \
            'the recorder did not subscribe'
        start = time.monotonic()
        for i in range(400):  # 4 s at 100 Hz
            time.sleep(max(0.0, start + i * PERIOD_S - time.monotonic()))
            msg = JointState(name=['wheel_fl'], velocity=[float(i)])
            ns_to_stamp(T0 + i * 1_000_000, msg.header.stamp)
            wheels.publish(msg)
            sent.append((time.monotonic(), msg.header.stamp.nanosec))
        process.kill()
        killed_at = time.monotonic()
        assert process.wait(timeout=15) == -signal.SIGKILL
    finally:
        end(process, log)
        executor.remove_node(probe)
        probe.destroy_node()
    assert not (bag / 'metadata.yaml').exists(), 'SIGKILL left the bag closed: the test is void'
    exe = Path(sys.executable).with_name('tirefriction')
    result = subprocess.run([str(exe), 'reindex', str(bag)], capture_output=True, text=True,
                            timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    stamps, _ = bag_stamps(bag)
    assert stamps['rosbags'] == stamps['mcap']
    recorded = stamps['rosbags']
    sent_stamps = [s for _, s in sent]
    must_have = [s for t, s in sent if t <= killed_at - 1.0]
    figures = (f'published {len(sent)}, recovered {len(recorded)}, lost '
               f'{len(sent) - len(recorded)}; {len(must_have)} published more than 1 s before '
               f'the kill\n{result.stdout}')
    print(figures)
    assert recorded == sent_stamps[:len(recorded)], figures
    assert len(recorded) >= len(must_have), figures
