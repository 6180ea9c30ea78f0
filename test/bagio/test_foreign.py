"""Foreign wheel reports: mapping validation, conversion, and bags that carry them."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import StoragePlugin, Writer

from tirefriction_ros.bagio import (
    BagFormatError,
    WheelConverter,
    WheelKind,
    load_wheel_mappings,
    make_typestore,
    read_recording,
)
from tirefriction_ros.bagio.foreign import find_mapping, mappings_from_dict, to_joint_states
from tirefriction_ros.bagio.writer import seal_chunks
from tirefriction_ros.core.errors import ConfigError

if TYPE_CHECKING:
    from pathlib import Path

SPEED = 'dbw_ford_msgs/msg/WheelSpeedReport'
TICKS = 'dbw_ford_msgs/msg/WheelPositionReport'
NAMES = ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')
FIELDS = ('front_left', 'front_right', 'rear_left', 'rear_right')
T0 = 1_700_000_000_000_000_000
PERIOD_NS = 10_000_000


def spec(**changes: Any) -> dict[str, Any]:
    tree: dict[str, Any] = {'kind': 'speed', 'wheels': dict(zip(NAMES, FIELDS, strict=True))}
    tree.update(changes)
    return {'mappings': {SPEED: {k: v for k, v in tree.items() if v is not None}}}


def test_shipped_mapping() -> None:
    mappings = load_wheel_mappings()
    speed, ticks = mappings[SPEED], mappings[TICKS]
    assert speed.kind is WheelKind.SPEED and speed.names == NAMES and speed.fields == FIELDS
    assert ticks.kind is WheelKind.TICKS and ticks.counter_bits == 16
    # the mapping's ticks per revolution is the message's own constant
    assert ticks.ticks_per_rev == make_typestore().types[TICKS].COUNTS_PER_REV


@pytest.mark.parametrize(('tree', 'match'), [
    ({'other': {}}, "'mappings:'"),
    ({'mappings': {'no_pkg/msg/Report': {}}}, 'unknown message type'),
    (spec(kind='rpm'), "kind must be 'speed' or 'ticks'"),
    (spec(colour='red'), 'unknown keys'),
    (spec(wheels={}), 'wheels must map'),
    (spec(wheels={'wheel_fl': 'front_centre'}), 'no field'),
    (spec(wheels={'wheel_fl': 'header'}), 'not a speed field'),
    (spec(wheels={'wheel_fl': 'front_left', 'wheel_fr': 'front_left'}), 'same field'),
    (spec(scale=0), 'scale'),
    (spec(scale='fast'), 'scale'),
    (spec(ticks_per_rev=100), 'only for kind ticks'),
    (spec(stamp='header.frame_id'), 'stamp'),
    (spec(stamp='when'), 'stamp'),
])
def test_invalid_mappings(tree: dict[str, Any], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        mappings_from_dict(tree)


def test_ticks_need_integer_fields_and_a_count(tmp_path: Path) -> None:
    wheels = dict(zip(NAMES, FIELDS, strict=True))
    with pytest.raises(ConfigError, match='not a ticks field'):
        mappings_from_dict({'mappings': {SPEED: {'kind': 'ticks', 'ticks_per_rev': 50,
                                                 'wheels': wheels}}})
    with pytest.raises(ConfigError, match='ticks_per_rev must be a positive'):
        mappings_from_dict({'mappings': {TICKS: {'kind': 'ticks', 'wheels': wheels}}})
    bad = tmp_path / 'bad.yaml'
    bad.write_text('mappings: [unclosed\n')
    with pytest.raises(ConfigError, match='cannot be read'):
        load_wheel_mappings(bad)
    with pytest.raises(ConfigError, match='does not exist'):
        load_wheel_mappings(tmp_path / 'missing.yaml')
    with pytest.raises(BagFormatError, match='no mapping'):
        find_mapping(load_wheel_mappings(), 'sensor_msgs/msg/Imu')


def header(stamp_ns: int) -> SimpleNamespace:
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec), frame_id='wheels')


def test_speed_report_conversion() -> None:
    mapping = mappings_from_dict(spec(scale=0.5))[SPEED]
    message = SimpleNamespace(header=header(T0 + 7), front_left=10.0, front_right=20.0,
                              rear_left=30.0, rear_right=40.0)
    sample = WheelConverter(mapping).convert(message)
    assert sample.stamp_ns == T0 + 7
    assert sample.names == NAMES
    np.testing.assert_allclose(sample.velocity, [5.0, 10.0, 15.0, 20.0], rtol=0, atol=0)
    assert sample.position.size == 0


def counter_stream(omega: np.ndarray, ticks_per_rev: float) -> tuple[np.ndarray, np.ndarray]:
    """int16 counters of wheels turning at ``omega`` rad/s (rows: samples), and wrapped.

    They start near the top of the int16 range, so every stream rolls over.
    """
    angle = np.cumsum(omega * PERIOD_NS / 1e9, axis=0)
    counts = 32_000 + np.round(angle * ticks_per_rev / (2 * math.pi)).astype(np.int64)
    wrapped = (counts + 2**15) % 2**16 - 2**15
    return counts, wrapped.astype(np.int16)


def test_tick_conversion_unwraps_int16_and_differences() -> None:
    mapping = load_wheel_mappings()[TICKS]
    # 120 rad/s is about 2400 counts per second
    omega = np.tile([120.0, 119.0, 118.0, 121.0], (200, 1))
    counts, wrapped = counter_stream(omega, mapping.ticks_per_rev)
    assert (np.diff(wrapped[:, 0].astype(np.int64)) < 0).any(), 'the test must wrap'
    converter = WheelConverter(mapping)
    samples = [
        converter.convert(SimpleNamespace(header=header(T0 + i * PERIOD_NS),
                                          **dict(zip(FIELDS, row.tolist(), strict=True))))
        for i, row in enumerate(wrapped)
    ]
    assert samples[0].velocity.size == 0
    velocity = np.array([s.velocity for s in samples[1:]])
    expected = np.diff(counts, axis=0) * mapping.rad_per_count / (PERIOD_NS / 1e9)
    np.testing.assert_allclose(velocity, expected, rtol=1e-12, atol=1e-9,
                               err_msg='speed = unwrapped count step * rad per count / dt')
    # quantization of one count in 10 ms: 2 pi / 125.5 / 0.01 = 5 rad/s at worst
    np.testing.assert_allclose(velocity.mean(axis=0), omega[0], rtol=0, atol=0.05)
    np.testing.assert_allclose(samples[-1].position, counts[-1] * mapping.rad_per_count,
                               rtol=1e-12, atol=0)


def test_tick_stream_survives_repeated_stamp() -> None:
    mapping = load_wheel_mappings()[TICKS]
    converter = WheelConverter(mapping)
    reports = [(0, 100), (1, 150), (1, 150), (2, 200)]
    out = [
        converter.convert(SimpleNamespace(header=header(T0 + k * PERIOD_NS), front_left=c,
                                          front_right=c, rear_left=c, rear_right=c))
        for k, c in reports
    ]
    assert [s.velocity.size for s in out] == [0, 4, 0, 4]
    step = 50 * mapping.rad_per_count / (PERIOD_NS / 1e9)
    np.testing.assert_allclose(out[3].velocity, step, rtol=1e-12, atol=0)


def write_foreign_bag(path: Path, msgtype: str, rows: np.ndarray) -> None:
    """A rosbag2 MCAP bag whose /vehicle/wheel_speeds holds ``msgtype``, one row per message."""
    store = make_typestore()
    header_type = store.types['std_msgs/msg/Header']
    time_type = store.types['builtin_interfaces/msg/Time']
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection('/vehicle/wheel_speeds', msgtype, typestore=store)
        for i, row in enumerate(rows):
            stamp_ns = T0 + i * PERIOD_NS
            sec, nanosec = divmod(stamp_ns, 1_000_000_000)
            message = store.types[msgtype](
                header=header_type(stamp=time_type(sec=sec, nanosec=nanosec), frame_id='base'),
                **dict(zip(FIELDS, row.tolist(), strict=True)),
            )
            writer.write(connection, stamp_ns + 1000, store.serialize_cdr(message, msgtype))
    seal_chunks(path / f'{path.name}.mcap')


@pytest.mark.parametrize('lone_mcap', [False, True], ids=['rosbag2', 'mcap'])
def test_speed_report_bag_reads_as_recording(tmp_path: Path, lone_mcap: bool) -> None:
    rng = np.random.default_rng(3)
    # float32 in the message: compare with the float32-rounded speeds
    omega = rng.normal(60.0, 3.0, (150, 4)).astype(np.float32)
    write_foreign_bag(tmp_path / 'dbw', SPEED, omega)
    path = tmp_path / 'dbw' / 'dbw.mcap' if lone_mcap else tmp_path / 'dbw'
    rec = read_recording(path)
    assert rec.wheel_names == NAMES
    np.testing.assert_array_equal(rec.wheel_stamps_ns, T0 + np.arange(150) * PERIOD_NS)
    np.testing.assert_allclose(rec.omega_radps, omega.astype(np.float64), rtol=0, atol=0)


def test_tick_report_bag_reads_as_recording(tmp_path: Path) -> None:
    mapping = load_wheel_mappings()[TICKS]
    rng = np.random.default_rng(5)
    omega = np.cumsum(rng.normal(0.0, 0.5, (300, 4)), axis=0) + 80.0
    counts, wrapped = counter_stream(omega, mapping.ticks_per_rev)
    write_foreign_bag(tmp_path / 'dbw', TICKS, wrapped)
    rec = read_recording(tmp_path / 'dbw', wheel_names=('wheel_rl', 'wheel_rr'))
    # speeds from the second message on, stamped at the later message of each step
    np.testing.assert_array_equal(rec.wheel_stamps_ns, T0 + np.arange(1, 300) * PERIOD_NS)
    expected = np.diff(counts, axis=0)[:, 2:] * mapping.rad_per_count / (PERIOD_NS / 1e9)
    np.testing.assert_allclose(rec.omega_radps, expected, rtol=1e-12, atol=1e-9)


def test_reader_and_converter_agree(tmp_path: Path) -> None:
    """The bag path (rosbags decoding) and the in-memory path give the same JointStates."""
    mapping = load_wheel_mappings()[TICKS]
    _, wrapped = counter_stream(np.full((50, 4), 70.0), mapping.ticks_per_rev)
    messages = [
        SimpleNamespace(header=header(T0 + i * PERIOD_NS),
                        **dict(zip(FIELDS, row.tolist(), strict=True)))
        for i, row in enumerate(wrapped)
    ]
    states = to_joint_states(load_wheel_mappings(), TICKS, messages)
    write_foreign_bag(tmp_path / 'dbw', TICKS, wrapped)
    rec = read_recording(tmp_path / 'dbw')
    np.testing.assert_allclose(rec.omega_radps, [s.velocity for s in states], rtol=0, atol=0)
    assert states[0].header.frame_id == 'wheels'


def test_unmapped_foreign_type_is_a_bag_error(tmp_path: Path, monkeypatch: Any) -> None:
    # a valid mapping without the speed report: its bags cannot be read
    only_ticks = tmp_path / 'only_ticks.yaml'
    wheels = dict(zip(NAMES, FIELDS, strict=True))
    only_ticks.write_text(yaml.safe_dump(
        {'mappings': {TICKS: {'kind': 'ticks', 'ticks_per_rev': 125.5, 'wheels': wheels}}}
    ))
    monkeypatch.setattr('tirefriction_ros.bagio.foreign.default_mappings_path', lambda: only_ticks)
    write_foreign_bag(tmp_path / 'dbw', SPEED, np.ones((5, 4), dtype=np.float32))
    with pytest.raises(BagFormatError, match=f'has type {SPEED}, which has no mapping'):
        read_recording(tmp_path / 'dbw')
