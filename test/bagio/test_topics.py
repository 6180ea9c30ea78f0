"""Which topics hold the wheel speeds and the IMU: `resolve_topics` on topic listings."""

from __future__ import annotations

import pytest

from tirefriction_ros.bagio import BagFormatError, load_wheel_mappings, resolve_topics

SPEED = 'dbw_ford_msgs/msg/WheelSpeedReport'
TICKS = 'dbw_ford_msgs/msg/WheelPositionReport'
JOINT_STATE = 'sensor_msgs/msg/JointState'
IMU = 'sensor_msgs/msg/Imu'
DBW = {'/vehicle/wheel_speed_report': SPEED, '/vehicle/imu/data_raw': IMU,
       '/vehicle/steering_report': 'dbw_ford_msgs/msg/SteeringReport'}


def resolve(types: dict[str, str], **kwargs: str) -> tuple[str, str, str | None, str | None]:
    found = resolve_topics('log', types, load_wheel_mappings(), **kwargs)
    mapped = None if found.mapping is None else found.mapping.msgtype
    return found.wheel, found.wheel_type, mapped, found.imu


def test_project_topics_are_taken_first() -> None:
    types = {'/vehicle/wheel_speeds': JOINT_STATE, '/vehicle/imu': IMU,
             '/vehicle/wheel_speed_report': SPEED, '/other/imu': IMU}
    assert resolve(types) == ('/vehicle/wheel_speeds', JOINT_STATE, None, '/vehicle/imu')


def test_a_dataspeed_log_is_found_by_type() -> None:
    assert resolve(DBW) == ('/vehicle/wheel_speed_report', SPEED, SPEED, '/vehicle/imu/data_raw')


def test_a_brake_torque_joint_state_is_not_a_wheel_report() -> None:
    types = {'/vehicle/wheel_speed_report': SPEED, '/vehicle/brake_torque': JOINT_STATE}
    assert resolve(types) == ('/vehicle/wheel_speed_report', SPEED, SPEED, None)


def test_named_topics_override() -> None:
    types = {**DBW, '/vehicle/wheel_position_report': TICKS, '/vehicle/wheel_speeds': JOINT_STATE,
             '/vehicle/imu': IMU}
    assert resolve(types, wheel_topic='/vehicle/wheel_position_report',
                   imu_topic='/vehicle/imu/data_raw') == \
        ('/vehicle/wheel_position_report', TICKS, TICKS, '/vehicle/imu/data_raw')
    assert resolve({'/my/wheels': JOINT_STATE}, wheel_topic='/my/wheels') == \
        ('/my/wheels', JOINT_STATE, None, None)


def test_two_wheel_reports_are_ambiguous() -> None:
    types = {**DBW, '/vehicle/wheel_position_report': TICKS}
    with pytest.raises(BagFormatError, match=(
        "bag 'log' has several wheel-report topics: /vehicle/wheel_position_report and "
        '/vehicle/wheel_speed_report; choose one with --wheel-topic TOPIC'
    )):
        resolve(types)


def test_two_imus_are_ambiguous() -> None:
    with pytest.raises(BagFormatError, match=(
        "several IMU topics: /a/imu and /vehicle/imu/data_raw; choose one with --imu-topic"
    )):
        resolve({**DBW, '/a/imu': IMU})


def test_no_wheel_report_lists_the_topics_and_what_to_do() -> None:
    types = {'/vehicle/imu/data_raw': IMU, '/pacmod/wheel_speed': 'pacmod_msgs/msg/WheelSpeedRpt'}
    with pytest.raises(BagFormatError) as caught:
        resolve(types)
    text = str(caught.value)
    assert text.startswith("bag 'log' has no wheel report: no /vehicle/wheel_speeds")
    assert '/pacmod/wheel_speed (pacmod_msgs/msg/WheelSpeedRpt)' in text
    assert '--wheel-topic' in text and 'config/wheel_speed_mappings.yaml' in text
    assert '\n' not in text


@pytest.mark.parametrize(('types', 'kwargs', 'match'), [
    ({'/vehicle/wheel_speeds': 'std_msgs/msg/Float64'}, {},
     'wheel topic /vehicle/wheel_speeds has type std_msgs/msg/Float64, which has no mapping'),
    ({'/pacmod/wheel_speed': 'pacmod_msgs/msg/WheelSpeedRpt'},
     {'wheel_topic': '/pacmod/wheel_speed'}, 'pacmod_msgs/msg/WheelSpeedRpt, which has no map'),
    (DBW, {'wheel_topic': '/vehicle/wheel_speeds'},
     r'has no topic /vehicle/wheel_speeds \(--wheel-topic\); its topics are /vehicle/imu/data'),
    (DBW, {'imu_topic': '/vehicle/imu'}, r'has no topic /vehicle/imu \(--imu-topic\)'),
    (DBW, {'imu_topic': '/vehicle/steering_report'},
     'IMU topic /vehicle/steering_report has type dbw_ford_msgs/msg/SteeringReport, not'),
    ({'/vehicle/wheel_speeds': JOINT_STATE, '/vehicle/imu': 'std_msgs/msg/Float64'}, {},
     'IMU topic /vehicle/imu has type std_msgs/msg/Float64'),
])
def test_bad_topics_are_one_line_errors(
    types: dict[str, str], kwargs: dict[str, str], match: str
) -> None:
    with pytest.raises(BagFormatError, match=match):
        resolve(types, **kwargs)
