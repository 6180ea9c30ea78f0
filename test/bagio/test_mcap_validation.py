"""The MCAP files are checked by the independent ``mcap`` reader, not only by rosbags."""

from __future__ import annotations

import math
import shutil
from typing import TYPE_CHECKING

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from tirefriction_ros.bagio import (
    BagFormatError,
    RoadEstimateRecord,
    read_recording,
    write_estimates,
    write_recording,
)
from tirefriction_ros.core.recording import VehicleRecording

if TYPE_CHECKING:
    from pathlib import Path

WHEELS = ('fl', 'fr', 'rl', 'rr')


def drive(rng: np.random.Generator, n: int = 400) -> VehicleRecording:
    stamps = 5_000_000_000 + np.arange(n, dtype=np.int64) * 10_000_000 + rng.integers(0, 999, n)
    return VehicleRecording(
        wheel_names=WHEELS,
        wheel_stamps_ns=stamps,
        omega_radps=rng.normal(60.0, 5.0, (n, 4)),
        imu_stamps_ns=stamps + 1,
        imu_accel_mps2=rng.normal(-2.0, 1.0, n),
        ref_stamps_ns=stamps[::10] + 2,
        ref_speed_mps=rng.normal(20.0, 0.5, n // 10),
        truth_mu_max=0.55,
    )


@pytest.fixture
def bag(tmp_path: Path) -> tuple[Path, VehicleRecording]:
    rec = drive(np.random.default_rng(11))
    write_recording(tmp_path / 'bag', rec)
    return tmp_path / 'bag', rec


def test_crcs_are_set_and_valid(bag: tuple[Path, VehicleRecording]) -> None:
    path, rec = bag
    with (path / 'bag.mcap').open('rb') as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None
        assert summary.chunk_indexes
        # non-zero CRCs, so validate_crcs really checks something
        for index in summary.chunk_indexes:
            f.seek(index.chunk_start_offset + 33)
            assert int.from_bytes(f.read(4), 'little') != 0
        count = sum(1 for _ in reader.iter_messages())
    n_truth = len(np.arange(rec.wheel_stamps_ns[0], rec.wheel_stamps_ns[-1] + 1, 100_000_000))
    assert count == rec.wheel_stamps_ns.size + rec.imu_stamps_ns.size + rec.ref_stamps_ns.size \
        + n_truth
    assert summary.statistics is not None
    assert summary.statistics.message_count == count


def test_summary_names(bag: tuple[Path, VehicleRecording]) -> None:
    path, _ = bag
    with (path / 'bag.mcap').open('rb') as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    assert summary is not None
    channels = {
        c.topic: (summary.schemas[c.schema_id].name, c.message_encoding)
        for c in summary.channels.values()
    }
    assert channels == {
        '/vehicle/wheel_speeds': ('sensor_msgs/msg/JointState', 'cdr'),
        '/vehicle/imu': ('sensor_msgs/msg/Imu', 'cdr'),
        '/vehicle/reference_speed': ('geometry_msgs/msg/TwistStamped', 'cdr'),
        '/vehicle/truth/mu_max': ('std_msgs/msg/Float64', 'cdr'),
    }
    assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}


def test_decoded_messages_equal_input(bag: tuple[Path, VehicleRecording]) -> None:
    path, rec = bag
    by_topic: dict[str, list[object]] = {}
    log_times = []
    with (path / 'bag.mcap').open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            by_topic.setdefault(channel.topic, []).append(decoded)
            log_times.append(message.log_time)
    assert log_times == sorted(log_times), 'messages not written in time order'

    wheels = by_topic['/vehicle/wheel_speeds']
    np.testing.assert_array_equal(np.array([m.velocity for m in wheels]), rec.omega_radps)
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in wheels]
    np.testing.assert_array_equal(stamps, rec.wheel_stamps_ns)
    assert all(list(m.name) == list(WHEELS) for m in wheels)
    assert all(m.header.frame_id == 'base_link' for m in wheels)
    assert all(len(m.position) == 0 and len(m.effort) == 0 for m in wheels)

    imu = by_topic['/vehicle/imu']
    np.testing.assert_array_equal([m.linear_acceleration.x for m in imu], rec.imu_accel_mps2)
    assert all(m.orientation_covariance[0] == -1.0 for m in imu)
    ref = by_topic['/vehicle/reference_speed']
    np.testing.assert_array_equal([m.twist.linear.x for m in ref], rec.ref_speed_mps)
    assert {m.data for m in by_topic['/vehicle/truth/mu_max']} == {0.55}


def test_road_estimate_schema_embedded(tmp_path: Path) -> None:
    estimate = RoadEstimateRecord(
        stamp_ns=7_000_000_123, wheel='fl', t_start=6.0, t_end=6.8, mu_cut=0.4, k=31.5,
        delta=0.002, demand=0.62, surface='', mu_max=math.nan, confidence=0.0,
        truth_mu_max=0.9,
    )
    write_estimates(tmp_path / 'est', [estimate])
    with (tmp_path / 'est' / 'est.mcap').open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        decoded = [(s.name, m) for s, _, _, m in reader.iter_decoded_messages()]
    assert len(decoded) == 1
    name, message = decoded[0]
    assert name == 'tirefriction_ros/msg/RoadEstimate'
    assert (message.header.stamp.sec, message.header.stamp.nanosec) == (7, 123)
    assert (message.wheel, message.surface, message.k, message.truth_mu_max) == ('fl', '', 31.5,
                                                                                 0.9)
    assert math.isnan(message.mu_max)


def damaged_copy(src: Path, dst: Path, damage: str) -> Path:
    """Copy the bag directory and damage its MCAP file in place."""
    shutil.copytree(src, dst)
    mcap = dst / f'{src.name}.mcap'
    data = bytearray(mcap.read_bytes())
    if damage == 'flip':
        # a byte inside the first chunk's message records, past the schema records
        with mcap.open('rb') as f:
            summary = make_reader(f).get_summary()
        assert summary is not None
        index = summary.chunk_indexes[0]
        data[index.chunk_start_offset + index.chunk_length // 2] ^= 0x01
    else:
        del data[len(data) * 2 // 3:]
    mcap.write_bytes(bytes(data))
    return mcap


@pytest.mark.parametrize('damage', ['flip', 'truncate'])
def test_damaged_bag_is_a_bag_format_error(
    bag: tuple[Path, VehicleRecording], tmp_path: Path, damage: str
) -> None:
    path, _ = bag
    mcap = damaged_copy(path, tmp_path / 'damaged' / 'bag', damage)
    with pytest.raises(BagFormatError, match='is corrupt or truncated'):
        read_recording(mcap.parent)
    with pytest.raises(BagFormatError, match='is corrupt or truncated'):
        read_recording(mcap)


def test_flipped_byte_is_caught_by_mcap_crc(bag: tuple[Path, VehicleRecording],
                                            tmp_path: Path) -> None:
    """The independent reader agrees that the flipped copy is damaged."""
    path, _ = bag
    mcap = damaged_copy(path, tmp_path / 'damaged' / 'bag', 'flip')
    with mcap.open('rb') as f, pytest.raises(Exception, match='crc validation failed'):
        list(make_reader(f, validate_crcs=True).iter_messages())
