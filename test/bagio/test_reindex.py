"""reindex on torn files: only BagFormatError, and what is kept is a prefix of what was written."""

from __future__ import annotations

import io
from typing import TYPE_CHECKING

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from tirefriction_ros.bagio import (
    BagFormatError,
    BagRecorder,
    ReindexReport,
    bag_topics,
    make_typestore,
    reindex,
)
from tirefriction_ros.bagio.reindex import salvage
from tirefriction_ros.cli import main

if TYPE_CHECKING:
    from pathlib import Path

JOINT_STATE = 'sensor_msgs/msg/JointState'
FLOAT64 = 'std_msgs/msg/Float64'
WHEELS = '/vehicle/wheel_speeds'
TRUTH = '/vehicle/truth/mu_max'
T0 = 1_700_000_000_000_000_000
N = 600

#: (topic, log time ns, serialized message), in the order written
Written = list[tuple[str, int, bytes]]


def messages(rng: np.random.Generator) -> Written:
    store = make_typestore()
    out: Written = []
    for i in range(N):
        stamp = T0 + i * 10_000_000
        sec, nanosec = divmod(stamp, 1_000_000_000)
        header = store.types['std_msgs/msg/Header'](
            stamp=store.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
            frame_id='base_link')
        msg = store.types[JOINT_STATE](
            header=header, name=['wheel_fl', 'wheel_rl'], position=np.zeros(0),
            velocity=rng.normal(60.0, 5.0, 2), effort=np.zeros(0))
        out.append((WHEELS, stamp, bytes(store.serialize_cdr(msg, JOINT_STATE))))
        if i % 50 == 0:
            truth = store.types[FLOAT64](data=float(i))
            out.append((TRUTH, stamp + 1, bytes(store.serialize_cdr(truth, FLOAT64))))
    return out


@pytest.fixture(scope='module')
def written() -> Written:
    return messages(np.random.default_rng(17))


@pytest.fixture(scope='module')
def crashed(tmp_path_factory: pytest.TempPathFactory, written: Written) -> bytes:
    """The bytes a recorder left on disk when it died: chunks, no summary, no footer."""
    path = tmp_path_factory.mktemp('crashed') / 'bag'
    bag = BagRecorder(path, chunk_bytes=4096, sync=False)
    types = {WHEELS: JOINT_STATE, TRUTH: FLOAT64}
    for topic, stamp, data in written:
        bag.write(topic, types[topic], data, stamp)
    bag.flush()
    data = (path / 'bag.mcap').read_bytes()
    bag.close()
    return data


@pytest.fixture(scope='module')
def closed(tmp_path_factory: pytest.TempPathFactory, written: Written) -> bytes:
    """The same bag closed normally: summary, footer and sealed chunk CRCs."""
    path = tmp_path_factory.mktemp('closed') / 'bag'
    types = {WHEELS: JOINT_STATE, TRUTH: FLOAT64}
    with BagRecorder(path, chunk_bytes=4096, sync=False) as bag:
        for topic, stamp, data in written:
            bag.write(topic, types[topic], data, stamp)
    return (path / 'bag.mcap').read_bytes()


def unchunked(written: Written, compression: CompressionType, chunking: bool) -> bytes:
    """The bag as the mcap library writes it: messages outside chunks, or zstd chunks."""
    store = make_typestore()
    stream = io.BytesIO()
    writer = Writer(stream, chunk_size=4096, compression=compression, use_chunking=chunking)
    writer.start(profile='ros2')
    channels = {}
    for topic, msgtype in ((WHEELS, JOINT_STATE), (TRUTH, FLOAT64)):
        msgdef, _ = store.generate_msgdef(msgtype, ros_version=2)
        schema = writer.register_schema(msgtype, 'ros2msg', msgdef.encode())
        channels[topic] = writer.register_channel(topic, 'cdr', schema)
    for topic, stamp, data in written:
        writer.add_message(channels[topic], stamp, data, stamp)
    writer.finish()
    return stream.getvalue()


def read_both(bag: Path) -> Written:
    """The messages of a repaired bag, as rosbags and as mcap (CRCs checked) read them."""
    with AnyReader([bag], default_typestore=make_typestore()) as reader:
        by_rosbags = [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]
        for c, _, d in reader.messages():
            reader.deserialize(d, c.msgtype)  # and every message decodes
    mcap_file = next(p for p in bag.glob('*.mcap'))
    with mcap_file.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        by_mcap = [(ch.topic, m.log_time, bytes(m.data))
                   for _, ch, m, _ in reader.iter_decoded_messages(log_time_order=False)]
    assert sorted(by_rosbags, key=lambda m: m[1]) == sorted(by_mcap, key=lambda m: m[1])
    return by_mcap


def reindex_bytes(tmp_path: Path, data: bytes, name: str = 'bag') -> tuple[Written, ReindexReport]:
    bag = tmp_path / name
    bag.mkdir()
    (bag / f'{name}.mcap').write_bytes(data)
    report = reindex(bag)
    return read_both(bag), report


def assert_prefix(kept: Written, written: Written, context: str) -> None:
    assert kept == written[:len(kept)], f'{context}: kept is not a prefix of what was written'


def test_a_crashed_recording_is_recovered_whole(tmp_path: Path, crashed: bytes,
                                               written: Written) -> None:
    kept, report = reindex_bytes(tmp_path, crashed)
    assert kept == written
    assert report.messages == len(written) and report.lost_bytes == 0
    bag = tmp_path / 'bag'
    assert sorted(p.name for p in bag.iterdir()) == ['bag.mcap', 'bag.mcap.bak', 'metadata.yaml']
    assert (bag / 'bag.mcap.bak').read_bytes() == crashed, 'the original is kept unchanged'
    with pytest.raises(BagFormatError, match='exists already'):
        reindex(bag)


def test_a_closed_bag_reindexes_to_the_same_messages(tmp_path: Path, closed: bytes,
                                                     written: Written) -> None:
    kept, report = reindex_bytes(tmp_path, closed)
    assert kept == written and report.lost_bytes == 0 and not report.torn


@pytest.mark.parametrize('fraction', [0.0, 0.001, 0.25, 0.5, 0.9, 0.999])
def test_a_torn_recording_keeps_its_complete_chunks(
        tmp_path: Path, crashed: bytes, written: Written, fraction: float) -> None:
    cut = max(8, int(fraction * len(crashed)))
    kept, report = reindex_bytes(tmp_path, crashed[:cut])
    assert_prefix(kept, written, f'cut at {cut} of {len(crashed)}')
    assert report.kept_bytes + report.lost_bytes == cut
    # chunks of 4 KiB: at most one chunk and its indexes are lost
    assert report.lost_bytes < 2 * 4096 + 1024, report.lines()
    assert len(kept) + report.lost_messages <= len(written)
    if fraction >= 0.25:
        assert len(kept) > 0.8 * fraction * len(written) - 100


@pytest.mark.parametrize('k', [1, 7, 15])
def test_a_chunk_cut_in_half_is_dropped_and_every_earlier_one_kept(
        tmp_path: Path, crashed: bytes, closed: bytes, written: Written, k: int) -> None:
    summary = make_reader(io.BytesIO(closed)).get_summary()
    assert summary is not None
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    # the closed bag was written the same way, so its chunks lie where the crashed one's do
    cut = chunks[k].chunk_start_offset + chunks[k].chunk_length // 2
    kept, report = reindex_bytes(tmp_path, crashed[:cut])
    assert_prefix(kept, written, f'cut in chunk {k}')
    assert report.chunks == k
    assert kept[-1][1] == chunks[k - 1].message_end_time
    assert report.lost_messages > 0, report.lines()
    assert len(kept) + report.lost_messages <= len(written)


@pytest.mark.parametrize(('compression', 'chunking'), [
    (CompressionType.NONE, False), (CompressionType.ZSTD, True)], ids=['unchunked', 'zstd'])
def test_files_of_the_mcap_writer_are_recovered(
        tmp_path: Path, written: Written, compression: CompressionType, chunking: bool) -> None:
    data = unchunked(written, compression, chunking)
    kept, _ = reindex_bytes(tmp_path, data, 'whole')
    assert kept == written
    cut = len(data) // 2
    kept, report = reindex_bytes(tmp_path, data[:cut], 'half')
    assert_prefix(kept, written, f'cut at {cut}')
    if not chunking:  # every complete record outside a chunk is kept: at most one is torn
        assert report.lost_bytes < max(len(d) for _, _, d in written) + 32
        assert len(kept) >= 0.45 * len(written)


def test_a_lone_mcap_file_is_rebuilt_in_place(tmp_path: Path, crashed: bytes,
                                              written: Written) -> None:
    path = tmp_path / 'lone.mcap'
    path.write_bytes(crashed)
    report = reindex(path)
    assert report.path == path and report.backup == tmp_path / 'lone.mcap.bak'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['lone.mcap', 'lone.mcap.bak']
    with path.open('rb') as f:
        reader = make_reader(f, validate_crcs=True)
        kept = [(ch.topic, m.log_time, bytes(m.data)) for _, ch, m in reader.iter_messages()]
    assert kept == written


def test_not_an_mcap_file_is_refused(tmp_path: Path) -> None:
    for name, data in (('empty', b''), ('short', b'\x89MC'), ('text', b'hello world' * 10)):
        bag = tmp_path / name
        bag.mkdir()
        (bag / f'{name}.mcap').write_bytes(data)
        with pytest.raises(BagFormatError, match='not an MCAP file'):
            reindex(bag)
        assert not (bag / f'{name}.mcap.bak').exists()
    with pytest.raises(BagFormatError, match='does not exist'):
        reindex(tmp_path / 'nope')
    (tmp_path / 'two').mkdir()
    for name in ('a.mcap', 'b.mcap'):
        (tmp_path / 'two' / name).write_bytes(b'')
    with pytest.raises(BagFormatError, match='exactly one'):
        reindex(tmp_path / 'two')


def test_cli_reindex_reports_what_was_lost(tmp_path: Path, crashed: bytes,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'bag.mcap').write_bytes(crashed[: len(crashed) - 3000])
    assert main(['reindex', str(bag)]) == 0
    out = capsys.readouterr().out
    assert 'kept' in out and 'lost: the torn tail' in out and 'bag.mcap.bak' in out
    assert bag_topics(bag) == {WHEELS: JOINT_STATE, TRUTH: FLOAT64}


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(min_value=0, max_value=10**6))
def test_any_cut_keeps_a_prefix(tmp_path_factory: pytest.TempPathFactory, crashed: bytes,
                                closed: bytes, written: Written, cut: int) -> None:
    tmp = tmp_path_factory.mktemp('cut')
    for name, data in (('crashed', crashed), ('closed', closed)):
        at = cut * len(data) // 10**6
        try:
            out = tmp / name
            report = salvage_bytes(out, data[:at])
        except BagFormatError:
            assert at < 8, f'{name} cut at {at}: only a file without the MCAP magic is refused'
            continue
        kept = read_both(out)
        assert_prefix(kept, written, f'{name} cut at {at} of {len(data)}')
        assert report.messages == len(kept)


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(where=st.integers(min_value=0, max_value=10**6), flip=st.integers(1, 255))
def test_a_flipped_byte_is_never_an_exception(
        tmp_path_factory: pytest.TempPathFactory, closed: bytes, written: Written,
        where: int, flip: int) -> None:
    data = bytearray(closed)
    at = where * (len(data) - 1) // 10**6
    data[at] ^= flip
    try:
        report = salvage_bytes(tmp_path_factory.mktemp('flip') / 'bag', bytes(data))
    except BagFormatError:
        return
    assert report.messages <= len(written)


def salvage_bytes(out: Path, data: bytes) -> ReindexReport:
    """salvage() of ``data`` written to a file beside ``out``."""
    source = out.with_suffix('.source.mcap')
    source.write_bytes(data)
    return salvage(source, out)
