"""Record already-serialized messages to a rosbag2 MCAP directory as they arrive."""

from __future__ import annotations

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


class BagRecorder:
    """A new rosbag2 (MCAP, version 9) bag that takes serialized CDR messages.

    A connection is added the first time a (topic, message type) pair is
    written. Chunks are closed and written to disk once they hold
    ``chunk_bytes``, so little is buffered in memory; `close` writes the
    summary and ``metadata.yaml`` and seals the chunk CRCs (see
    `tirefriction_ros.bagio.writer.seal_chunks`).

    Parameters
    ----------
    path : pathlib.Path
        Bag directory to create; it must not exist.
    chunk_bytes : int, optional
        Chunk size, bytes; default `CHUNK_BYTES`.

    Raises
    ------
    BagFormatError
        If ``path`` exists.
    ValueError
        If ``chunk_bytes`` is not positive.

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

    def __init__(self, path: Path, *, chunk_bytes: int = CHUNK_BYTES) -> None:
        if chunk_bytes <= 0:
            msg = f'chunk_bytes must be positive, got {chunk_bytes!r}'
            raise ValueError(msg)
        self.path = Path(path)
        self.chunk_bytes = chunk_bytes
        self.message_count = 0
        self._store = make_typestore()
        self._connections: dict[tuple[str, str], Connection] = {}
        self._writer = _open_writer(self.path)
        self._writer.open()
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
        storage = cast('McapWriter', self._writer.storage)
        if storage.chunk.bio.tell() >= self.chunk_bytes:
            storage.close_chunk()
            storage.bio.flush()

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
