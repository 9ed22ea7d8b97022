rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    bip_ros.start_time_ns: '1704067220000000000'
    kind: static_test
    mode: follow
    participant: P01
    repetition: '1'
    seed: '0'
    speed: normal
    trained_participant: 'true'
    trajectory_id: S02
  duration:
    nanoseconds: 9990000000
  files:
  - duration:
      nanoseconds: 9990000000
    message_count: 1400
    path: static_test_P01_S02_normal_r1.mcap
    starting_time:
      nanoseconds_since_epoch: 1704067220000000000
  message_count: 1400
  relative_file_paths:
  - static_test_P01_S02_normal_r1.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1704067220000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 300
    topic_metadata:
      name: /human/right_hand
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 5
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: geometry_msgs/msg/PointStamped
      type_description_hash: 
        RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897
  - message_count: 100
    topic_metadata:
      name: /pam/reference
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 1000
    topic_metadata:
      name: /pam/state
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 5
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  version: 9
