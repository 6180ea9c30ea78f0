# Foreign wheel reports and how each becomes the canonical wheel-speed message:
# sensor_msgs/msg/JointState on /vehicle/wheel_speeds, velocity in rad/s.
# `tirefriction replay` publishes such bags as JointState (`--mapping` picks
# another file), and the offline tools (`evaluate`, `calibrate`) read them
# directly with this file.
#
# One entry per message type (its .msg lives under msg_defs/):
#   kind           speed: the fields are wheel angular speeds;
#                  ticks: the fields are encoder counters, speed comes from
#                  differencing them over the stamps; counter roll-over at the
#                  width of the field's integer type is undone
#   wheels         canonical wheel name -> field of the message
#   scale          speed: rad/s per unit of the field; ticks: factor on the
#                  counts, e.g. -1 for counters that run backwards. Default 1
#   ticks_per_rev  ticks only: counts per wheel revolution (may be fractional)
#   stamp          field holding the measurement time, a builtin_interfaces/Time.
#                  Default header.stamp
mappings:
  dbw_ford_msgs/msg/WheelSpeedReport:
    kind: speed
    scale: 1.0
    wheels:
      wheel_fl: front_left
      wheel_fr: front_right
      wheel_rl: rear_left
      wheel_rr: rear_right
  dbw_ford_msgs/msg/WheelPositionReport:
    kind: ticks
    ticks_per_rev: 125.5      # the message's COUNTS_PER_REV
    wheels:
      wheel_fl: front_left
      wheel_fr: front_right
      wheel_rl: rear_left
      wheel_rr: rear_right
