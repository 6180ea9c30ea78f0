"""Bulk decoding: the columns of fixed-layout CDR messages, read with numpy.

`read_recording` needs a few numbers of each message: a stamp and the
velocities of a JointState, ``linear_acceleration.x`` of an Imu,
``twist.linear.x`` of a TwistStamped, ``data`` of a Float64. Decoding each
message into a Python object costs tens of microseconds; reading the raw CDR
bytes of every message of a topic as one ``(n, length)`` array of bytes and
viewing the numbers at their offsets costs a fraction of a microsecond.

A message's layout (where each field lies) follows from its sequence and
string lengths, so messages of one length whose non-numeric bytes (the
encapsulation header, the frame id, the names, the sequence lengths and the
padding) equal those of a template message have the template's layout. The
template is parsed once, and its values are checked against the ordinary
decoder; each message that matches no template (a different name order, a
missing wheel, a longer frame id, a big-endian writer) gets a template of its
own, and past `MAX_TEMPLATES` the rest are decoded one by one. The results
equal the per-message decoder's bit for bit (`test/bagio/test_bulk.py`).

Raw bytes come from the MCAP chunks through `mcap`'s record parser, chunk by
chunk in file order, with the chunk CRCs checked; a rosbag2 directory is read
the same way when its ``metadata.yaml`` is a plain, uncompressed MCAP bag.
Anything else (sqlite3 storage, compression, no chunk index, a damaged file)
makes `load_raw` raise `Irregular`, and the caller reads the bag per message.
"""

from __future__ import annotations

import functools
import io
import struct
import zlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.records import Schema as McapSchema
from mcap.stream_reader import breakup_chunk
from mcap_ros2.decoder import DecoderFactory

from tirefriction_ros.bagio.typestore import make_typestore
from tirefriction_ros.interfaces import NS_PER_S

if TYPE_CHECKING:
    from collections.abc import Callable, Collection, Sequence
    from pathlib import Path

    from numpy.typing import NDArray

    _Select = Callable[[dict[str, str]], Collection[str]]

#: Distinct layouts of one topic read in bulk; messages past them are decoded one by one.
MAX_TEMPLATES = 16
#: The CDR encapsulation header of little-endian plain CDR (XCDR1), as rosbag2 writes.
_CDR_LE = b'\x00\x01'
_HEADER = 4  # encapsulation header; CDR alignment counts from the end of it


class Irregular(Exception):  # noqa: N818 -- a signal to the caller, not a user error
    """The bag cannot be read in bulk: read it per message instead."""


@dataclass(frozen=True)
class RawTopic:
    """The serialized messages of one topic, in log-time order.

    Attributes
    ----------
    msgtype : str
        Message type, e.g. ``'sensor_msgs/msg/JointState'``.
    log_ns : ndarray of int64
        Log times, ns.
    data : list of bytes
        Serialized CDR messages, with their encapsulation header.
    schema : mcap.records.Schema or None
        The topic's schema in the file; None: the type store's definition.
    """

    msgtype: str
    log_ns: NDArray[np.int64]
    data: list[bytes]
    schema: McapSchema | None = None

    def decode(self, i: int) -> Any:
        """Message ``i`` as an object, by the schema in the file (mcap_ros2) when it has one.

        The file's own schema needs no type store: building the rosbags one
        costs more start-up than a whole bag takes to read.
        """
        if self.schema is not None and self.schema.encoding == 'ros2msg':
            decoder = _decoder(self.schema)
            if decoder is not None:
                return decoder(self.data[i])
        return make_typestore().deserialize_cdr(self.data[i], self.msgtype)


@functools.lru_cache(maxsize=64)
def _decoder_of(name: str, encoding: str, data: bytes) -> Callable[[bytes], Any] | None:
    schema = McapSchema(id=1, name=name, encoding=encoding, data=data)
    return DecoderFactory().decoder_for('cdr', schema)


def _decoder(schema: McapSchema) -> Callable[[bytes], Any] | None:
    """mcap_ros2's decoder of a schema, or None.

    Kept by the schema's text: a factory keeps its decoders by schema id, and
    ids repeat, with other types, from one file to the next.
    """
    return _decoder_of(schema.name, schema.encoding, bytes(schema.data))


# -- raw messages ---------------------------------------------------------------------------

def _safe_yaml(text: str) -> Any:
    """``yaml.safe_load`` with libyaml's parser where it is there (a metadata.yaml per bag)."""
    import yaml

    loader = yaml.CSafeLoader(text) if hasattr(yaml, 'CSafeLoader') else yaml.SafeLoader(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def _rosbag2_files(bag: Path) -> tuple[list[Path], dict[str, str]]:
    """The MCAP files of a plain rosbag2 directory and its topic types, or `Irregular`.

    The types are as ``metadata.yaml`` lists them, as rosbags reads a directory.
    """
    try:
        tree = _safe_yaml((bag / 'metadata.yaml').read_text(encoding='utf-8'))
        info = tree['rosbag2_bagfile_information']
        regular = (info['storage_identifier'] == 'mcap' and not info.get('compression_format')
                   and not info.get('compression_mode') and isinstance(info['version'], int))
        paths = [bag / str(name) for name in info['relative_file_paths']]
        types = {}
        for entry in info['topics_with_message_count']:
            meta = entry['topic_metadata']
            regular = regular and meta.get('serialization_format', 'cdr') == 'cdr'
            types[str(meta['name'])] = str(meta['type'])
    except Exception as err:
        raise Irregular(str(err)) from err
    if not regular or not paths or not all(p.suffix == '.mcap' and p.is_file() for p in paths):
        raise Irregular(str(bag))
    return paths, types


def _file_messages(path: Path, wanted: Collection[str] | _Select,
                   out: dict[str, list[tuple[int, bytes]]],
                   schemas: dict[str, McapSchema | None]) -> dict[str, str]:
    """Append the (log time, data) of each wanted topic of one MCAP file; return its types.

    ``wanted`` may be a function of the file's {topic: type}. The first schema
    found of each wanted topic goes to ``schemas``.
    """
    with path.open('rb') as stream:
        reader = make_reader(stream, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            raise Irregular(str(path))
        types = {c.topic: summary.schemas[c.schema_id].name
                 for c in summary.channels.values() if c.schema_id in summary.schemas}
        if callable(wanted):
            wanted = set(wanted(types))
        for topic in wanted:
            out.setdefault(topic, [])
        channels = {cid: c.topic for cid, c in summary.channels.items()
                    if c.topic in wanted and c.message_encoding == 'cdr'}
        if any(c.topic in wanted and c.message_encoding != 'cdr'
               for c in summary.channels.values()):
            raise Irregular(str(path))
        for cid, topic in channels.items():
            schemas.setdefault(topic, summary.schemas.get(summary.channels[cid].schema_id))
        counts = summary.statistics.channel_message_counts if summary.statistics else None
        if channels and (not summary.chunk_indexes or counts is None):
            raise Irregular(str(path))  # messages outside chunks: the ordinary reader
        indexes = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        for index in indexes:
            if not any(cid in channels for cid in index.message_index_offsets):
                continue
            stream.seek(index.chunk_start_offset + 1 + 8, io.SEEK_SET)
            chunk = Chunk.read(ReadDataStream(stream))
            if chunk.compression:  # mcap's own parser decompresses
                for record in breakup_chunk(chunk, validate_crc=True):
                    if isinstance(record, Message) and record.channel_id in channels:
                        out[channels[record.channel_id]].append((record.log_time, record.data))
            else:
                _chunk_messages(chunk, channels, out)
        for cid, topic in channels.items():
            # every message is in a chunk that the index names
            if counts is not None and counts.get(cid, 0) > len(out[topic]):
                raise Irregular(str(path))
    return types


_RECORD = struct.Struct('<BQ')  # opcode, length
_MESSAGE = struct.Struct('<HIQ')  # channel id, sequence, log time (then publish time, data)
_MESSAGE_DATA = 2 + 4 + 8 + 8
_OP_MESSAGE = 0x05


def _chunk_messages(chunk: Chunk, channels: dict[int, str],
                    out: dict[str, list[tuple[int, bytes]]]) -> None:
    """The wanted messages of an uncompressed chunk, its CRC checked.

    A plain walk over the records (opcode, length, body), reading only the
    message header: what `mcap.stream_reader.breakup_chunk` does, without a
    Python object per record.
    """
    records = chunk.data
    if chunk.uncompressed_crc != 0 and zlib.crc32(records) != chunk.uncompressed_crc:
        raise Irregular('chunk crc validation failed')
    pos, end = 0, len(records)
    record, message = _RECORD.unpack_from, _MESSAGE.unpack_from
    while pos < end:
        opcode, length = record(records, pos)
        body = pos + _RECORD.size
        pos = body + length
        if opcode == _OP_MESSAGE:
            channel, _, log_ns = message(records, body)
            topic = channels.get(channel)
            if topic is not None:
                out[topic].append((log_ns, records[body + _MESSAGE_DATA:pos]))
    if pos != end:
        raise Irregular('chunk records overrun the chunk')


def load_raw(bag: Path, select: _Select) -> tuple[dict[str, str], dict[str, RawTopic]]:
    """Each topic's type, and the raw messages of the topics that ``select`` picks.

    Parameters
    ----------
    bag : pathlib.Path
        A rosbag2 directory or a lone ``.mcap`` file, already resolved.
    select : callable
        From the bag's {topic: type} to the topics wanted.

    Returns
    -------
    types : dict of str to str
        Topic to message type.
    topics : dict of str to RawTopic
        The wanted topics present in the bag, messages in log-time order
        (ties in file order, as the ordinary readers give them).

    Raises
    ------
    Irregular
        If the bag is not a plain MCAP bag, or any part of it cannot be read.
    """
    out: dict[str, list[tuple[int, bytes]]] = {}
    schemas: dict[str, McapSchema | None] = {}
    try:
        if bag.is_dir():
            files, types = _rosbag2_files(bag)
            wanted = set(select(types))
        else:
            files, types, wanted = [bag], {}, None
        for path in files:
            found = _file_messages(path, wanted if wanted is not None else select, out,
                                   schemas)
            if wanted is None:
                types = found  # a lone file: its summary holds the types
    except Irregular:
        raise
    except Exception as err:  # damage of any kind: the ordinary reader names it
        raise Irregular(f'{type(err).__name__}: {err}') from err
    topics = {}
    for topic, items in out.items():
        if topic not in types:
            continue
        log_ns = np.fromiter((t for t, _ in items), dtype=np.int64, count=len(items))
        order = np.argsort(log_ns, kind='stable')
        data = [items[i][1] for i in order.tolist()]
        topics[topic] = RawTopic(types[topic], log_ns[order], data, schemas.get(topic))
    return types, topics


# -- layouts --------------------------------------------------------------------------------

def _align(offset: int, size: int) -> int:
    """``offset`` (from the message start) rounded up to ``size`` bytes of CDR alignment."""
    return _HEADER + -(-(offset - _HEADER) // size) * size


class _Cursor:
    """Walks a little-endian CDR message, noting which bytes hold numbers."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.pos = _HEADER
        self.free: list[tuple[int, int]] = []  # byte ranges that may differ between messages

    def u32(self) -> int:
        self.pos = _align(self.pos, 4)
        value = int.from_bytes(self.data[self.pos:self.pos + 4], 'little')
        self.pos += 4
        return value

    def string(self) -> bytes:
        size = self.u32()
        if size < 1 or self.pos + size > len(self.data):
            raise Irregular('bad string')
        text = self.data[self.pos:self.pos + size - 1]
        self.pos += size
        return text

    def stamp(self) -> int:
        """A builtin_interfaces/Time; returns its offset."""
        self.pos = _align(self.pos, 4)
        at = self.pos
        self.free.append((at, at + 8))
        self.pos += 8
        return at

    def doubles(self, count: int) -> int:
        """``count`` float64s; returns their offset."""
        if count:
            self.pos = _align(self.pos, 8)
        at = self.pos
        self.free.append((at, at + 8 * count))
        self.pos += 8 * count
        return at

    def double_sequence(self) -> tuple[int, int]:
        """A sequence of float64; returns (offset, count)."""
        count = self.u32()
        return self.doubles(count), count

    def header(self) -> int:
        """A std_msgs/Header; returns the stamp's offset."""
        at = self.stamp()
        self.string()
        return at


@dataclass(frozen=True)
class _Layout:
    """Where the numbers of one message layout lie."""

    length: int
    structure: NDArray[np.bool_]  # bytes that must equal the template's
    stamp: int | None  # offset of the header stamp
    values: dict[str, tuple[int, int]]  # field -> (offset, count) of float64s
    names: tuple[str, ...] = ()


def _layout(data: bytes, msgtype: str) -> _Layout:
    """Parse one message as a template; `Irregular` for what is not plain little-endian CDR."""
    if data[:2] != _CDR_LE:
        raise Irregular('not little-endian CDR')
    cursor = _Cursor(data)
    stamp: int | None = None
    names: tuple[str, ...] = ()
    values: dict[str, tuple[int, int]] = {}
    if msgtype == 'sensor_msgs/msg/JointState':
        stamp = cursor.header()
        names = tuple(cursor.string().decode('utf-8') for _ in range(cursor.u32()))
        for field in ('position', 'velocity', 'effort'):
            values[field] = cursor.double_sequence()
    elif msgtype == 'sensor_msgs/msg/Imu':
        stamp = cursor.header()
        at = cursor.doubles(37)  # orientation 4, covariance 9, angular 3 + 9, linear 3 + 9
        values['linear_acceleration.x'] = (at + 8 * 25, 1)
    elif msgtype == 'geometry_msgs/msg/TwistStamped':
        stamp = cursor.header()
        at = cursor.doubles(6)
        values['twist.linear.x'] = (at, 1)
    elif msgtype == 'std_msgs/msg/Float64':
        values['data'] = (cursor.doubles(1), 1)
    else:
        raise Irregular(msgtype)
    if cursor.pos != len(data):
        raise Irregular('length')
    structure = np.ones(len(data), dtype=bool)
    for lo, hi in cursor.free:
        structure[lo:hi] = False
    return _Layout(len(data), structure, stamp, values, names)


def _attribute(message: Any, path: str) -> Any:
    for part in path.split('.'):
        message = getattr(message, part)
    return message


def _checked(layout: _Layout, topic: RawTopic, i: int) -> bool:
    """Whether the values of template ``i`` read at its offsets equal the decoder's."""
    message: Any = topic.decode(i)
    data = topic.data[i]
    row = np.frombuffer(data, dtype=np.uint8)[None, :]
    if layout.stamp is not None:
        stamp = message.header.stamp
        if int(_stamps(row, layout.stamp)[0]) != stamp.sec * NS_PER_S + stamp.nanosec:
            return False
    if layout.names and tuple(message.name) != layout.names:
        return False
    for field, (at, count) in layout.values.items():
        want = np.asarray(_attribute(message, field), dtype=np.float64).reshape(-1)
        got = _doubles(row, at, count)[0]
        if want.shape != got.shape or want.tobytes() != got.tobytes():
            return False
    return True


def _stamps(rows: NDArray[np.uint8], at: int) -> NDArray[np.int64]:
    sec = np.ascontiguousarray(rows[:, at:at + 4]).view('<i4')[:, 0].astype(np.int64)
    nanosec = np.ascontiguousarray(rows[:, at + 4:at + 8]).view('<u4')[:, 0].astype(np.int64)
    return sec * NS_PER_S + nanosec


def _doubles(rows: NDArray[np.uint8], at: int, count: int) -> NDArray[np.float64]:
    block = np.ascontiguousarray(rows[:, at:at + 8 * count])
    return block.view('<f8').astype(np.float64).reshape(rows.shape[0], count)


# -- columns --------------------------------------------------------------------------------

def _groups(topic: RawTopic) -> tuple[list[tuple[_Layout, NDArray[np.intp], NDArray[np.uint8]]],
                                      NDArray[np.intp]]:
    """Messages grouped by layout: (layout, their indices, their bytes), and the leftovers.

    Leftovers (past `MAX_TEMPLATES`, or whose template is irregular) are for
    the ordinary decoder, in the topic's order.
    """
    lengths = np.fromiter(map(len, topic.data), dtype=np.intp, count=len(topic.data))
    groups = []
    rest: list[NDArray[np.intp]] = []
    templates = 0
    for length in np.unique(lengths).tolist():
        pending = np.flatnonzero(lengths == length)
        rows = np.frombuffer(b''.join([topic.data[i] for i in pending.tolist()]),
                             dtype=np.uint8).reshape(pending.size, length)
        while pending.size:
            if templates >= MAX_TEMPLATES:
                rest.append(pending)
                break
            templates += 1
            template = topic.data[int(pending[0])]
            try:
                layout = _layout(template, topic.msgtype)
                regular = _checked(layout, topic, int(pending[0]))
            except Exception:  # any doubt: this message goes one by one
                regular = False
            if not regular:
                rest.append(pending[:1])
                pending, rows = pending[1:], rows[1:]
                continue
            same = np.all(rows[:, layout.structure] == rows[0, layout.structure], axis=1)
            groups.append((layout, pending[same], rows[same]))
            pending, rows = pending[~same], rows[~same]
    leftover = np.sort(np.concatenate(rest)) if rest else np.zeros(0, dtype=np.intp)
    return groups, leftover


def _header_ns(message: Any) -> int:
    stamp = message.header.stamp
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def scalar_column(topic: RawTopic, field: str, *, stamped: bool = True
                  ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Header stamps (or log times) and one float64 field of every message of a topic.

    Parameters
    ----------
    topic : RawTopic
        Messages of a type with a bulk layout: Imu, TwistStamped or Float64.
    field : str
        A dotted float64 field, e.g. ``'linear_acceleration.x'``.
    stamped : bool, optional
        Header stamps (True, the default), or the log times.

    Returns
    -------
    stamps : ndarray of int64
    values : ndarray of float64
        One entry per message, in the topic's order, equal to the ordinary decoder's.

    Raises
    ------
    Irregular
        If the type has no bulk layout with ``field``.
    """
    n = len(topic.data)
    stamps = topic.log_ns.copy() if not stamped else np.zeros(n, dtype=np.int64)
    values = np.zeros(n, dtype=np.float64)
    groups, leftover = _groups(topic)
    for layout, index, rows in groups:
        if field not in layout.values or (stamped and layout.stamp is None):
            raise Irregular(field)
        if stamped:
            assert layout.stamp is not None
            stamps[index] = _stamps(rows, layout.stamp)
        values[index] = _doubles(rows, *layout.values[field])[:, 0]
    for i in leftover.tolist():
        message = topic.decode(i)
        if stamped:
            stamps[i] = _header_ns(message)
        values[i] = float(_attribute(message, field))
    return stamps, values


def joint_columns(topic: RawTopic, field: str, wanted: Sequence[str] | None
                  ) -> tuple[tuple[str, ...], NDArray[np.int64], NDArray[np.float64]]:
    """Stamps and ``field`` of JointStates, columns by name, as the per-message rule has it.

    A message that lacks one of the names (or its value) is left out; a name
    that repeats takes its last position, as a dict of the message's names.

    Parameters
    ----------
    topic : RawTopic
        sensor_msgs/msg/JointState messages; none is an empty result.
    field : str
        ``'velocity'`` or ``'effort'`` (or ``'position'``).
    wanted : sequence of str or None
        The names, in column order; None: those of the first message.

    Returns
    -------
    names : tuple of str
        The columns' names.
    stamps : ndarray of int64, shape (m,)
        Header stamps of the messages kept, in the topic's order.
    rows : ndarray of float64, shape (m, len(names))
        Their values.

    Raises
    ------
    Irregular
        If the topic is not of JointState.
    """
    if topic.msgtype != 'sensor_msgs/msg/JointState':
        raise Irregular(topic.msgtype)
    n = len(topic.data)
    groups, leftover = _groups(topic)
    messages = {i: topic.decode(i) for i in leftover.tolist()}
    if wanted is None:
        if n == 0:
            return (), np.zeros(0, dtype=np.int64), np.zeros((0, 0))
        first = messages.get(0)
        wanted = tuple(first.name) if first is not None else next(
            layout.names for layout, index, _ in groups if index.size and index[0] == 0)
    names = tuple(wanted)
    stamps = np.zeros(n, dtype=np.int64)
    rows = np.zeros((n, len(names)), dtype=np.float64)
    keep = np.zeros(n, dtype=bool)

    def pick(message_names: Sequence[str], count: int) -> list[int] | None:
        column = {name: j for j, name in enumerate(message_names) if j < count}
        return [column[name] for name in names] if all(name in column for name in names) \
            else None

    for layout, index, block in groups:
        at, count = layout.values[field]
        chosen = pick(layout.names, count)
        if chosen is None:
            continue
        assert layout.stamp is not None
        stamps[index] = _stamps(block, layout.stamp)
        rows[index] = _doubles(block, at, count)[:, chosen]
        keep[index] = True
    for i, message in messages.items():
        value = list(getattr(message, field))
        chosen = pick(list(message.name), len(value))
        if chosen is not None:
            stamps[i] = _header_ns(message)
            rows[i] = [value[j] for j in chosen]
            keep[i] = True
    return names, stamps[keep], rows[keep]
