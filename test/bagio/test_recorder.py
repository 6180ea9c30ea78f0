"""BagRecorder: streamed serialized messages read back by rosbags and by mcap."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from tirefriction_ros.bagio import BagFormatError, BagRecorder, make_typestore, read_recording

if TYPE_CHECKING:
    from pathlib import Path

JOINT_STATE = 'sensor_msgs/msg/JointState'
FLOAT64 = 'std_msgs/msg/Float64'
NAMES = ['wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr']
T0 = 1_700_000_000_000_000_000


def joint_state(stamp_ns: int, velocity: np.ndarray) -> bytes:
    store = make_typestore()
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    header = store.types['std_msgs/msg/Header'](
        stamp=store.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
        frame_id='base_link',
    )
    empty = np.zeros(0)
    message = store.types[JOINT_STATE](
        header=header, name=NAMES, position=empty, velocity=velocity, effort=empty
    )
    return bytes(store.serialize_cdr(message, JOINT_STATE))


def float64(value: float) -> bytes:
    store = make_typestore()
    return bytes(store.serialize_cdr(store.types[FLOAT64](data=value), FLOAT64))


@pytest.fixture
def recorded(tmp_path: Path) -> tuple[Path, np.ndarray, np.ndarray]:
    """A bag of 2000 wheel-speed and 20 truth messages, interleaved, in small chunks."""
    rng = np.random.default_rng(7)
    stamps = T0 + np.arange(2000, dtype=np.int64) * 10_000_000
    omega = rng.normal(60.0, 5.0, (2000, 4))
    with BagRecorder(tmp_path / 'bag', chunk_bytes=16 * 1024) as bag:
        for i, (stamp, row) in enumerate(zip(stamps, omega, strict=True)):
            bag.write('/vehicle/wheel_speeds', JOINT_STATE, joint_state(int(stamp), row),
                      int(stamp) + 500)
            if i % 100 == 0:
                bag.write('/vehicle/truth/mu_max', FLOAT64, float64(0.8), int(stamp) + 600)
        assert bag.message_count == 2020
    return tmp_path / 'bag', stamps, omega


def test_rosbags_reads_every_message(recorded: tuple[Path, np.ndarray, np.ndarray]) -> None:
    path, stamps, omega = recorded
    with AnyReader([path], default_typestore=make_typestore()) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        log_times = [t for c, t, _ in reader.messages() if c.topic == '/vehicle/wheel_speeds']
    assert topics == {'/vehicle/wheel_speeds': JOINT_STATE, '/vehicle/truth/mu_max': FLOAT64}
    np.testing.assert_array_equal(np.array(log_times), stamps + 500)
    rec = read_recording(path)
    np.testing.assert_array_equal(rec.wheel_stamps_ns, stamps)
    np.testing.assert_allclose(rec.omega_radps, omega, rtol=0, atol=0,
                               err_msg='velocities must round-trip bit for bit')
    assert rec.truth_mu_max == 0.8


def test_mcap_validates_crcs_of_many_chunks(
    recorded: tuple[Path, np.ndarray, np.ndarray],
) -> None:
    path, stamps, _ = recorded
    with (path / 'bag.mcap').open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None
        # small chunks: the recorder does not hold the whole bag in memory
        assert len(summary.chunk_indexes) > 10
        for index in summary.chunk_indexes:
            f.seek(index.chunk_start_offset + 33)
            assert int.from_bytes(f.read(4), 'little') != 0, 'chunk CRC not sealed'
        decoded = [
            (channel.topic, message.log_time, m)
            for _, channel, message, m in reader.iter_decoded_messages()
        ]
    wheel = [(t, m) for topic, t, m in decoded if topic == '/vehicle/wheel_speeds']
    assert len(wheel) == stamps.size
    assert [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for _, m in wheel] \
        == stamps.tolist()
    assert sum(1 for topic, _, _ in decoded if topic == '/vehicle/truth/mu_max') == 20


def test_damage_is_detected(recorded: tuple[Path, np.ndarray, np.ndarray]) -> None:
    path, _, _ = recorded
    mcap = path / 'bag.mcap'
    data = bytearray(mcap.read_bytes())
    data[len(data) // 3] ^= 0xFF
    mcap.write_bytes(bytes(data))
    with pytest.raises(BagFormatError, match='corrupt'):
        read_recording(path)


def test_refuses_existing_bag_unknown_type_and_closed_bag(tmp_path: Path) -> None:
    (tmp_path / 'taken').mkdir()
    with pytest.raises(BagFormatError, match='exists'):
        BagRecorder(tmp_path / 'taken')
    bag = BagRecorder(tmp_path / 'bag')
    with pytest.raises(BagFormatError, match='not in the type store'):
        bag.write('/x', 'no_such_pkg/msg/Thing', b'', 0)
    with pytest.raises(ValueError, match='stamp_ns'):
        bag.write('/mu', FLOAT64, float64(1.0), -1)
    bag.close()
    bag.close()  # idempotent
    with pytest.raises(BagFormatError, match='closed'):
        bag.write('/mu', FLOAT64, float64(1.0), 0)
    with pytest.raises(ValueError, match='chunk_bytes'):
        BagRecorder(tmp_path / 'other', chunk_bytes=0)


def test_flush_puts_every_message_on_disk_before_close(tmp_path: Path) -> None:
    """What a killed recorder leaves is recovered whole once it has flushed."""
    from tirefriction_ros.bagio.reindex import salvage

    bag = BagRecorder(tmp_path / 'bag', sync=False)
    bag.write('/mu', FLOAT64, float64(0.5), 1_000)
    bag.flush()
    bag.flush()  # nothing pending: no empty chunk
    snapshot = tmp_path / 'snapshot.mcap'
    snapshot.write_bytes((tmp_path / 'bag' / 'bag.mcap').read_bytes())
    report = salvage(snapshot, tmp_path / 'one')
    assert (report.messages, report.chunks) == (1, 1)
    # a period shorter than between two writes: the next write flushes, without a timer;
    # writes 1-2 go to disk at write 2, write 3 waits for write 4 (or a timer)
    eager = BagRecorder(tmp_path / 'eager', flush_period_s=1e-9, sync=True)
    for i in range(3):
        eager.write('/mu', FLOAT64, float64(0.1 * i), 1_000 + i)
    snapshot.write_bytes((tmp_path / 'eager' / 'eager.mcap').read_bytes())
    report = salvage(snapshot, tmp_path / 'three')
    assert (report.messages, report.chunks) == (2, 1)
    bag.close()
    eager.close()
    with pytest.raises(ValueError, match='flush_period_s'):
        BagRecorder(tmp_path / 'bad', flush_period_s=0.0)
    with pytest.raises(BagFormatError, match='closed'):
        bag.flush()
