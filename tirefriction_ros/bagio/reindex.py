"""Recover a bag whose writer died, as ``ros2 bag reindex`` does.

A writer killed by SIGKILL or a power loss leaves an MCAP file without its
summary and footer, and a rosbag2 directory without ``metadata.yaml``. The
data section up to the last complete record is intact: `reindex` reads it
with ``mcap``'s stream reader, keeps every complete chunk (and every
complete record written outside chunks), drops the torn tail, and writes the
kept messages as a fresh bag through the same writer as every other bag of
the project (`tirefriction_ros.bagio.writer`), so that the summary, the
chunk CRCs and ``metadata.yaml`` are exactly those of a bag closed normally.

The original file is kept beside the new one as ``NAME.mcap.bak`` (a hard
link where the file system allows it, else a copy), and the new file takes
its place with an atomic rename: at every moment ``NAME.mcap`` holds either
the old file or the complete new one.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mcap.records import Channel, Chunk, DataEnd, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

from tirefriction_ros.bagio.errors import BagFormatError
from tirefriction_ros.bagio.writer import _open_writer, seal_chunks

if TYPE_CHECKING:
    from collections.abc import Iterator

    from rosbags.interfaces import Connection
    from rosbags.rosbag2 import Writer

_MAGIC = b'\x89MCAP0\r\n'
_OP_MESSAGE = 0x05
_OP_CHUNK = 0x06
# a Chunk record: opcode (1), length (8), start and end time (8 + 8), uncompressed
# size (8) and CRC (4), then the compression string (4 + n) and the records' length (8)
_CHUNK_FIXED = 1 + 8 + 8 + 8 + 8 + 4
_IDL_SEPARATOR = '=' * 80 + '\n'
#: How much of a torn tail is read to count the messages in it, bytes.
_TAIL_BYTES = 64 * 2**20


@dataclass
class ReindexReport:
    """What `reindex` kept of a bag and what it lost.

    Attributes
    ----------
    path : pathlib.Path
        The repaired ``.mcap`` file.
    backup : pathlib.Path or None
        The original file, renamed; None for `salvage` alone.
    messages : int
        Messages kept.
    chunks : int
        Complete chunks kept.
    kept_bytes : int
        Bytes of the original file up to the end of the last complete record
        kept, bytes.
    lost_bytes : int
        Bytes of the original data section dropped after it (the torn tail),
        bytes.
    lost_messages : int
        Complete message records seen in the torn tail, which were dropped
        with it: a lower bound, since a torn compressed chunk cannot be read.
    torn : str
        Why reading stopped before the end of the data section; empty when
        the data section was complete.
    topics : dict of str to int
        Messages kept per topic.
    """

    path: Path
    backup: Path | None = None
    messages: int = 0
    chunks: int = 0
    kept_bytes: int = 0
    lost_bytes: int = 0
    lost_messages: int = 0
    torn: str = ''
    topics: dict[str, int] = field(default_factory=dict)

    def lines(self) -> list[str]:
        """The report for a person, a few lines."""
        topics = ', '.join(f'{t} {n}' for t, n in sorted(self.topics.items())) or 'none'
        lines = [
            f'reindexed {self.path}: kept {self.messages} messages in {self.chunks} chunks '
            f'({self.kept_bytes} bytes)',
            f'  topics: {topics}',
        ]
        if self.lost_bytes:
            lines.append(
                f'  lost: the torn tail, {self.lost_bytes} bytes, {self.lost_messages} complete '
                f'messages in it ({self.torn})'
            )
        else:
            lines.append(f"  lost: nothing ({self.torn or 'the data section was complete'})")
        if self.backup is not None:
            lines.append(f'  original kept as {self.backup}')
        return lines


def _rihs01(schema: Schema) -> str:
    """The RIHS01 type hash of a schema's definition (what ``metadata.yaml`` holds)."""
    text = schema.data.decode('utf-8')
    store = get_typestore(Stores.EMPTY)
    if schema.encoding == 'ros2msg':
        store.register(get_types_from_msg(text, schema.name))
    else:
        for definition in text.split(_IDL_SEPARATOR)[1:]:
            _, idl = definition.split('\n', 1)
            store.register(get_types_from_idl(idl))
    return store.hash_rihs01(schema.name)


def _tail_messages(tail: bytes) -> int:
    """Complete message records in a torn tail: those of an uncompressed torn chunk."""
    if not tail or tail[0] != _OP_CHUNK or len(tail) < _CHUNK_FIXED + 4:
        return 0
    compression = int.from_bytes(tail[_CHUNK_FIXED:_CHUNK_FIXED + 4], 'little')
    if compression:
        return 0  # a compressed fragment cannot be read
    offset, count = _CHUNK_FIXED + 4 + 8, 0
    while offset + 9 <= len(tail):
        length = int.from_bytes(tail[offset + 1:offset + 9], 'little')
        if offset + 9 + length > len(tail):
            break
        count += tail[offset] == _OP_MESSAGE
        offset += 9 + length
    return count


class _Salvage:
    """Copy the complete records of a torn MCAP file into a new rosbag2 writer."""

    def __init__(self, writer: Writer, report: ReindexReport) -> None:
        self.writer = writer
        self.report = report
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, tuple[Channel, Connection | None]] = {}
        # channels that differ only in id share one connection, which rosbags adds only once
        self._connections: dict[tuple[str, str, str, str], Connection] = {}

    def add(self, record: Any) -> None:
        """Take one top-level record, or one record from inside a chunk."""
        if isinstance(record, Schema):
            self.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel) and record.id not in self.channels:
            self.channels[record.id] = (record, self._connection(record))
        elif isinstance(record, Message):
            channel, connection = self.channels.get(record.channel_id, (None, None))
            if channel is None or connection is None:
                return  # a channel never declared, or not a ROS 2 topic
            self.writer.write(connection, record.log_time, record.data)
            self.report.messages += 1
            self.report.topics[channel.topic] = self.report.topics.get(channel.topic, 0) + 1

    def _connection(self, channel: Channel) -> Connection | None:
        schema = self.schemas.get(channel.schema_id)
        if schema is None or schema.encoding not in {'ros2msg', 'ros2idl'}:
            return None
        qos = channel.metadata.get('offered_qos_profiles', '')
        key = (channel.topic, schema.name, channel.message_encoding, qos)
        if key not in self._connections:
            self._connections[key] = self.writer.add_connection(
                channel.topic,
                schema.name,
                msgdef=schema.data.decode('utf-8'),
                rihs01=_rihs01(schema),
                serialization_format=channel.message_encoding,
                offered_qos_profiles=parse_qos(qos),
            )
        return self._connections[key]


def _records(stream: Any, size: int) -> Iterator[tuple[Any, int]]:
    """Yield each complete top-level record of an MCAP stream with the offset of its end.

    Raises whatever the stream reader raises where the file is torn or damaged.
    """
    reader = StreamReader(stream, emit_chunks=True, validate_crcs=True,
                          record_size_limit=max(size, 1))
    for record in reader.records:
        # the reader has consumed the record (and its padding) when it yields it
        yield record, stream.tell()


def salvage(mcap_path: Path, out: Path) -> ReindexReport:
    """Write the complete records of a possibly torn MCAP file as a new rosbag2 bag.

    Parameters
    ----------
    mcap_path : pathlib.Path
        The MCAP file to read; it is not changed.
    out : pathlib.Path
        The bag directory to create; it must not exist. It receives
        ``<out.name>.mcap`` and ``metadata.yaml``.

    Returns
    -------
    ReindexReport
        What was kept and lost; its ``path`` is the new ``.mcap`` file.

    Raises
    ------
    BagFormatError
        If ``mcap_path`` cannot be read, does not begin with the MCAP magic,
        holds a schema whose definition cannot be parsed, or ``out`` exists.

    Notes
    -----
    Records are taken in file order until the first one that is incomplete
    or damaged (a short read, a chunk whose CRC does not match, a record
    that does not parse) or the end of the data section; what is kept is
    always a prefix of what was written.
    """
    try:
        stream = mcap_path.open('rb')
    except OSError as err:
        msg = f'cannot read bag file {str(mcap_path)!r}: {err.strerror}'
        raise BagFormatError(msg) from None
    with stream:
        size = os.fstat(stream.fileno()).st_size
        if stream.read(len(_MAGIC)) != _MAGIC:
            msg = f'bag file {str(mcap_path)!r} is not an MCAP file (no MCAP magic)'
            raise BagFormatError(msg)
        stream.seek(0)
        report = ReindexReport(out / f'{out.name}.mcap')
        writer = _open_writer(out)
        writer.open()
        copy = _Salvage(writer, report)
        end = len(_MAGIC)
        records = _records(stream, size)
        try:
            while True:
                try:
                    record, next_end = next(records)
                    inner = breakup_chunk(record, True) if isinstance(record, Chunk) else [record]
                except StopIteration:
                    break
                except Exception as err:  # any damage ends the kept prefix
                    report.torn = f'{type(err).__name__} at byte {end}: {err}'.rstrip(': ')
                    break
                if isinstance(record, DataEnd):
                    end = size
                    break
                for item in inner:
                    copy.add(item)
                report.chunks += isinstance(record, Chunk)
                end = next_end
            writer.close()
            seal_chunks(report.path)
        except Exception as err:
            writer.abort()
            msg = f'cannot rebuild {str(mcap_path)!r}: {type(err).__name__}: {err}'
            raise BagFormatError(msg) from None
        if end < size:
            stream.seek(end)
            report.lost_messages = _tail_messages(stream.read(_TAIL_BYTES))
    report.kept_bytes = min(end, size)
    report.lost_bytes = size - report.kept_bytes
    if report.torn.startswith('EndOfFile') and report.lost_bytes == 0:
        report.torn = 'the file ends without its data-end record'
    return report


def _bag_file(bag: Path) -> Path:
    """The one ``.mcap`` file of a bag directory, or ``bag`` itself."""
    if not bag.exists():
        msg = f'bag {str(bag)!r} does not exist'
        raise BagFormatError(msg)
    if not bag.is_dir():
        if bag.suffix != '.mcap':
            msg = f'bag {str(bag)!r} is neither a rosbag2 directory nor an .mcap file'
            raise BagFormatError(msg)
        return bag
    files = sorted(bag.glob('*.mcap'))
    if len(files) != 1:
        msg = (f'bag {str(bag)!r} must hold exactly one .mcap file to reindex, '
               f'found {[f.name for f in files]!r}')
        raise BagFormatError(msg)
    return files[0]


def _backup_path(path: Path) -> Path:
    """Where ``path`` is kept: ``path.bak``, which must not exist yet."""
    backup = path.with_name(f'{path.name}.bak')
    if backup.exists():
        msg = f'{str(backup)!r} exists already; move it away before reindexing again'
        raise BagFormatError(msg)
    return backup


def _backup(path: Path) -> Path:
    """Keep ``path`` as ``path.bak``, in place (hard link, else copy)."""
    backup = _backup_path(path)
    try:
        os.link(path, backup)
    except OSError:
        shutil.copy2(path, backup)
    return backup


def reindex(bag: Path) -> ReindexReport:
    """Rebuild the MCAP summary and ``metadata.yaml`` of a bag whose writer died.

    Parameters
    ----------
    bag : pathlib.Path
        A rosbag2 directory holding one ``.mcap`` file (``metadata.yaml`` is
        rebuilt), or a lone ``.mcap`` file (only the file is rebuilt).

    Returns
    -------
    ReindexReport
        What was kept and lost, and where the original went.

    Raises
    ------
    BagFormatError
        If the bag is missing, has no or several ``.mcap`` files, is not
        MCAP, or a backup (``.bak``) of an earlier reindex is in the way.

    Notes
    -----
    The original ``NAME.mcap`` is kept as ``NAME.mcap.bak`` and an earlier
    ``metadata.yaml`` as ``metadata.yaml.bak``; the new files replace the old
    ones by atomic renames.
    """
    bag = Path(bag)
    mcap_path = _bag_file(bag)
    metadata = bag / 'metadata.yaml' if bag.is_dir() else None
    for path in (mcap_path, metadata):
        if path is not None:
            _backup_path(path)  # fail before any work if a backup is in the way
    scratch = Path(tempfile.mkdtemp(prefix='.reindex-', dir=mcap_path.parent))
    try:
        # the directory is named after the file, so metadata.yaml names the file rightly
        report = salvage(mcap_path, scratch / mcap_path.stem)
        report.backup = _backup(mcap_path)
        report.path.replace(mcap_path)
        report.path = mcap_path
        if metadata is not None:
            if metadata.exists():
                _backup(metadata)
            (scratch / mcap_path.stem / 'metadata.yaml').replace(metadata)
    finally:
        with contextlib.suppress(OSError):
            shutil.rmtree(scratch)
    return report
