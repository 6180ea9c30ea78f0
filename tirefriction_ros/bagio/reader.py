"""Read drives and estimates from rosbag2 directories or lone MCAP files."""

from __future__ import annotations

import collections.abc
import contextlib
import dataclasses
import io
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from tirefriction_ros.bagio.bulk import (
    Irregular,
    RawTopic,
    joint_columns,
    load_raw,
    scalar_column,
)
from tirefriction_ros.bagio.errors import BagFormatError
from tirefriction_ros.bagio.foreign import load_wheel_mappings, to_joint_states
from tirefriction_ros.bagio.topics import InputTopics, resolve_topics
from tirefriction_ros.bagio.typestore import make_typestore
from tirefriction_ros.bagio.writer import RoadEstimateRecord
from tirefriction_ros.core.errors import TireFrictionError
from tirefriction_ros.core.recording import VehicleRecording
from tirefriction_ros.interfaces import (
    BRAKE_TORQUE_TOPIC,
    ESTIMATE_RECORD_TOPIC,
    REFERENCE_SPEED_TOPIC,
    ROAD_ESTIMATE_STATUS,
    ROAD_ESTIMATE_TOPIC,
    TRUTH_MU_MAX_TOPIC,
    stamp_to_ns,
)

if TYPE_CHECKING:
    from collections.abc import Callable, Collection, Iterator, Mapping, Sequence

    from numpy.typing import NDArray

    from tirefriction_ros.bagio.foreign import WheelMapping

    #: Which topics to decode, chosen from the bag's {topic: type} once it is open.
    _Select = Callable[[dict[str, str]], Collection[str]]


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
            if any(path.glob('*.mcap')):
                msg += ' (its writer died? `tirefriction reindex` rebuilds it)'
            raise BagFormatError(msg)
    elif path.suffix != '.mcap':
        msg = f'bag {str(path)!r} is neither a rosbag2 directory nor an .mcap file'
        raise BagFormatError(msg)
    return path


def _load_rosbag2(bag: Path, select: _Select) -> tuple[dict[str, str], list[Any]]:
    with AnyReader([bag], default_typestore=make_typestore()) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        topics = select(types)
        wanted = [c for c in reader.connections if c.topic in topics]
        # rosbags reads every connection when given none
        messages = [
            (c.topic, log_ns, reader.deserialize(raw, c.msgtype))
            for c, log_ns, raw in reader.messages(connections=wanted)
        ] if wanted else []
    return types, messages


def _load_mcap(bag: Path, select: _Select) -> tuple[dict[str, str], list[Any]]:
    with bag.open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()], validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            msg = 'no summary section (its writer died? `tirefriction reindex` rebuilds it)'
            raise ValueError(msg)
        types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        topics = list(select(types))
        messages = [
            (channel.topic, message.log_time, decoded)
            for _, channel, message, decoded in reader.iter_decoded_messages(topics=topics)
        ] if topics else []
    return types, messages


def _load(
    bag: Path, topics: Collection[str] | _Select
) -> tuple[dict[str, str], list[Any]]:
    """Return each topic's type and the decoded (topic, log time ns, message) of ``topics``.

    ``topics`` may be a function of the bag's {topic: type} that returns
    them. A rosbag2 directory is read with rosbags, a lone ``.mcap`` file with
    ``mcap`` (rosbags 0.11 opens only directories); both check the chunk CRCs.
    """
    bag = resolve_bag(bag)
    select: _Select = topics if callable(topics) else (lambda _types: topics)
    # the mcap decoder prints what it cannot parse in a damaged schema: keep stderr to one line
    chatter = io.StringIO()
    try:
        with contextlib.redirect_stderr(chatter):
            return _load_rosbag2(bag, select) if bag.is_dir() else _load_mcap(bag, select)
    except TireFrictionError:
        raise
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


def _by_name(
    messages: Sequence[Any], names: Sequence[str], field: str
) -> tuple[list[int], list[list[float]]]:
    """Stamps and the ``field`` values of ``names``, in that order, of JointState messages.

    A message that lacks one of the names (or its value) is skipped.
    """
    stamps: list[int] = []
    rows: list[list[float]] = []
    for message in messages:
        values = list(getattr(message, field))
        column = {name: i for i, name in enumerate(message.name) if i < len(values)}
        if all(name in column for name in names):
            stamps.append(_stamp_ns(message))
            rows.append([values[column[name]] for name in names])
    return stamps, rows


def _series(stamps: list[int], values: list[Any]) -> tuple[NDArray[np.int64], Any]:
    """Return stamps and values as arrays, sorted by stamp (stable)."""
    stamp_array = np.array(stamps, dtype=np.int64)
    order = np.argsort(stamp_array, kind='stable')
    return stamp_array[order], np.array(values, dtype=np.float64)[order]


def _missing_topic(bag: Path, topic: str, types: dict[str, str], why: str) -> BagFormatError:
    msg = f'bag {str(bag)!r} {why} {topic}; its topics are {sorted(types)!r}'
    return BagFormatError(msg)


def read_recording(
    path: Path,
    wheel_names: Sequence[str] | None = None,
    *,
    wheel_topic: str | None = None,
    imu_topic: str | None = None,
) -> VehicleRecording:
    """Read a drive written by `write_recording`, or recorded from the same topics.

    The wheel speeds may also be a foreign wheel report mapped in
    ``config/wheel_speed_mappings.yaml`` (see `tirefriction_ros.bagio.foreign`),
    on any topic; tick counters become speeds by differencing, stamped at the
    later message. Which topics hold the wheel speeds and the IMU is decided by
    `tirefriction_ros.bagio.topics.resolve_topics`.

    Parameters
    ----------
    path : pathlib.Path
        A rosbag2 directory or a lone ``.mcap`` file.
    wheel_names : sequence of str, optional
        Wheels to read, in the column order wanted; matched by name in each
        JointState. None by default: the names of the first message.
        Messages that lack one of these wheels are skipped.
    wheel_topic : str, optional
        The wheel-speed topic. None by default: ``/vehicle/wheel_speeds``, or
        else the one topic of a mapped wheel-report type.
    imu_topic : str, optional
        The IMU topic. None by default: ``/vehicle/imu``, or else the one
        topic of type sensor_msgs/msg/Imu, or else none.

    Returns
    -------
    VehicleRecording
        Stamps (header stamps, ns) in rising order; wheel speeds in rad/s,
        acceleration in m/s^2, reference speed in m/s; ``truth_mu_max`` is the
        last ``/vehicle/truth/mu_max`` value, or None without that topic.

    Raises
    ------
    BagFormatError
        If the bag is missing, corrupt or truncated; if its topics cannot be
        resolved (no wheel report, a type without a mapping, two candidates,
        a named topic that is missing); if it has no wheel-speed messages, or
        none with all of ``wheel_names``.
    ConfigError
        If the shipped wheel-speed mapping is missing or invalid.
    ValueError
        If ``wheel_names`` is empty or repeats a name.
    """
    if wheel_names is not None and (not wheel_names or len(set(wheel_names)) < len(wheel_names)):
        msg = f'wheel_names must be distinct names, got {wheel_names!r}'
        raise ValueError(msg)
    bag = Path(path)
    mappings = _LazyMappings()
    with contextlib.suppress(Irregular):
        return _read_bulk(resolve_bag(bag), wheel_names, mappings, wheel_topic=wheel_topic,
                          imu_topic=imu_topic)
    return _read_per_message(bag, wheel_names, mappings, wheel_topic=wheel_topic,
                             imu_topic=imu_topic)


class _LazyMappings(collections.abc.Mapping[str, 'WheelMapping']):
    """`load_wheel_mappings`, read when first asked: a JointState bag never asks.

    Validating the mapping builds the rosbags type store, which costs a
    worker process more start-up than reading a bag in bulk.
    """

    def __init__(self) -> None:
        self._loaded: dict[str, WheelMapping] | None = None

    def _mappings(self) -> dict[str, WheelMapping]:
        if self._loaded is None:
            self._loaded = load_wheel_mappings()
        return self._loaded

    def __getitem__(self, msgtype: str) -> WheelMapping:
        return self._mappings()[msgtype]

    def __iter__(self) -> Iterator[str]:
        return iter(self._mappings())

    def __len__(self) -> int:
        return len(self._mappings())


def _inputs(bag: Path, mappings: Mapping[str, WheelMapping], found: list[InputTopics],
            wheel_topic: str | None, imu_topic: str | None) -> _Select:
    """The topic selection of `read_recording`; it keeps the resolved topics in ``found``."""

    def select(types: dict[str, str]) -> list[str]:
        found.append(resolve_topics(str(bag), types, mappings, wheel_topic=wheel_topic,
                                    imu_topic=imu_topic))
        inputs = found[0]
        return [inputs.wheel, *([inputs.imu] if inputs.imu else []),
                REFERENCE_SPEED_TOPIC, TRUTH_MU_MAX_TOPIC, BRAKE_TORQUE_TOPIC]

    return select


def _read_bulk(
    bag: Path, wheel_names: Sequence[str] | None, mappings: Mapping[str, WheelMapping], *,
    wheel_topic: str | None, imu_topic: str | None,
) -> VehicleRecording:
    """`read_recording` from raw CDR columns (`tirefriction_ros.bagio.bulk`).

    Raises `Irregular` wherever the per-message reader must decide: a foreign
    wheel report, a topic that is missing or empty, any damage or doubt.
    """
    found: list[InputTopics] = []
    try:
        _, raw = load_raw(bag, _inputs(bag, mappings, found, wheel_topic, imu_topic))
    except TireFrictionError as err:
        raise Irregular(str(err)) from err
    inputs = found[0]
    wheels = raw.get(inputs.wheel)
    if wheels is None or not wheels.data:
        raise Irregular(inputs.wheel)
    if inputs.mapping is not None:
        names, wheel_stamps, omega = _foreign_wheels(wheels, wheel_names, mappings,
                                                     inputs.wheel_type)
    else:
        names, wheel_stamps, omega = joint_columns(wheels, 'velocity', wheel_names)
    if not wheel_stamps.size:
        raise Irregular(inputs.wheel)
    empty = RawTopic('', np.zeros(0, dtype=np.int64), [])

    def scalar(topic: str | None, field: str, *, stamped: bool = True
               ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        found = raw.get(topic, empty) if topic is not None else empty
        if not found.data:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.float64)
        return scalar_column(found, field, stamped=stamped)

    imu_stamps, accel = _sorted(*scalar(inputs.imu, 'linear_acceleration.x'))
    ref_stamps, speed = _sorted(*scalar(REFERENCE_SPEED_TOPIC, 'twist.linear.x'))
    truth_log_ns, truth = scalar(TRUTH_MU_MAX_TOPIC, 'data', stamped=False)
    brake = raw.get(BRAKE_TORQUE_TOPIC, empty)
    if brake.data:
        _, brake_stamps, brake_nm = joint_columns(brake, 'effort', names)
    else:
        brake_stamps, brake_nm = np.zeros(0, dtype=np.int64), np.zeros((0, len(names)))
    brake_stamps, brake_nm = _sorted(brake_stamps, brake_nm)
    wheel_stamps, omega = _sorted(wheel_stamps, omega)
    truth_stamps, truth_values = _sorted(truth_log_ns, truth)
    return VehicleRecording(
        wheel_names=names,
        wheel_stamps_ns=wheel_stamps,
        omega_radps=omega,
        imu_stamps_ns=imu_stamps,
        imu_accel_mps2=accel,
        ref_stamps_ns=ref_stamps,
        ref_speed_mps=speed,
        brake_stamps_ns=brake_stamps,
        brake_nm=brake_nm.reshape(-1, len(names)),
        truth_mu_max=float(truth[-1]) if truth.size else None,
        truth_stamps_ns=truth_stamps,
        truth_series=truth_values,
    )


def _foreign_wheels(
    wheels: RawTopic, wheel_names: Sequence[str] | None, mappings: Mapping[str, WheelMapping],
    msgtype: str,
) -> tuple[tuple[str, ...], NDArray[np.int64], NDArray[np.float64]]:
    """A foreign wheel report's speeds, decoded per message and mapped as the per-message path.

    A type that the project's type store cannot decode (a lone MCAP file's own
    schema) is `Irregular`: the per-message reader decodes it from the schema.
    """
    try:
        store = make_typestore()
        decoded = [store.deserialize_cdr(data, msgtype) for data in wheels.data]
    except Exception as err:
        raise Irregular(msgtype) from err
    states = to_joint_states(mappings, msgtype, decoded)
    if not states:
        raise Irregular(msgtype)
    names = tuple(wheel_names or states[0].name)
    stamps, rows = _by_name(states, names, 'velocity')
    return names, np.array(stamps, dtype=np.int64), np.array(rows, dtype=np.float64).reshape(
        -1, len(names))


def _sorted(stamps: NDArray[np.int64], values: NDArray[np.float64]
            ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Stamps and values sorted by stamp (stable), as `_series` sorts the per-message lists."""
    order = np.argsort(stamps, kind='stable')
    return stamps[order], values[order]


def _read_per_message(
    bag: Path, wheel_names: Sequence[str] | None, mappings: Mapping[str, WheelMapping], *,
    wheel_topic: str | None, imu_topic: str | None,
) -> VehicleRecording:
    """`read_recording` with every message decoded into an object: the reference reader."""
    found: list[InputTopics] = []
    select = _inputs(bag, mappings, found, wheel_topic, imu_topic)

    types, messages = _load(bag, select)
    inputs = found[0]
    wheel_messages: list[Any] = []
    imu: list[Any] = []
    ref: list[Any] = []
    truth: list[Any] = []
    truth_log_ns: list[int] = []
    brake: list[Any] = []
    for topic, log_ns, message in messages:
        if topic == inputs.wheel:
            wheel_messages.append(message)
        elif topic == inputs.imu:
            imu.append(message)
        elif topic == REFERENCE_SPEED_TOPIC:
            ref.append(message)
        elif topic == TRUTH_MU_MAX_TOPIC:
            truth.append(message)
            truth_log_ns.append(int(log_ns))
        elif topic == BRAKE_TORQUE_TOPIC:
            brake.append(message)
    if inputs.mapping is not None:
        # a foreign wheel report: JointStates in rad/s by config/wheel_speed_mappings.yaml
        wheel_messages = to_joint_states(mappings, inputs.wheel_type, wheel_messages)
    if not wheel_messages:
        raise _missing_topic(bag, inputs.wheel, types, 'has no messages on')

    names = tuple(wheel_names or wheel_messages[0].name)
    stamps, rows = _by_name(wheel_messages, names, 'velocity')
    if not stamps:
        msg = f'bag {str(bag)!r} has no {inputs.wheel} message with all of {names!r}'
        raise BagFormatError(msg)
    wheel_stamps, omega = _series(stamps, rows)

    imu_stamps, accel = _series([_stamp_ns(m) for m in imu],
                                [m.linear_acceleration.x for m in imu])
    ref_stamps, speed = _series([_stamp_ns(m) for m in ref], [m.twist.linear.x for m in ref])
    # effort = brake torque per wheel, N m
    brake_stamp_array, brake_nm = _series(*_by_name(brake, names, 'effort'))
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
        brake_stamps_ns=brake_stamp_array,
        brake_nm=brake_nm.reshape(-1, len(names)),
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
    # fields that a bag written before them lacks: each message decodes with its bag's schema
    later = {f.name: f.default for f in dataclasses.fields(RoadEstimateRecord)
             if f.default is not dataclasses.MISSING}

    def record(m: Any) -> RoadEstimateRecord:
        values: dict[str, Any] = {name: float(getattr(m, name)) for name in floats}
        values.update({name: type(default)(getattr(m, name, default))
                       for name, default in later.items()})
        return RoadEstimateRecord(stamp_ns=_stamp_ns(m), wheel=str(m.wheel),
                                  surface=str(m.surface), **values)

    return [record(m) for _, _, m in messages]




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
