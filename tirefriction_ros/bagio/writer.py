"""Write drives and estimates as rosbag2 directories with one MCAP file.

The topic names and message types are the contract of
`tirefriction_ros.interfaces`, shared with the nodes.
"""

from __future__ import annotations

import dataclasses
import json
import math
import zlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from mcap.reader import make_reader
from rosbags.rosbag2 import StoragePlugin, Writer

from tirefriction_ros.bagio.errors import BagFormatError
from tirefriction_ros.bagio.typestore import make_typestore
from tirefriction_ros.interfaces import (
    BRAKE_TORQUE_TOPIC,
    ESTIMATE_RECORD_TOPIC,
    FLOAT64,
    FRAME_ID,
    IMU,
    IMU_TOPIC,
    JOINT_STATE,
    REFERENCE_SPEED_TOPIC,
    ROAD_ESTIMATE,
    TRUTH_MU_MAX_TOPIC,
    TWIST_STAMPED,
    WHEEL_SPEEDS_TOPIC,
    ns_to_stamp,
)

if TYPE_CHECKING:
    from collections.abc import Callable, Mapping, Sequence
    from pathlib import Path

    from numpy.typing import NDArray
    from rosbags.typesys.store import Typestore

    from tirefriction_ros.bagio.foreign import WheelMapping
    from tirefriction_ros.core.estimator import EventEstimate
    from tirefriction_ros.core.recording import VehicleRecording

    _Series = tuple[str, str, NDArray[np.int64], Callable[[Typestore, VehicleRecording, int], Any]]

TRUTH_PERIOD_NS = 100_000_000

# byte offsets in an MCAP Chunk record: opcode (1), length (8), message start
# and end time (8 + 8), uncompressed size (8), then the uncompressed CRC (4)
_CHUNK_CRC_OFFSET = 33
# ... then the compression string, empty here (4 + 0), the size (8) and the records
_CHUNK_DATA_OFFSET = _CHUNK_CRC_OFFSET + 4 + 4 + 8


@dataclass(frozen=True)
class RoadEstimateRecord:
    """One ``tirefriction_ros/msg/RoadEstimate`` message as plain values.

    Attributes
    ----------
    stamp_ns : int
        Header stamp: when the estimate was made, ns.
    wheel : str
        Wheel name.
    t_start, t_end : float
        Stamps of the event's first and last sample, s.
    mu_cut : float
        Friction demand of the samples behind ``k``, dimensionless.
    k, delta : float
        Slip slope and offset of s = mu/k + delta at ``mu_cut``; NaN if no fit.
    demand : float
        Largest abs(mu) in the event, dimensionless.
    surface : str
        Surface class; '' when undecided.
    mu_max : float
        Estimated maximum friction coefficient; NaN when undecided.
    confidence : float
        Posterior probability of ``surface``, in [0, 1].
    truth_mu_max : float
        True maximum friction coefficient; NaN when unknown.
    kind : str
        ``'braking'`` or ``'traction'``.
    k_std : float
        Standard deviation of ``k``; NaN if no fit.
    fused_surface : str
        The road belief after this event (`EventEstimate.fused_surface`); ''
        before any usable event.
    fused_probability : float
        Its probability; 0 when ``fused_surface`` is ''.
    pooled_with : str
        The wheel in the same track whose braking the decision pooled
        (`EventEstimate.pooled_with`); '' when decided alone.

    The last five fields came later; a bag written before them reads with
    these defaults.
    """

    stamp_ns: int
    wheel: str
    t_start: float
    t_end: float
    mu_cut: float
    k: float
    delta: float
    demand: float
    surface: str
    mu_max: float
    confidence: float
    truth_mu_max: float
    kind: str = 'braking'
    k_std: float = math.nan
    fused_surface: str = ''
    fused_probability: float = 0.0
    pooled_with: str = ''

    @classmethod
    def from_estimate(
        cls, estimate: EventEstimate, truth_mu_max: float | None = None
    ) -> RoadEstimateRecord:
        """The message of one event, from `EventEstimate.to_record`, stamped at its end."""
        record = estimate.to_record()
        values: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            if f.name in ('stamp_ns', 'truth_mu_max'):
                continue
            value = record[f.name]
            # the message has no null: an undecided surface is '', a missing number NaN
            values[f.name] = ('' if f.type == 'str' else math.nan) if value is None else value
        truth = math.nan if truth_mu_max is None else float(truth_mu_max)
        return cls(stamp_ns=estimate.t_end_ns, truth_mu_max=truth, **values)


def _header(store: Typestore, stamp_ns: int) -> Any:
    """Return a std_msgs Header stamped ``stamp_ns`` in the base frame."""
    sec, nanosec = ns_to_stamp(stamp_ns)
    stamp = store.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec)
    return store.types['std_msgs/msg/Header'](stamp=stamp, frame_id=FRAME_ID)


def _joint_state(store: Typestore, rec: VehicleRecording, i: int) -> Any:
    empty = np.zeros(0, dtype=np.float64)
    return store.types[JOINT_STATE](
        header=_header(store, rec.wheel_stamps_ns[i]),
        name=list(rec.wheel_names),
        position=empty,
        velocity=np.ascontiguousarray(rec.omega_radps[i], dtype=np.float64),
        effort=empty,
    )


def _brake_torque(store: Typestore, rec: VehicleRecording, i: int) -> Any:
    empty = np.zeros(0, dtype=np.float64)
    return store.types[JOINT_STATE](
        header=_header(store, rec.brake_stamps_ns[i]),
        name=list(rec.wheel_names),
        position=empty,
        velocity=empty,
        effort=np.ascontiguousarray(rec.brake_nm[i], dtype=np.float64),
    )


def _imu(store: Typestore, rec: VehicleRecording, i: int) -> Any:
    vector3 = store.types['geometry_msgs/msg/Vector3']
    # covariance[0] = -1 marks a quantity as not measured (sensor_msgs/Imu)
    not_measured = np.zeros(9, dtype=np.float64)
    not_measured[0] = -1.0
    return store.types[IMU](
        header=_header(store, rec.imu_stamps_ns[i]),
        orientation=store.types['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=not_measured,
        angular_velocity=vector3(x=0.0, y=0.0, z=0.0),
        angular_velocity_covariance=not_measured.copy(),
        linear_acceleration=vector3(x=float(rec.imu_accel_mps2[i]), y=0.0, z=0.0),
        linear_acceleration_covariance=np.zeros(9, dtype=np.float64),
    )


def _twist(store: Typestore, rec: VehicleRecording, i: int) -> Any:
    vector3 = store.types['geometry_msgs/msg/Vector3']
    twist = store.types['geometry_msgs/msg/Twist'](
        linear=vector3(x=float(rec.ref_speed_mps[i]), y=0.0, z=0.0),
        angular=vector3(x=0.0, y=0.0, z=0.0),
    )
    return store.types[TWIST_STAMPED](header=_header(store, rec.ref_stamps_ns[i]), twist=twist)


def _truth(stamps: NDArray[np.int64]) -> Callable[[Typestore, VehicleRecording, int], Any]:
    """Message maker of the truth at ``stamps``: the value in force at each."""

    def make(store: Typestore, rec: VehicleRecording, i: int) -> Any:
        return store.types[FLOAT64](data=float(rec.truth_at(int(stamps[i])) or 0.0))

    return make


def _wheel_report(mapping: WheelMapping) -> Callable[[Typestore, VehicleRecording, int], Any]:
    """Message maker of a foreign wheel report, by the reverse of ``mapping``."""

    def make(store: Typestore, rec: VehicleRecording, i: int) -> Any:
        return mapping.report(_header(store, rec.wheel_stamps_ns[i]), rec.wheel_names,
                              rec.omega_radps[i])

    return make


def _series(
    rec: VehicleRecording, wheel_topic: str, wheel_mapping: WheelMapping | None, imu_topic: str
) -> list[_Series]:
    """Return (topic, msgtype, stamps, message maker) of each topic with samples."""
    wheels: _Series = (
        (wheel_topic, JOINT_STATE, rec.wheel_stamps_ns, _joint_state) if wheel_mapping is None
        else (wheel_topic, wheel_mapping.msgtype, rec.wheel_stamps_ns,
              _wheel_report(wheel_mapping))
    )
    series: list[_Series] = [wheels]
    if rec.imu_stamps_ns.size:
        series.append((imu_topic, IMU, rec.imu_stamps_ns, _imu))
    if rec.ref_stamps_ns.size:
        series.append((REFERENCE_SPEED_TOPIC, TWIST_STAMPED, rec.ref_stamps_ns, _twist))
    if rec.brake_stamps_ns.size:
        series.append((BRAKE_TORQUE_TOPIC, JOINT_STATE, rec.brake_stamps_ns, _brake_torque))
    if rec.truth_mu_max is not None:
        t0, t1 = int(rec.wheel_stamps_ns[0]), int(rec.wheel_stamps_ns[-1])
        # every 0.1 s, and at once where the truth changes (a drive onto another road)
        stamps = np.union1d(
            np.arange(t0, max(t0, t1) + 1, TRUTH_PERIOD_NS, dtype=np.int64),
            rec.truth_stamps_ns,
        ).astype(np.int64)
        series.append((TRUTH_MU_MAX_TOPIC, FLOAT64, stamps, _truth(stamps)))
    return series


def _open_writer(path: Path) -> Writer:
    """Return a rosbag2 v9 MCAP writer for ``path``, refusing to overwrite."""
    if path.exists():
        msg = f'bag {str(path)!r} exists already; not overwriting it'
        raise BagFormatError(msg)
    return Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)


def seal_chunks(mcap_path: Path) -> None:
    """Write the CRC-32 of every uncompressed chunk into its record.

    rosbags leaves the chunk CRCs at 0, which MCAP readers take as "no
    checksum"; with them set, both rosbags and ``mcap`` detect damaged data.
    """
    with mcap_path.open('r+b') as stream:
        summary = make_reader(stream).get_summary()
        if summary is None:
            msg = f'bag file {str(mcap_path)!r} was written without a summary section'
            raise BagFormatError(msg)
        for index in summary.chunk_indexes:
            if index.compression:
                continue
            stream.seek(index.chunk_start_offset + _CHUNK_DATA_OFFSET)
            crc = zlib.crc32(stream.read(index.uncompressed_size))
            stream.seek(index.chunk_start_offset + _CHUNK_CRC_OFFSET)
            stream.write(crc.to_bytes(4, 'little'))


def _label_text(key: str, value: object) -> str:
    try:
        return json.dumps(value)
    except (TypeError, ValueError):
        msg = f'label {key!r} must be JSON-serializable, got {value!r}'
        raise ValueError(msg) from None


def write_recording(
    path: Path,
    rec: VehicleRecording,
    *,
    labels: Mapping[str, object] | None = None,
    wheel_topic: str = WHEEL_SPEEDS_TOPIC,
    wheel_mapping: WheelMapping | None = None,
    imu_topic: str = IMU_TOPIC,
) -> None:
    """Write a drive as a rosbag2 directory with one MCAP file.

    Parameters
    ----------
    path : pathlib.Path
        Bag directory to create; it must not exist.
    rec : VehicleRecording
        The drive. Wheel speeds go to ``/vehicle/wheel_speeds``
        (sensor_msgs/JointState, velocity in rad/s), IMU samples to
        ``/vehicle/imu`` (sensor_msgs/Imu, linear_acceleration.x in m/s^2),
        the reference speed to ``/vehicle/reference_speed``
        (geometry_msgs/TwistStamped, twist.linear.x in m/s) and
        ``/vehicle/brake_torque`` (sensor_msgs/JointState, effort in N m per
        wheel); each topic only if it has samples.
    labels : mapping of str to object, optional
        Scenario facts stored in the bag metadata's ``custom_data``, each value
        as its JSON text. None by default: no labels.
    wheel_topic : str, optional
        Topic of the wheel speeds; default ``/vehicle/wheel_speeds``.
    wheel_mapping : WheelMapping, optional
        Write the wheel speeds as this foreign speed report (the reverse of
        its mapping, e.g. Dataspeed's float32 ``WheelSpeedReport``), as a real
        vehicle logs them. None by default: sensor_msgs/JointState.
    imu_topic : str, optional
        Topic of the IMU samples; default ``/vehicle/imu``.

    Raises
    ------
    BagFormatError
        If ``path`` exists.
    ValueError
        If ``rec`` has no wheel-speed samples, a negative stamp, or a label
        that is not JSON-serializable, or ``wheel_mapping`` cannot be written
        (see `WheelMapping.report`).

    Notes
    -----
    ``truth_mu_max``, if known, goes to ``/vehicle/truth/mu_max``
    (std_msgs/Float64) at the first wheel stamp and every 0.1 s after it up
    to the last, and at each stamp of ``truth_stamps_ns``; each message holds
    the value in force at its stamp (`VehicleRecording.truth_at`). Each
    message is logged at its header stamp, in time order.
    """
    if rec.wheel_stamps_ns.size == 0:
        msg = f'rec has no wheel-speed samples: wheel_stamps_ns={rec.wheel_stamps_ns!r}'
        raise ValueError(msg)
    stamps = (rec.wheel_stamps_ns, rec.imu_stamps_ns, rec.ref_stamps_ns, rec.brake_stamps_ns)
    first = min(int(s.min()) for s in stamps if s.size)
    if first < 0:
        msg = f'rec has a negative stamp: {first} ns'
        raise ValueError(msg)
    texts = {key: _label_text(key, value) for key, value in (labels or {}).items()}

    store = make_typestore()
    series = _series(rec, wheel_topic, wheel_mapping, imu_topic)
    if wheel_mapping is not None:
        # refuse a mapping that cannot be written before the bag exists
        series[0][3](store, rec, 0)
    # one global time order; ties keep the topic order of _series, then the sample order
    all_stamps = np.concatenate([s for _, _, s, _ in series])
    topic_of = np.concatenate([np.full(s.size, j) for j, (_, _, s, _) in enumerate(series)])
    index_of = np.concatenate([np.arange(s.size) for _, _, s, _ in series])
    order = np.lexsort((index_of, topic_of, all_stamps))

    writer = _open_writer(path)
    for key, text in texts.items():
        writer.set_custom_data(key, text)
    with writer:
        connections = [
            writer.add_connection(topic, msgtype, typestore=store)
            for topic, msgtype, _, _ in series
        ]
        for k in order:
            j = int(topic_of[k])
            _, msgtype, _, make = series[j]
            data = store.serialize_cdr(make(store, rec, int(index_of[k])), msgtype)
            writer.write(connections[j], int(all_stamps[k]), data)
    seal_chunks(path / f'{path.name}.mcap')


def write_estimates(path: Path, estimates: Sequence[RoadEstimateRecord]) -> None:
    """Write estimates as ``/tirefriction/road_estimate`` messages to a new bag.

    Parameters
    ----------
    path : pathlib.Path
        Bag directory to create; it must not exist.
    estimates : sequence of RoadEstimateRecord
        The estimates; they are logged at their ``stamp_ns`` in time order
        (stable for equal stamps).

    Raises
    ------
    BagFormatError
        If ``path`` exists.
    ValueError
        If a stamp is negative.
    """
    if bad := [e.stamp_ns for e in estimates if e.stamp_ns < 0]:
        msg = f'estimates have negative stamps: {bad!r}'
        raise ValueError(msg)
    store = make_typestore()
    road_estimate = store.types[ROAD_ESTIMATE]
    with _open_writer(path) as writer:
        connection = writer.add_connection(ESTIMATE_RECORD_TOPIC, ROAD_ESTIMATE, typestore=store)
        for e in sorted(estimates, key=lambda e: e.stamp_ns):
            message = road_estimate(
                header=_header(store, e.stamp_ns),
                wheel=e.wheel,
                t_start=float(e.t_start),
                t_end=float(e.t_end),
                mu_cut=float(e.mu_cut),
                k=float(e.k),
                delta=float(e.delta),
                demand=float(e.demand),
                surface=e.surface,
                mu_max=float(e.mu_max),
                confidence=float(e.confidence),
                truth_mu_max=float(e.truth_mu_max),
                kind=e.kind,
                k_std=float(e.k_std),
                fused_surface=e.fused_surface,
                fused_probability=float(e.fused_probability),
                pooled_with=e.pooled_with,
            )
            writer.write(connection, e.stamp_ns, store.serialize_cdr(message, ROAD_ESTIMATE))
    seal_chunks(path / f'{path.name}.mcap')
