"""Stream a bag's serialized messages in log-time order, for replay."""

from __future__ import annotations

import contextlib
from typing import TYPE_CHECKING

from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from tirefriction_ros.bagio.errors import BagFormatError
from tirefriction_ros.bagio.reader import resolve_bag
from tirefriction_ros.bagio.typestore import make_typestore

if TYPE_CHECKING:
    from collections.abc import Iterator
    from pathlib import Path


def _corrupt(bag: Path, err: Exception) -> BagFormatError:
    msg = f'bag {str(bag)!r} is corrupt or truncated: {type(err).__name__}: {err}'
    return BagFormatError(msg)


class BagStream(contextlib.AbstractContextManager['BagStream']):
    """The serialized messages of a bag, in log-time order.

    A rosbag2 directory is read with rosbags, a lone ``.mcap`` file with
    ``mcap``; both check the chunk CRCs.

    Parameters
    ----------
    path : pathlib.Path
        A rosbag2 directory or a lone ``.mcap`` file.

    Attributes
    ----------
    topics : dict of str to str
        Topic name to message type.
    message_count : int
        Messages in the bag.

    Raises
    ------
    BagFormatError
        If the bag is missing, corrupt or truncated (also while iterating).
    """

    def __init__(self, path: Path) -> None:
        self.path = resolve_bag(path)
        self._stack = contextlib.ExitStack()
        try:
            self._messages = self._open()
        except Exception as err:
            self._stack.close()
            raise _corrupt(self.path, err) from err

    def _open(self) -> Iterator[tuple[str, int, bytes]]:
        if self.path.is_dir():
            reader = self._stack.enter_context(
                AnyReader([self.path], default_typestore=make_typestore())
            )
            self.topics = {c.topic: c.msgtype for c in reader.connections}
            self.message_count = reader.message_count
            return ((c.topic, t, bytes(data)) for c, t, data in reader.messages())
        stream = self._stack.enter_context(self.path.open('rb'))
        mcap = make_reader(stream, validate_crcs=True)
        summary = mcap.get_summary()
        if summary is None:
            msg = 'no summary section (its writer died? `tirefriction reindex` rebuilds it)'
            raise ValueError(msg)
        self.topics = {
            c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()
        }
        stats = summary.statistics
        self.message_count = stats.message_count if stats is not None else 0
        return (
            (channel.topic, m.log_time, bytes(m.data))
            for _, channel, m in mcap.iter_messages(log_time_order=True)
        )

    def messages(self) -> Iterator[tuple[str, int, bytes]]:
        """Yield (topic, log time in ns, serialized message) in log-time order."""
        try:
            yield from self._messages
        except Exception as err:
            raise _corrupt(self.path, err) from err

    def __exit__(self, *exc_info: object) -> None:
        self._stack.close()
