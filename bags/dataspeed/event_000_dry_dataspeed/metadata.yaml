rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 3950000000
  files:
  - duration:
      nanoseconds: 3950000000
    message_count: 832
    path: event_000_dry_dataspeed.mcap
    starting_time:
      nanoseconds_since_epoch: 10000000
  message_count: 832
  relative_file_paths:
  - event_000_dry_dataspeed.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 10000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 396
    topic_metadata:
      name: /vehicle/wheel_speed_report
      offered_qos_profiles: []
      serialization_format: cdr
      type: dbw_ford_msgs/msg/WheelSpeedReport
      type_description_hash: 
        RIHS01_d414cf4273391d12129b61352ad2cc465c046582d7066ea63ec69ff2471bbcb6
  - message_count: 396
    topic_metadata:
      name: /vehicle/imu/data_raw
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/Imu
      type_description_hash: 
        RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
  - message_count: 40
    topic_metadata:
      name: /vehicle/truth/mu_max
      offered_qos_profiles: []
      serialization_format: cdr
      type: std_msgs/msg/Float64
      type_description_hash: 
        RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
  version: 9
