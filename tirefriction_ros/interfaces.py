"""The interface contract in one place: topic names, message types, frame and stamps.

Every layer imports these names from here (this module needs only the
standard library), so a topic is spelt once in the package. The names and
types are the stable contract of ``DESIGN.md``; the README's topic table
documents their QoS and content.

Examples
--------
>>> stamp_to_ns(12, 500_000_000)
12500000000
>>> ns_to_stamp(12_500_000_000)
(12, 500000000)
>>> ns_to_seconds_text(-1)
'-0.000000001'
>>> float(ns_to_seconds_text(12_500_000_000)) == ns_to_seconds(12_500_000_000)
True
"""

from __future__ import annotations

#: Nanoseconds in a second; stamps are integer nanoseconds throughout.
NS_PER_S = 1_000_000_000

#: ``header.frame_id`` of the vehicle-level messages the package writes.
FRAME_ID = 'base_link'

# -- vehicle inputs -----------------------------------------------------------------------
#: sensor_msgs/msg/JointState: wheel angular speeds, rad/s, by wheel name.
WHEEL_SPEEDS_TOPIC = '/vehicle/wheel_speeds'
#: sensor_msgs/msg/Imu: ``linear_acceleration.x`` forward acceleration, m/s^2.
IMU_TOPIC = '/vehicle/imu'
#: geometry_msgs/msg/TwistStamped: ground speed from GNSS or radar, m/s.
REFERENCE_SPEED_TOPIC = '/vehicle/reference_speed'
#: sensor_msgs/msg/JointState: ``effort`` brake torque per wheel, N m.
BRAKE_TORQUE_TOPIC = '/vehicle/brake_torque'
#: std_msgs/msg/Float64: the simulator's true mu_max under the braked wheel.
TRUTH_MU_MAX_TOPIC = '/vehicle/truth/mu_max'
#: rosgraph_msgs/msg/Clock: simulated time.
CLOCK_TOPIC = '/clock'

# -- the pipeline's own topics -------------------------------------------------------------
#: sensor_msgs/msg/JointState: validated wheel speeds, rad/s, in ``wheels.names`` order.
VALIDATED_WHEEL_SPEEDS_TOPIC = '/tirefriction/wheel_speeds'
#: sensor_msgs/msg/JointState: per wheel, position = slip, velocity = mu, effort = load, N;
#: plus one entry named `SLIP_CURVE_SPEED_NAME` for the ground speed behind the slip.
SLIP_CURVE_TOPIC = '/tirefriction/slip_curve'
#: The extra entry of ``/tirefriction/slip_curve``: position 0, velocity = ground speed,
#: m/s, effort = its standard deviation, m/s (the classifier's variance gate).
SLIP_CURVE_SPEED_NAME = 'ground_speed'
#: geometry_msgs/msg/TwistStamped: the observer's ground speed, m/s.
GROUND_SPEED_TOPIC = '/tirefriction/ground_speed'
#: geometry_msgs/msg/AccelStamped: the observer's forward acceleration, m/s^2.
ACCELERATION_TOPIC = '/tirefriction/acceleration'
#: geometry_msgs/msg/Vector3Stamped: the running fit of a live event.
K_CUT_TOPIC = '/tirefriction/k_cut'
#: diagnostic_msgs/msg/DiagnosticArray: one road-estimate status per event, latched.
ROAD_ESTIMATE_TOPIC = '/tirefriction/road_estimate'
#: diagnostic_msgs/msg/DiagnosticArray: the fused road belief after each event, latched:
#: one status ``tirefriction: road belief``, overall and per side of the car.
ROAD_BELIEF_TOPIC = '/tirefriction/road_belief'
#: geometry_msgs/msg/Vector3Stamped: x mu_max, y confidence, z k, latched.
MU_MAX_TOPIC = '/tirefriction/mu_max'
#: std_msgs/msg/String: the surface class or ``undecided``, latched.
SURFACE_TOPIC = '/tirefriction/surface'
#: tirefriction_ros/msg/RoadEstimate: offline estimates, as ``evaluate --report DIR`` writes
#: them into DIR/estimates/, one bag per evaluated bag.
ESTIMATE_RECORD_TOPIC = '/tirefriction/evaluation/road_estimate'
#: diagnostic_msgs/msg/DiagnosticArray: every node's health, and each decision.
DIAGNOSTICS_TOPIC = '/diagnostics'

#: Name of the DiagnosticStatus that carries one decision.
ROAD_ESTIMATE_STATUS = 'tirefriction: road estimate'
#: Name of the DiagnosticStatus that carries the fused road belief.
ROAD_BELIEF_STATUS = 'tirefriction: road belief'
#: ``hardware_id`` of every DiagnosticStatus the package publishes.
HARDWARE_ID = 'tirefriction_ros'
#: What ``/tirefriction/surface`` says when an event is undecided.
UNDECIDED = 'undecided'

# -- message types, as rosbag2 names them --------------------------------------------------
JOINT_STATE = 'sensor_msgs/msg/JointState'
IMU = 'sensor_msgs/msg/Imu'
TWIST_STAMPED = 'geometry_msgs/msg/TwistStamped'
FLOAT64 = 'std_msgs/msg/Float64'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'
ROAD_ESTIMATE = 'tirefriction_ros/msg/RoadEstimate'


def stamp_to_ns(sec: int, nanosec: int) -> int:
    """A ``builtin_interfaces/Time`` (``sec``, ``nanosec``) as integer nanoseconds."""
    return int(sec) * NS_PER_S + int(nanosec)


def ns_to_stamp(stamp_ns: int) -> tuple[int, int]:
    """Integer nanoseconds as ``(sec, nanosec)``, with ``0 <= nanosec < 1e9``."""
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    return sec, nanosec


def ns_to_seconds(stamp_ns: int) -> float:
    """Integer nanoseconds as float seconds (exact to about 0.1 us for stamps of 1e9 s)."""
    return stamp_ns / NS_PER_S


def ns_to_seconds_text(stamp_ns: int) -> str:
    """Integer nanoseconds as decimal seconds, exact: ``'sec.nnnnnnnnn'``."""
    sign = '-' if stamp_ns < 0 else ''
    sec, nanosec = divmod(abs(int(stamp_ns)), NS_PER_S)
    return f'{sign}{sec}.{nanosec:09d}'
