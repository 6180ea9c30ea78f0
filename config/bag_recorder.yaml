# Parameters of the MCAP recorder (ROS 2 parameter-file format).
# `output` defaults to bags/recording_<timestamp>; set it to choose the directory.
bag_recorder_node:
  ros__parameters:
    topics:
      - /vehicle/wheel_speeds
      - /vehicle/imu
      - /vehicle/reference_speed
      - /vehicle/truth/mu_max
      - /tirefriction/road_estimate
      - /tirefriction/slip_curve
      - /tirefriction/k_cut
