"""The CDR reader and writer of JointState agree with rclpy's serialisation."""

from __future__ import annotations

import math
import random
import struct

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from tirefriction_ros.nodes.cdr import JointStateWriter, read_joint_state

NAMES = [[], ['a'], ['wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr'], ['ab', 'c', 'defgh'],
         ['räd', '', 'x' * 13]]


def message(rng: random.Random, names: list[str], frame_id: str) -> JointState:
    msg = JointState(name=names)
    msg.header.frame_id = frame_id
    msg.header.stamp.sec = rng.randrange(-2**31, 2**31)
    msg.header.stamp.nanosec = rng.randrange(10**9)
    for field in ('position', 'velocity', 'effort'):
        n = rng.choice([0, len(names), rng.randrange(6)])
        setattr(msg, field, [rng.choice([rng.uniform(-1e3, 1e3), math.inf, -0.0, 1e-300])
                             for _ in range(n)])
    return msg


@pytest.mark.parametrize('frame_id', ['', 'b', 'base_link', 'ünï'])
def test_read_equals_rclpy(frame_id: str) -> None:
    rng = random.Random(7)
    for names in NAMES:
        for _ in range(20):
            msg = message(rng, names, frame_id)
            fields = read_joint_state(serialize_message(msg))
            assert (fields.sec, fields.nanosec) == (msg.header.stamp.sec, msg.header.stamp.nanosec)
            assert fields.frame_id == frame_id
            assert list(fields.name) == names
            for field in ('position', 'velocity', 'effort'):
                assert list(getattr(fields, field)) == list(getattr(msg, field)), field


def test_truncated_bytes_raise() -> None:
    data = serialize_message(message(random.Random(1), NAMES[2], 'f'))
    for end in range(4, len(data) - 8, 3):
        with pytest.raises((struct.error, ValueError)):
            read_joint_state(data[:end])


@pytest.mark.parametrize('names', NAMES[1:])
def test_written_bytes_read_back_by_rclpy(names: list[str]) -> None:
    rng = random.Random(3)
    writer = JointStateWriter(names, 'frame')
    for _ in range(10):
        stamp_ns = rng.randrange(0, 2**31 * 10**9)
        arrays = [[rng.uniform(-5.0, 5.0) for _ in names] for _ in range(3)]
        msg = deserialize_message(writer.write(stamp_ns, *arrays), JointState)
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == stamp_ns
        assert msg.header.frame_id == 'frame'
        assert list(msg.name) == names
        assert [list(msg.position), list(msg.velocity), list(msg.effort)] == arrays
