"""`tirefriction replay` as a process, into a subscriber in this process."""

from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosbags.rosbag2 import StoragePlugin, Writer
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64

from tirefriction_ros.bagio import load_wheel_mappings, make_typestore, write_recording
from tirefriction_ros.bagio.writer import seal_chunks
from tirefriction_ros.nodes.common import LATCHED_QOS, stamp_to_ns
from tirefriction_ros.sim.scenario import campaign_from_dict, simulate_event

if TYPE_CHECKING:
    from collections.abc import Iterator

    from rclpy.context import Context

    from tirefriction_ros.core.recording import VehicleRecording

TIREFRICTION = Path(sys.executable).with_name('tirefriction')
WHEELS = '/vehicle/wheel_speeds'
RATE = 5.0
SPEED = 'dbw_ford_msgs/msg/WheelSpeedReport'


@pytest.fixture(scope='module')
def simulated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, VehicleRecording]:
    campaign = campaign_from_dict({
        'name': 'replay', 'seed': 21, 'coast_s': 0.2, 'ramp_s': [0.6, 0.6],
        'surfaces': [{'name': 'dry', 'count': 1, 'mu_max': 1.0, 'stiffness': 30.0}],
    })
    event = simulate_event(campaign, campaign.events()[0])
    path = tmp_path_factory.mktemp('replay') / 'event'
    write_recording(path, event.recording)
    return path, event.recording


class Listener:
    """Subscribers on the replayed topics, spun while the replay process runs."""

    def __init__(self, context: Context) -> None:
        self.node = Node('replay_listener', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.wheels: list[tuple[float, JointState]] = []
        self.truth: list[float] = []
        self.clock: list[int] = []
        self.imu: list[Imu] = []
        deep = QoSProfile(depth=5000)
        self.node.create_subscription(Imu, '/vehicle/imu', self.imu.append, deep)
        self.node.create_subscription(
            JointState, WHEELS, lambda m: self.wheels.append((time.monotonic(), m)), deep
        )
        self.node.create_subscription(
            Float64, '/vehicle/truth/mu_max', lambda m: self.truth.append(m.data), LATCHED_QOS
        )
        self.node.create_subscription(
            Clock, '/clock', lambda m: self.clock.append(stamp_to_ns(m.clock)), deep
        )

    def replay(self, *args: str) -> subprocess.CompletedProcess[str]:
        process = subprocess.Popen(
            [str(TIREFRICTION), 'replay', *args, '--quiet'],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        deadline = time.monotonic() + 60.0
        while process.poll() is None and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.005)
        if process.poll() is None:
            process.kill()
        stdout, stderr = process.communicate()
        # what is still in flight
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)
        return subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr)

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.node.destroy_node()


@pytest.fixture
def listener(ros_context: Context) -> Iterator[Listener]:
    listener = Listener(ros_context)
    try:
        yield listener
    finally:
        listener.close()


def test_replays_every_wheel_speed_in_order_with_timing(
    listener: Listener, simulated: tuple[Path, VehicleRecording]
) -> None:
    bag, rec = simulated
    result = listener.replay(str(bag), '--rate', str(RATE), '--clock')
    assert result.returncode == 0, result.stderr
    stamps = np.array([stamp_to_ns(m.header.stamp) for _, m in listener.wheels])
    np.testing.assert_array_equal(stamps, rec.wheel_stamps_ns)
    np.testing.assert_allclose(np.array([m.velocity for _, m in listener.wheels]),
                               rec.omega_radps, rtol=0, atol=0)
    assert listener.wheels[0][1].name == list(rec.wheel_names)
    assert listener.truth and listener.truth[-1] == rec.truth_mu_max
    # /clock follows the log times: rising, from the first message to the last
    assert listener.clock == sorted(listener.clock)
    assert listener.clock[-1] == rec.wheel_stamps_ns[-1]
    # the pacing itself is reported, not asserted: wall-clock figures vary with machine load
    assert re.search(r'mean lateness ([0-9.]+) ms', result.stdout), result.stdout


def write_speed_report_bag(path: Path, omega: np.ndarray, t0_ns: int) -> None:
    store = make_typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection('/vehicle/dbw/wheel_speed_report', SPEED,
                                           typestore=store)
        for i, row in enumerate(omega):
            stamp_ns = t0_ns + i * 20_000_000
            sec, nanosec = divmod(stamp_ns, 1_000_000_000)
            message = store.types[SPEED](
                header=store.types['std_msgs/msg/Header'](
                    stamp=store.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
                    frame_id='base_link',
                ),
                front_left=row[0], front_right=row[1], rear_left=row[2], rear_right=row[3],
            )
            writer.write(connection, stamp_ns, store.serialize_cdr(message, SPEED))
    seal_chunks(path / f'{path.name}.mcap')


@pytest.mark.parametrize('lone_mcap', [False, True], ids=['rosbag2', 'mcap'])
def test_foreign_wheel_type_replays_as_joint_state(
    listener: Listener, tmp_path: Path, lone_mcap: bool
) -> None:
    rng = np.random.default_rng(9)
    omega = rng.normal(50.0, 2.0, (40, 4)).astype(np.float32)
    t0_ns = 1_700_000_000_000_000_000
    write_speed_report_bag(tmp_path / 'dbw', omega, t0_ns)
    bag = tmp_path / 'dbw' / 'dbw.mcap' if lone_mcap else tmp_path / 'dbw'
    result = listener.replay(str(bag), '--rate', '10')
    assert result.returncode == 0, result.stderr
    messages = [m for _, m in listener.wheels]
    assert [m.name for m in messages] == [['wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr']] * 40
    assert [stamp_to_ns(m.header.stamp) for m in messages] == \
        [t0_ns + i * 20_000_000 for i in range(40)]
    np.testing.assert_allclose(np.array([m.velocity for m in messages]), omega, rtol=0, atol=0)


def test_dataspeed_log_replays_on_the_canonical_topics(
    listener: Listener, simulated: tuple[Path, VehicleRecording], tmp_path: Path
) -> None:
    """Wheel reports and IMU found by type are published as /vehicle/wheel_speeds and /imu."""
    _, rec = simulated
    bag = tmp_path / 'dbw'
    write_recording(bag, rec, wheel_topic='/vehicle/wheel_speed_report',
                    wheel_mapping=load_wheel_mappings()[SPEED], imu_topic='/vehicle/imu/data_raw')
    result = listener.replay(str(bag), '--rate', str(RATE))
    assert result.returncode == 0, result.stderr
    messages = [m for _, m in listener.wheels]
    assert [stamp_to_ns(m.header.stamp) for m in messages] == rec.wheel_stamps_ns.tolist()
    np.testing.assert_array_equal(np.array([m.velocity for m in messages]),
                                  rec.omega_radps.astype(np.float32))
    assert [stamp_to_ns(m.header.stamp) for m in listener.imu] == rec.imu_stamps_ns.tolist()
    np.testing.assert_array_equal([m.linear_acceleration.x for m in listener.imu],
                                  rec.imu_accel_mps2)


def test_missing_bag_is_one_line_error(listener: Listener, tmp_path: Path) -> None:
    result = listener.replay(str(tmp_path / 'nothing'))
    assert result.returncode == 1
    assert result.stderr.count('\n') == 1, result.stderr
    assert result.stderr.startswith('tirefriction: error: bag') and 'does not exist' in \
        result.stderr


def test_corrupt_bag_is_one_line_error(
    listener: Listener, simulated: tuple[Path, VehicleRecording], tmp_path: Path
) -> None:
    bag, _ = simulated
    broken = tmp_path / 'broken.mcap'
    data = (bag / f'{bag.name}.mcap').read_bytes()
    broken.write_bytes(data[: len(data) // 2])
    result = listener.replay(str(broken))
    assert result.returncode == 1
    assert result.stderr.count('\n') == 1 and 'corrupt or truncated' in result.stderr, \
        result.stderr
