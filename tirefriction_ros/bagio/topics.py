"""Which topics of a bag hold the wheel speeds and the IMU: the one place that decides it.

A bag recorded from the project's own topics has ``/vehicle/wheel_speeds``
(sensor_msgs/JointState) and perhaps ``/vehicle/imu``. A real vehicle's log
holds its driver's topics instead, for example Dataspeed's
``dbw_ford_msgs/msg/WheelSpeedReport`` on ``/vehicle/wheel_speed_report`` and
``sensor_msgs/msg/Imu`` on ``/vehicle/imu/data_raw``. `resolve_topics` finds
them by type; the reader, the offline tools and ``replay`` all call it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from tirefriction_ros.bagio.errors import BagFormatError
from tirefriction_ros.bagio.foreign import DEFAULT_MAPPINGS
from tirefriction_ros.interfaces import IMU, IMU_TOPIC, JOINT_STATE, WHEEL_SPEEDS_TOPIC

if TYPE_CHECKING:
    from collections.abc import Mapping

    from tirefriction_ros.bagio.foreign import WheelMapping


@dataclass(frozen=True)
class InputTopics:
    """The topics of one bag that carry the vehicle's inputs.

    Attributes
    ----------
    wheel : str
        Topic of the wheel speeds.
    wheel_type : str
        Its message type: ``sensor_msgs/msg/JointState`` or a mapped foreign type.
    mapping : WheelMapping or None
        How the foreign type becomes a JointState; None for a JointState.
    imu : str or None
        Topic of the ``sensor_msgs/msg/Imu`` messages; None without one.
    """

    wheel: str
    wheel_type: str
    mapping: WheelMapping | None
    imu: str | None


def _listing(types: Mapping[str, str]) -> str:
    return ', '.join(f'{topic} ({msgtype})' for topic, msgtype in sorted(types.items()))


def _wheel_type(
    where: str, topic: str, types: Mapping[str, str], mappings: Mapping[str, WheelMapping]
) -> WheelMapping | None:
    """The mapping of ``topic``'s type (None for a JointState), or a one-line error."""
    msgtype = types[topic]
    if msgtype == JOINT_STATE:
        return None
    if msgtype not in mappings:
        msg = (f'{where}: wheel topic {topic} has type {msgtype}, which has no mapping '
               f'(mapped: {", ".join(sorted(mappings))}); add it to {DEFAULT_MAPPINGS} '
               'with its .msg under msg_defs/<package>/msg/')
        raise BagFormatError(msg)
    return mappings[msgtype]


def _one(where: str, candidates: list[str], what: str, option: str) -> str | None:
    if len(candidates) > 1:
        msg = (f'{where} has several {what} topics: {" and ".join(candidates)}; '
               f'choose one with {option} TOPIC')
        raise BagFormatError(msg)
    return candidates[0] if candidates else None


def resolve_topics(
    bag: str,
    types: Mapping[str, str],
    mappings: Mapping[str, WheelMapping],
    *,
    wheel_topic: str | None = None,
    imu_topic: str | None = None,
) -> InputTopics:
    """Find the wheel-speed and IMU topics of a bag.

    Parameters
    ----------
    bag : str
        The bag's path, for error messages.
    types : mapping of str to str
        The bag's topics and their message types.
    mappings : mapping of str to WheelMapping
        The foreign wheel-report types that can be read, from `load_wheel_mappings`.
    wheel_topic : str, optional
        The wheel-speed topic (``--wheel-topic``); None by default: as below.
    imu_topic : str, optional
        The IMU topic (``--imu-topic``); None by default: as below.

    Returns
    -------
    InputTopics
        The wheel topic, its type and mapping, and the IMU topic or None.

    Raises
    ------
    BagFormatError
        If a topic named by ``wheel_topic`` or ``imu_topic`` is not in the
        bag or has the wrong type; if the wheel topic's type has no mapping;
        if no wheel report is found; or if two topics could be the wheel
        report, or the IMU, and none was named.

    Notes
    -----
    Without ``wheel_topic``, the wheel speeds are ``/vehicle/wheel_speeds``
    if the bag has it, else the one topic whose type has a mapping.
    Without ``imu_topic``, the IMU is ``/vehicle/imu`` if the bag has it, else
    the one topic of type ``sensor_msgs/msg/Imu``, else there is none.

    Examples
    --------
    >>> from tirefriction_ros.bagio.foreign import load_wheel_mappings
    >>> found = resolve_topics('log', {
    ...     '/vehicle/wheel_speed_report': 'dbw_ford_msgs/msg/WheelSpeedReport',
    ...     '/vehicle/imu/data_raw': 'sensor_msgs/msg/Imu'}, load_wheel_mappings())
    >>> found.wheel, found.imu
    ('/vehicle/wheel_speed_report', '/vehicle/imu/data_raw')
    """
    where = f'bag {bag!r}'
    for topic, option in ((wheel_topic, '--wheel-topic'), (imu_topic, '--imu-topic')):
        if topic is not None and topic not in types:
            msg = f'{where} has no topic {topic} ({option}); its topics are {_listing(types)}'
            raise BagFormatError(msg)
    wheel = wheel_topic
    if wheel is None and WHEEL_SPEEDS_TOPIC in types:
        wheel = WHEEL_SPEEDS_TOPIC
    if wheel is None:
        mapped = sorted(topic for topic, msgtype in types.items() if msgtype in mappings)
        wheel = _one(where, mapped, 'wheel-report', '--wheel-topic')
    if wheel is None:
        msg = (f'{where} has no wheel report: no {WHEEL_SPEEDS_TOPIC} and no topic of a '
               f'mapped type ({", ".join(sorted(mappings))}); its topics are '
               f'{_listing(types) or "none"}; name the wheel topic with --wheel-topic, or add '
               f'its type to {DEFAULT_MAPPINGS}')
        raise BagFormatError(msg)
    mapping = _wheel_type(where, wheel, types, mappings)

    imu = imu_topic
    if imu is None and IMU_TOPIC in types:
        imu = IMU_TOPIC
    if imu is None:
        imu = _one(where, sorted(t for t, m in types.items() if m == IMU), 'IMU', '--imu-topic')
    if imu is not None and types[imu] != IMU:
        msg = f'{where}: IMU topic {imu} has type {types[imu]}, not {IMU}'
        raise BagFormatError(msg)
    return InputTopics(wheel=wheel, wheel_type=types[wheel], mapping=mapping, imu=imu)
