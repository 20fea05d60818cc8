rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 136217503780
  starting_time:
    nanoseconds_since_epoch: 1772436600015276015
  message_count: 6125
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
      message_count: 2722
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
      message_count: 3403
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - underground_run_0.mcap
  files:
    - path: underground_run_0.mcap
      starting_time:
        nanoseconds_since_epoch: 1772436600015276015
      duration:
        nanoseconds: 136217503780
      message_count: 6125
  custom_data:
    generator: "fst-make-bags (fst_ros.sim)"
    run: underground_run
    seed: "1"
    layout: tracks/underground_run.yaml
  ros_distro: jazzy