"""bag_recorder_node as its own process: a signal mid-stream loses no recorded message."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from ros_fixtures import spin_until
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from tirefriction_ros.bagio import make_typestore
from tirefriction_ros.nodes.common import LATCHED_QOS, ns_to_stamp

if TYPE_CHECKING:

    from rclpy.context import Context

RECORDER = Path(sys.executable).with_name('bag_recorder_node')
WHEELS = '/vehicle/wheel_speeds'
TRUTH = '/vehicle/truth/mu_max'
T0 = 1_700_000_000_000_000_000
PERIOD_S = 0.01
#: Messages sent in the last this many seconds before the signal may be missing.
GRACE_S = 0.1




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


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_closes_bag_with_every_message(
    ros_context: Context, tmp_path: Path, signum: signal.Signals
) -> None:
    bag = tmp_path / 'recording'
    log = (tmp_path / 'recorder.log').open('w')
    process = subprocess.Popen(
        [str(RECORDER), '--ros-args', '-p', f'output:={bag}',
         '-p', f"topics:=['{WHEELS}', '{TRUTH}']"],
        stdout=log, stderr=subprocess.STDOUT,
    )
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
        if process.poll() is None:
            process.kill()
        log.close()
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


def test_sigkill_loses_at_most_the_last_flush_period(ros_context: Context, tmp_path: Path) -> None:
    """A recorder killed outright: after `tirefriction reindex`, both readers hold every
    message published more than 1 s before the kill (the flush period is 0.5 s)."""
    bag = tmp_path / 'recording'
    log = (tmp_path / 'recorder.log').open('w')
    process = subprocess.Popen(
        [str(RECORDER), '--ros-args', '-p', f'output:={bag}', '-p', f"topics:=['{WHEELS}']"],
        stdout=log, stderr=subprocess.STDOUT,
    )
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
        if process.poll() is None:
            process.kill()
        log.close()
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
