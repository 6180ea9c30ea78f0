"""sensor_msgs/JointState as CDR bytes, read and written without Python message objects.

rclpy turns every message it takes into a Python object, field by field and
with a type check per element, and back again when it publishes one. On the
hot path of the composed pipeline that costs more than the science, so the
wheel-speed subscription takes the serialised bytes (``raw=True``) and
`read_joint_state` picks out the fields it needs, and the slip curve is
written into a preallocated buffer by `JointStateWriter` and published as
bytes. Both follow the plain CDR (XCDR1) layout that rmw_fastrtps and
rmw_cyclonedds use; any other encapsulation is handed to rclpy's own
deserialiser, so a message is read the same whatever its encoding.

Layout, after the 4-byte encapsulation header (offsets count from its end;
each primitive is aligned to its size, a sequence's elements only when it is
not empty): ``header.stamp`` (int32 sec, uint32 nanosec), ``header.frame_id``
(uint32 length with the NUL, the bytes, NUL), ``name`` (uint32 count, then
each string so), then ``position``, ``velocity`` and ``effort`` (uint32
count, float64 each).
"""

from __future__ import annotations

import struct
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from tirefriction_ros.interfaces import ns_to_stamp

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import NDArray

#: The encapsulation header of little-endian plain CDR.
CDR_LE = b'\x00\x01\x00\x00'
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')


class JointStateFields(NamedTuple):
    """The fields of one JointState message that the estimator reads."""

    sec: int
    nanosec: int
    frame_id: str
    name: Sequence[str]
    position: Sequence[float]
    velocity: Sequence[float]
    effort: Sequence[float]


def _align(offset: int, size: int) -> int:
    return (offset + size - 1) & -size


def read_joint_state(data: bytes) -> JointStateFields:
    """The fields of a serialised JointState; another encoding goes through rclpy.

    Raises
    ------
    struct.error, ValueError, UnicodeDecodeError
        If the bytes are not a whole JointState.
    """
    if data[:2] != CDR_LE[:2]:
        return _read_with_rclpy(data)
    body = memoryview(data)[4:]
    sec, nanosec = _STAMP.unpack_from(body, 0)
    size = _U32.unpack_from(body, 8)[0]
    frame_id = _text(body, 12, size)
    # (offset + 3) & -4 aligns to 4 bytes, (offset + 7) & -8 to 8
    offset = (12 + size + 3) & -4
    count = _U32.unpack_from(body, offset)[0]
    offset += 4
    names = []
    for _ in range(count):
        offset = (offset + 3) & -4
        size = _U32.unpack_from(body, offset)[0]
        names.append(_text(body, offset + 4, size))
        offset += 4 + size
    arrays: list[tuple[float, ...]] = []
    for _ in range(3):
        offset = (offset + 3) & -4
        count = _U32.unpack_from(body, offset)[0]
        offset += 4
        if count:
            offset = (offset + 7) & -8
            arrays.append(struct.unpack_from(f'<{count}d', body, offset))
            offset += 8 * count
        else:
            arrays.append(())
    return JointStateFields(sec, nanosec, frame_id, names, *arrays)


def _text(body: memoryview, offset: int, size: int) -> str:
    """A CDR string of ``size`` bytes with its NUL at ``offset``."""
    if size < 1 or offset + size > len(body):
        msg = f'a string of {size} bytes at {offset} does not fit in {len(body)} bytes'
        raise ValueError(msg)
    return str(body[offset:offset + size - 1], 'utf-8')


def _read_with_rclpy(data: bytes) -> JointStateFields:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    msg = deserialize_message(data, JointState)
    stamp = msg.header.stamp
    return JointStateFields(stamp.sec, stamp.nanosec, msg.header.frame_id, list(msg.name),
                            msg.position, msg.velocity, msg.effort)


class JointStateWriter:
    """Serialise JointState messages of fixed names, frame and array length, into one buffer.

    Parameters
    ----------
    names : sequence of str
        The ``name`` field; each of ``position``, ``velocity`` and ``effort``
        holds as many values.
    frame_id : str, optional
        The ``header.frame_id``. Default ''.

    Examples
    --------
    >>> w = JointStateWriter(['a', 'b'])
    >>> data = w.write(1_500_000_000, [0.1, 0.2], [1.0, 2.0], [3.0, 4.0])
    >>> read_joint_state(data).velocity
    (1.0, 2.0)
    """

    def __init__(self, names: Sequence[str], frame_id: str = '') -> None:
        self.names = tuple(names)
        self.frame_id = frame_id
        n = len(self.names)
        head = bytearray(_STAMP.size)
        head += _string(frame_id)
        head += bytes(_align(len(head), 4) - len(head))
        head += _U32.pack(n)
        for name in self.names:
            head += bytes(_align(len(head), 4) - len(head))
            head += _string(name)
        offsets = []
        for _ in range(3):
            head += bytes(_align(len(head), 4) - len(head))
            head += _U32.pack(n)
            if n:
                head += bytes(_align(len(head), 8) - len(head))
            offsets.append(len(head))
            head += bytes(8 * n)
        self._buffer = bytearray(CDR_LE) + head
        # writable views of the three arrays in the buffer
        self._arrays = [np.frombuffer(self._buffer, dtype='<f8', count=n, offset=4 + o)
                        for o in offsets]

    def write(self, stamp_ns: int, position: NDArray[np.float64] | Sequence[float],
              velocity: NDArray[np.float64] | Sequence[float],
              effort: NDArray[np.float64] | Sequence[float]) -> bytes:
        """The serialised message: stamp in ns, then the three arrays; a new bytes object."""
        sec, nanosec = ns_to_stamp(stamp_ns)
        _STAMP.pack_into(self._buffer, 4, sec, nanosec)
        arrays = self._arrays
        arrays[0][:] = position
        arrays[1][:] = velocity
        arrays[2][:] = effort
        return bytes(self._buffer)


def _string(text: str) -> bytes:
    raw = text.encode('utf-8') + b'\x00'
    return _U32.pack(len(raw)) + raw
