rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 57900356044
  starting_time:
    nanoseconds_since_epoch: 1772442720008880831
  message_count: 4048
  topics_with_message_count:
    - topic_metadata:
        name: /speed
        type: geometry_msgs/msg/TwistStamped
        serialization_format: cdr
        offered_qos_profiles:
          - history: unknown
            depth: 0
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64
      message_count: 1156
    - topic_metadata:
        name: /position
        type: geometry_msgs/msg/PointStamped
        serialization_format: cdr
        offered_qos_profiles:
          - history: unknown
            depth: 0
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897
      message_count: 2892
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - high_speed_run_0.mcap
  files:
    - path: high_speed_run_0.mcap
      starting_time:
        nanoseconds_since_epoch: 1772442720008880831
      duration:
        nanoseconds: 57900356044
      message_count: 4048
  custom_data:
    generator: "fst-make-bags (fst_ros.sim)"
    run: high_speed_run
    seed: "3"
    layout: tracks/high_speed_run.yaml
  ros_distro: jazzy