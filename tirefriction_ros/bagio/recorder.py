"""Record already-serialized messages to a rosbag2 MCAP directory as they arrive."""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, cast

from tirefriction_ros.bagio.errors import BagFormatError
from tirefriction_ros.bagio.typestore import make_typestore
from tirefriction_ros.bagio.writer import _open_writer, seal_chunks

if TYPE_CHECKING:
    from types import TracebackType
    from typing import Self

    from rosbags.interfaces import Connection
    from rosbags.rosbag2.storage_mcap import McapWriter

#: Default MCAP chunk size, bytes; rosbags' own is 1 MiB.
CHUNK_BYTES = 64 * 1024
#: Default longest time a written message waits in memory before its chunk goes to disk, s.
FLUSH_PERIOD_S = 0.5


class BagRecorder:
    """A new rosbag2 (MCAP, version 9) bag that takes serialized CDR messages.

    A connection is added the first time a (topic, message type) pair is
    written. A chunk is closed and written to disk (and synced, so it also
    survives a power loss) once it holds ``chunk_bytes``, or once its first
    message is ``flush_period_s`` old: by `write` itself, and by `flush`,
    which a recorder calls on a timer so that a quiet topic is flushed too.
    A writer killed at any moment thus loses at most the last
    ``flush_period_s`` of messages, and `tirefriction_ros.bagio.reindex`
    recovers the rest. `close` writes the summary and ``metadata.yaml`` and
    seals the chunk CRCs (see `tirefriction_ros.bagio.writer.seal_chunks`).

    Parameters
    ----------
    path : pathlib.Path
        Bag directory to create; it must not exist.
    chunk_bytes : int, optional
        Chunk size, bytes; default `CHUNK_BYTES`.
    flush_period_s : float, optional
        Longest time a message stays in memory, s; default `FLUSH_PERIOD_S`.
    sync : bool, optional
        ``os.fsync`` the file at every flush; True by default. Without it a
        flushed chunk survives the death of the process, not of the machine.

    Raises
    ------
    BagFormatError
        If ``path`` exists.
    ValueError
        If ``chunk_bytes`` or ``flush_period_s`` is not positive.

    Examples
    --------
    >>> import tempfile
    >>> store = make_typestore()
    >>> data = store.serialize_cdr(store.types['std_msgs/msg/Float64'](data=0.5),
    ...                            'std_msgs/msg/Float64')
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     with BagRecorder(Path(tmp) / 'bag') as bag:
    ...         bag.write('/mu', 'std_msgs/msg/Float64', data, 1_000)
    ...     bag.message_count
    1
    """

    def __init__(
        self,
        path: Path,
        *,
        chunk_bytes: int = CHUNK_BYTES,
        flush_period_s: float = FLUSH_PERIOD_S,
        sync: bool = True,
    ) -> None:
        if chunk_bytes <= 0:
            msg = f'chunk_bytes must be positive, got {chunk_bytes!r}'
            raise ValueError(msg)
        if not (math.isfinite(flush_period_s) and flush_period_s > 0):
            msg = f'flush_period_s must be a positive number of seconds, got {flush_period_s!r}'
            raise ValueError(msg)
        self.path = Path(path)
        self.chunk_bytes = chunk_bytes
        self.flush_period_s = float(flush_period_s)
        self.sync = sync
        self.message_count = 0
        # steady time of the oldest message not yet on disk; None when there is none
        self._pending_since: float | None = None
        self._store = make_typestore()
        self._connections: dict[tuple[str, str], Connection] = {}
        self._writer = _open_writer(self.path)
        self._writer.open()
        # the magic and header on disk at once: a bag killed before its first chunk is still MCAP
        cast('McapWriter', self._writer.storage).bio.flush()
        self._closed = False

    def add_connection(self, topic: str, msgtype: str) -> Connection:
        """Register ``topic`` with ``msgtype``, once; later calls return the same connection.

        Raises
        ------
        BagFormatError
            If the bag is closed or ``msgtype`` is not in the type store.
        """
        self._check_open()
        key = (topic, msgtype)
        if key in self._connections:
            return self._connections[key]
        if msgtype not in self._store.fielddefs:
            msg = f'cannot record {topic}: message type {msgtype!r} is not in the type store'
            raise BagFormatError(msg)
        connection = self._writer.add_connection(topic, msgtype, typestore=self._store)
        self._connections[key] = connection
        return connection

    def write(self, topic: str, msgtype: str, data: bytes, stamp_ns: int) -> None:
        """Append one serialized message.

        Parameters
        ----------
        topic : str
            Topic name.
        msgtype : str
            Message type, e.g. ``'sensor_msgs/msg/JointState'``.
        data : bytes
            The CDR-serialized message, as rclpy delivers it with ``raw=True``.
        stamp_ns : int
            Log time, ns.

        Raises
        ------
        BagFormatError
            If the bag is closed or ``msgtype`` is not in the type store.
        ValueError
            If ``stamp_ns`` is negative.
        """
        if stamp_ns < 0:
            msg = f'stamp_ns must be >= 0, got {stamp_ns!r}'
            raise ValueError(msg)
        connection = self.add_connection(topic, msgtype)
        self._writer.write(connection, int(stamp_ns), data)
        self.message_count += 1
        now = time.monotonic()
        if self._pending_since is None:
            self._pending_since = now
        storage = cast('McapWriter', self._writer.storage)
        if (storage.chunk.bio.tell() >= self.chunk_bytes
                or now - self._pending_since >= self.flush_period_s):
            self.flush()

    def flush(self) -> None:
        """Close the pending chunk, if it holds a message, and put it on disk.

        Raises
        ------
        BagFormatError
            If the bag is closed.
        """
        self._check_open()
        storage = cast('McapWriter', self._writer.storage)
        if not storage.chunk.msgs:
            return
        # rosbags closes a chunk by itself at 1 MiB, which is flushed here too
        storage.close_chunk()
        storage.bio.flush()
        if self.sync:
            os.fsync(storage.bio.fileno())
        self._pending_since = None

    def _check_open(self) -> None:
        if self._closed:
            msg = f'bag {str(self.path)!r} is closed'
            raise BagFormatError(msg)

    def close(self) -> None:
        """Finish the bag: last chunk, summary, ``metadata.yaml``, chunk CRCs. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self._writer.close()
        seal_chunks(self.path / f'{self.path.name}.mcap')

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
