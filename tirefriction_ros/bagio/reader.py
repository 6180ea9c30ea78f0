"""Read drives and estimates from rosbag2 directories or lone MCAP files."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from tirefriction_ros.bagio.errors import BagFormatError
from tirefriction_ros.bagio.foreign import load_wheel_mappings, to_joint_states
from tirefriction_ros.bagio.typestore import make_typestore
from tirefriction_ros.bagio.writer import RoadEstimateRecord
from tirefriction_ros.core.recording import VehicleRecording
from tirefriction_ros.interfaces import (
    ESTIMATE_RECORD_TOPIC,
    IMU_TOPIC,
    JOINT_STATE,
    REFERENCE_SPEED_TOPIC,
    ROAD_ESTIMATE_STATUS,
    ROAD_ESTIMATE_TOPIC,
    TRUTH_MU_MAX_TOPIC,
    WHEEL_SPEEDS_TOPIC,
    stamp_to_ns,
)

if TYPE_CHECKING:
    from collections.abc import Collection, Sequence

    from numpy.typing import NDArray

_RECORDING_TOPICS = (WHEEL_SPEEDS_TOPIC, IMU_TOPIC, REFERENCE_SPEED_TOPIC, TRUTH_MU_MAX_TOPIC)


def resolve_bag(path: Path) -> Path:
    """Check that ``path`` is a readable kind of bag.

    Parameters
    ----------
    path : pathlib.Path
        A rosbag2 directory (with ``metadata.yaml``) or a single ``.mcap`` file.

    Returns
    -------
    pathlib.Path
        ``path`` itself.

    Raises
    ------
    BagFormatError
        If ``path`` does not exist, is a directory without ``metadata.yaml``,
        or is a file that is not ``.mcap``.
    """
    path = Path(path)
    if not path.exists():
        msg = f'bag {str(path)!r} does not exist'
        raise BagFormatError(msg)
    if path.is_dir():
        if not (path / 'metadata.yaml').is_file():
            msg = f'bag {str(path)!r} is a directory without metadata.yaml, not a rosbag2 bag'
            raise BagFormatError(msg)
    elif path.suffix != '.mcap':
        msg = f'bag {str(path)!r} is neither a rosbag2 directory nor an .mcap file'
        raise BagFormatError(msg)
    return path


def _load_rosbag2(bag: Path, topics: Collection[str]) -> tuple[dict[str, str], list[Any]]:
    with AnyReader([bag], default_typestore=make_typestore()) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        wanted = [c for c in reader.connections if c.topic in topics]
        messages = [
            (c.topic, log_ns, reader.deserialize(raw, c.msgtype))
            for c, log_ns, raw in reader.messages(connections=wanted)
        ]
    return types, messages


def _load_mcap(bag: Path, topics: Collection[str]) -> tuple[dict[str, str], list[Any]]:
    with bag.open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()], validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            msg = 'no summary section'
            raise ValueError(msg)
        types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        messages = [
            (channel.topic, message.log_time, decoded)
            for _, channel, message, decoded in reader.iter_decoded_messages(topics=list(topics))
        ]
    return types, messages


def _load(bag: Path, topics: Collection[str]) -> tuple[dict[str, str], list[Any]]:
    """Return each topic's type and the decoded (topic, log time ns, message) of ``topics``.

    A rosbag2 directory is read with rosbags, a lone ``.mcap`` file with
    ``mcap`` (rosbags 0.11 opens only directories); both check the chunk CRCs.
    """
    bag = resolve_bag(bag)
    # the mcap decoder prints what it cannot parse in a damaged schema: keep stderr to one line
    chatter = io.StringIO()
    try:
        with contextlib.redirect_stderr(chatter):
            return _load_rosbag2(bag, topics) if bag.is_dir() else _load_mcap(bag, topics)
    except Exception as err:
        # damage surfaces as any exception of the container or CDR decoders
        detail = ' '.join(f'{type(err).__name__}: {err}'.split())
        msg = f'bag {str(bag)!r} is corrupt or truncated: {detail}'
        raise BagFormatError(msg) from err


def bag_topics(path: Path) -> dict[str, str]:
    """Topics of a bag and their message types.

    Parameters
    ----------
    path : pathlib.Path
        A rosbag2 directory or a lone ``.mcap`` file.

    Returns
    -------
    dict of str to str
        Topic name to message type, e.g. ``'sensor_msgs/msg/JointState'``.

    Raises
    ------
    BagFormatError
        If the bag is missing, corrupt or truncated.
    """
    return _load(path, ())[0]


def _stamp_ns(message: Any) -> int:
    stamp = message.header.stamp
    return stamp_to_ns(stamp.sec, stamp.nanosec)


def _series(stamps: list[int], values: list[Any]) -> tuple[NDArray[np.int64], Any]:
    """Return stamps and values as arrays, sorted by stamp (stable)."""
    stamp_array = np.array(stamps, dtype=np.int64)
    order = np.argsort(stamp_array, kind='stable')
    return stamp_array[order], np.array(values, dtype=np.float64)[order]


def _missing_topic(bag: Path, topic: str, types: dict[str, str], why: str) -> BagFormatError:
    msg = f'bag {str(bag)!r} {why} {topic}; its topics are {sorted(types)!r}'
    return BagFormatError(msg)


def read_recording(path: Path, wheel_names: Sequence[str] | None = None) -> VehicleRecording:
    """Read a drive written by `write_recording`, or recorded from the same topics.

    ``/vehicle/wheel_speeds`` may also hold a foreign wheel report mapped in
    ``config/wheel_speed_mappings.yaml`` (see `tirefriction_ros.bagio.foreign`);
    tick counters become speeds by differencing, stamped at the later message.

    Parameters
    ----------
    path : pathlib.Path
        A rosbag2 directory or a lone ``.mcap`` file.
    wheel_names : sequence of str, optional
        Wheels to read, in the column order wanted; matched by name in each
        JointState. None by default: the names of the first message.
        Messages that lack one of these wheels are skipped.

    Returns
    -------
    VehicleRecording
        Stamps (header stamps, ns) in rising order; wheel speeds in rad/s,
        acceleration in m/s^2, reference speed in m/s; ``truth_mu_max`` is the
        last ``/vehicle/truth/mu_max`` value, or None without that topic.

    Raises
    ------
    BagFormatError
        If the bag is missing, corrupt or truncated, has no wheel-speed
        messages, or none with all of ``wheel_names``, or its wheel speeds
        have a type without a mapping.
    ConfigError
        If the shipped wheel-speed mapping is missing or invalid (foreign
        wheel types only).
    ValueError
        If ``wheel_names`` is empty or repeats a name.
    """
    if wheel_names is not None and (not wheel_names or len(set(wheel_names)) < len(wheel_names)):
        msg = f'wheel_names must be distinct names, got {wheel_names!r}'
        raise ValueError(msg)
    bag = Path(path)
    types, messages = _load(bag, _RECORDING_TOPICS)
    by_topic: dict[str, list[Any]] = {topic: [] for topic in _RECORDING_TOPICS}
    truth_log_ns: list[int] = []
    for topic, log_ns, message in messages:
        by_topic[topic].append(message)
        if topic == TRUTH_MU_MAX_TOPIC:
            truth_log_ns.append(int(log_ns))
    if WHEEL_SPEEDS_TOPIC not in types:
        raise _missing_topic(bag, WHEEL_SPEEDS_TOPIC, types, 'has no topic')
    if types[WHEEL_SPEEDS_TOPIC] != JOINT_STATE:
        # a foreign wheel report: JointStates in rad/s by config/wheel_speed_mappings.yaml
        by_topic[WHEEL_SPEEDS_TOPIC] = to_joint_states(
            load_wheel_mappings(), types[WHEEL_SPEEDS_TOPIC], by_topic[WHEEL_SPEEDS_TOPIC]
        )
    if not by_topic[WHEEL_SPEEDS_TOPIC]:
        raise _missing_topic(bag, WHEEL_SPEEDS_TOPIC, types, 'has no messages on')

    names = tuple(wheel_names or by_topic[WHEEL_SPEEDS_TOPIC][0].name)
    stamps: list[int] = []
    rows: list[list[float]] = []
    for message in by_topic[WHEEL_SPEEDS_TOPIC]:
        velocity = list(message.velocity)
        column = {name: i for i, name in enumerate(message.name) if i < len(velocity)}
        if all(name in column for name in names):
            stamps.append(_stamp_ns(message))
            rows.append([velocity[column[name]] for name in names])
    if not stamps:
        msg = f'bag {str(bag)!r} has no {WHEEL_SPEEDS_TOPIC} message with all of {names!r}'
        raise BagFormatError(msg)
    wheel_stamps, omega = _series(stamps, rows)

    imu = by_topic[IMU_TOPIC]
    imu_stamps, accel = _series([_stamp_ns(m) for m in imu],
                                [m.linear_acceleration.x for m in imu])
    ref = by_topic[REFERENCE_SPEED_TOPIC]
    ref_stamps, speed = _series([_stamp_ns(m) for m in ref], [m.twist.linear.x for m in ref])
    truth = by_topic[TRUTH_MU_MAX_TOPIC]
    # Float64 has no header: the truth is stamped with its log time
    truth_stamps, truth_values = _series(truth_log_ns, [m.data for m in truth])
    return VehicleRecording(
        wheel_names=names,
        wheel_stamps_ns=wheel_stamps,
        omega_radps=omega,
        imu_stamps_ns=imu_stamps,
        imu_accel_mps2=accel,
        ref_stamps_ns=ref_stamps,
        ref_speed_mps=speed,
        truth_mu_max=float(truth[-1].data) if truth else None,
        truth_stamps_ns=truth_stamps,
        truth_series=truth_values,
    )


def read_estimates(path: Path) -> list[RoadEstimateRecord]:
    """Read the ``/tirefriction/evaluation/road_estimate`` records of a bag.

    Parameters
    ----------
    path : pathlib.Path
        A rosbag2 directory or a lone ``.mcap`` file.

    Returns
    -------
    list of RoadEstimateRecord
        In log-time order; empty if the topic has no messages.

    Raises
    ------
    BagFormatError
        If the bag is missing, corrupt or truncated, or has no such topic.
    """
    bag = Path(path)
    types, messages = _load(bag, (ESTIMATE_RECORD_TOPIC,))
    if ESTIMATE_RECORD_TOPIC not in types:
        raise _missing_topic(bag, ESTIMATE_RECORD_TOPIC, types, 'has no topic')
    floats = ('t_start', 't_end', 'mu_cut', 'k', 'delta', 'demand', 'mu_max', 'confidence',
              'truth_mu_max')
    return [
        RoadEstimateRecord(
            stamp_ns=_stamp_ns(m),
            wheel=str(m.wheel),
            surface=str(m.surface),
            **{name: float(getattr(m, name)) for name in floats},
        )
        for _, _, m in messages
    ]




def read_road_estimates(path: Path) -> list[dict[str, str]]:
    """The live decisions recorded in a bag: the values of each road-estimate status.

    Parameters
    ----------
    path : pathlib.Path
        A rosbag2 directory or a lone ``.mcap`` file with ``/tirefriction/road_estimate``.

    Returns
    -------
    list of dict of str to str
        One mapping of key to value per decision, in recorded order; empty if the
        bag has the topic but no decision.

    Raises
    ------
    BagFormatError
        If the bag is missing, corrupt, or has no such topic.
    """
    bag = Path(path)
    types, messages = _load(bag, (ROAD_ESTIMATE_TOPIC,))
    if ROAD_ESTIMATE_TOPIC not in types:
        raise _missing_topic(bag, ROAD_ESTIMATE_TOPIC, types, 'has no topic')
    return [
        {kv.key: kv.value for kv in status.values}
        for _, _, array in messages
        for status in array.status
        if status.name == ROAD_ESTIMATE_STATUS
    ]
