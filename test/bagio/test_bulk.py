"""The bulk reader equals the per-message reader bit for bit, on the shipped and hostile bags."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer

from tirefriction_ros.bagio import bulk, make_typestore, read_recording, reader
from tirefriction_ros.bagio.foreign import load_wheel_mappings

if TYPE_CHECKING:
    from tirefriction_ros.core.recording import VehicleRecording

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted({p.parent for p in (ROOT / 'bags').rglob('metadata.yaml')}
                 | set((ROOT / 'bags').rglob('*.mcap')))
WHEELS = ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')


def assert_identical(got: VehicleRecording, want: VehicleRecording) -> None:
    for f in dataclasses.fields(want):
        a, b = getattr(got, f.name), getattr(want, f.name)
        if isinstance(b, np.ndarray):
            assert a.dtype == b.dtype and a.shape == b.shape, f.name
            assert a.tobytes() == b.tobytes(), f.name  # bit for bit, NaN included
        else:
            assert a == b, f.name


def both(bag: Path, names: tuple[str, ...] | None = None) -> tuple[VehicleRecording,
                                                                   VehicleRecording]:
    """The bulk reading (which must not give up) and the per-message reading of a bag."""
    mappings = load_wheel_mappings()
    fast = reader._read_bulk(bag, names, mappings, wheel_topic=None, imu_topic=None)
    slow = reader._read_per_message(bag, names, mappings, wheel_topic=None, imu_topic=None)
    return fast, slow


@pytest.mark.parametrize('bag', SHIPPED, ids=lambda p: str(p.relative_to(ROOT / 'bags')))
@pytest.mark.parametrize('names', [None, WHEELS[::-1]])
def test_shipped_bags_read_alike(bag: Path, names: tuple[str, ...] | None) -> None:
    mappings = load_wheel_mappings()
    slow = reader._read_per_message(bag, names, mappings, wheel_topic=None, imu_topic=None)
    assert_identical(read_recording(bag, names), slow)
    # a foreign report (the Dataspeed log) is decoded per message, its IMU in bulk
    assert_identical(reader._read_bulk(bag, names, mappings, wheel_topic=None,
                                       imu_topic=None), slow)


class HostileBag:
    """A rosbag2 bag written message by message, with whatever layout each message has."""

    def __init__(self, path: Path) -> None:
        self.store = make_typestore()
        self.writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections: dict[str, Any] = {}

    def _write(self, topic: str, msgtype: str, log_ns: int, message: Any, *,
               little_endian: bool = True) -> None:
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(topic, msgtype,
                                                                 typestore=self.store)
        data = self.store.serialize_cdr(message, msgtype, little_endian=little_endian)
        self.writer.write(self.connections[topic], log_ns, data)

    def header(self, stamp_ns: int, frame: str = 'base_link') -> Any:
        t = self.store.types
        sec, nanosec = divmod(stamp_ns, 10**9)
        return t['std_msgs/msg/Header'](stamp=t['builtin_interfaces/msg/Time'](
            sec=sec, nanosec=nanosec), frame_id=frame)

    def joint_state(self, topic: str, log_ns: int, stamp_ns: int, names: list[str],
                    values: list[float], field: str = 'velocity', frame: str = 'base_link',
                    little_endian: bool = True) -> None:
        arrays = {f: np.zeros(0) for f in ('position', 'velocity', 'effort')}
        arrays[field] = np.asarray(values, dtype=np.float64)
        message = self.store.types['sensor_msgs/msg/JointState'](
            header=self.header(stamp_ns, frame), name=names, **arrays)
        self._write(topic, 'sensor_msgs/msg/JointState', log_ns, message,
                    little_endian=little_endian)

    def imu(self, log_ns: int, stamp_ns: int, accel: float, frame: str = 'imu') -> None:
        t = self.store.types
        v3 = t['geometry_msgs/msg/Vector3']
        cov = np.arange(9, dtype=np.float64)
        message = t['sensor_msgs/msg/Imu'](
            header=self.header(stamp_ns, frame),
            orientation=t['geometry_msgs/msg/Quaternion'](x=0.1, y=0.2, z=0.3, w=0.9),
            orientation_covariance=cov, angular_velocity=v3(x=1.0, y=2.0, z=3.0),
            angular_velocity_covariance=cov + 1, linear_acceleration=v3(x=accel, y=-1.0, z=9.8),
            linear_acceleration_covariance=cov + 2)
        self._write('/vehicle/imu', 'sensor_msgs/msg/Imu', log_ns, message)

    def reference(self, log_ns: int, stamp_ns: int, speed: float, frame: str = 'gps') -> None:
        t = self.store.types
        v3 = t['geometry_msgs/msg/Vector3']
        twist = t['geometry_msgs/msg/Twist'](linear=v3(x=speed, y=0.5, z=0.0),
                                             angular=v3(x=0.0, y=0.0, z=0.1))
        message = t['geometry_msgs/msg/TwistStamped'](header=self.header(stamp_ns, frame),
                                                      twist=twist)
        self._write('/vehicle/reference_speed', 'geometry_msgs/msg/TwistStamped', log_ns,
                    message)

    def truth(self, log_ns: int, value: float) -> None:
        message = self.store.types['std_msgs/msg/Float64'](data=value)
        self._write('/vehicle/truth/mu_max', 'std_msgs/msg/Float64', log_ns, message)

    def close(self) -> None:
        self.writer.close()


def hostile(path: Path, seed: int) -> Path:
    """Every layout the per-message rule must see through, shuffled by ``seed``."""
    rng = np.random.default_rng(seed)
    bag = HostileBag(path)
    t = 10**9
    for i in range(400):
        t += int(rng.integers(5_000_000, 15_000_000))
        log = t + int(rng.integers(0, 3)) * 1_000_000  # log times tie and cross stamps
        names = list(WHEELS)
        kind = rng.integers(0, 10)
        if kind == 0:
            rng.shuffle(names)  # another order
        elif kind == 1:
            names = names[:3]  # a wheel missing
        elif kind == 2:
            names = [*names, 'spare']  # an extra joint
        elif kind == 3:
            names = [names[1], *names]  # a name twice: its last place counts
        values = list(rng.normal(60.0, 5.0, len(names)))
        if kind == 4:
            values = values[:2]  # fewer values than names
        if kind == 5:
            values[0] = float('nan')
        frame = ('base_link', 'b', 'a_much_longer_frame_id')[int(rng.integers(0, 3))]
        stamp = t - int(rng.integers(0, 2)) * 20_000_000  # stamps that go back and repeat
        bag.joint_state('/vehicle/wheel_speeds', log, stamp, names, values, frame=frame,
                        little_endian=bool(rng.integers(0, 8)))  # some big-endian
        if i % 2 == 0:
            bag.imu(log, stamp + 1, float(rng.normal(-3.0, 1.0)),
                    frame=('imu', 'imu_link_0')[i % 4 // 2])
        if i % 5 == 0:
            bag.reference(log, stamp + 2, float(rng.normal(20.0, 1.0)),
                          frame=('gps', '')[i % 10 // 5])
        if i % 3 == 0:
            torque = list(rng.uniform(0.0, 900.0, 4))
            order = list(WHEELS) if i % 2 else list(WHEELS[::-1])
            bag.joint_state('/vehicle/brake_torque', log, stamp, order[: 3 + i % 2], torque,
                            field='effort')
        if i % 10 == 0:
            bag.truth(log, float(rng.uniform(0.3, 1.1)))
    # one layout per frame id, more than the bulk reader keeps templates for
    for j in range(bulk.MAX_TEMPLATES + 4):
        t += 10_000_000
        bag.joint_state('/vehicle/wheel_speeds', t, t, list(WHEELS), [50.0 + j] * 4,
                        frame='f' * (j + 1))
    bag.close()
    return path


@pytest.mark.parametrize('seed', [0, 1, 2])
@pytest.mark.parametrize('names', [None, WHEELS, ('wheel_rr', 'wheel_fl')])
def test_hostile_bags_read_alike(tmp_path: Path, seed: int,
                                 names: tuple[str, ...] | None) -> None:
    bag = hostile(tmp_path / f'hostile_{seed}', seed)
    fast, slow = both(bag, names)
    assert_identical(fast, slow)
    assert slow.wheel_stamps_ns.size > 300 and slow.brake_stamps_ns.size > 0
    assert np.isnan(slow.omega_radps).any()
    lone = bag / f'{bag.name}.mcap'
    assert_identical(both(lone, names)[0], slow)


def test_names_of_the_first_message_when_it_needs_its_own_decoding(tmp_path: Path) -> None:
    bag = HostileBag(tmp_path / 'bag')
    bag.joint_state('/vehicle/wheel_speeds', 1, 1, ['b', 'a'], [1.0, 2.0], little_endian=False)
    for i in range(2, 6):
        bag.joint_state('/vehicle/wheel_speeds', i, i, ['a', 'b'], [float(i), -float(i)])
    bag.close()
    fast, slow = both(tmp_path / 'bag')
    assert fast.wheel_names == ('b', 'a')
    assert_identical(fast, slow)


def test_layouts_group_messages_and_check_the_template(tmp_path: Path) -> None:
    """Messages of one layout share a template; a changed frame id starts another."""
    bag = HostileBag(tmp_path / 'bag')
    for i in range(10):
        bag.joint_state('/vehicle/wheel_speeds', i, i, list(WHEELS), [float(i)] * 4,
                        frame='base_link' if i < 6 else 'odom')
    bag.close()
    _, topics = bulk.load_raw(tmp_path / 'bag', lambda types: list(types))
    groups, leftover = bulk._groups(topics['/vehicle/wheel_speeds'])
    assert sorted(g[1].tolist() for g in groups) == [list(range(6)), list(range(6, 10))]
    assert leftover.size == 0


def test_irregular_bags_fall_back(tmp_path: Path) -> None:
    """A bag the bulk reader declines (here a damaged one) is read, or refused, per message."""
    bag = hostile(tmp_path / 'bag', 4)
    mcap = bag / 'bag.mcap'
    data = bytearray(mcap.read_bytes())
    del data[len(data) // 2:]
    mcap.write_bytes(bytes(data))
    with pytest.raises(bulk.Irregular):
        bulk.load_raw(bag, lambda types: list(types))
    with pytest.raises(reader.BagFormatError, match='is corrupt or truncated'):
        read_recording(bag)
