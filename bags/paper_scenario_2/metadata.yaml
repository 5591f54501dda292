rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 19980000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 15015
  topics_with_message_count:
  - topic_metadata:
      name: /avoidance/engaged
      type: std_msgs/msg/Bool
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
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
      type_description_hash: RIHS01_feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9
    message_count: 1000
  - topic_metadata:
      name: /avoidance/state
      type: std_msgs/msg/String
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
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
      type_description_hash: RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
    message_count: 14
  - topic_metadata:
      name: /avoidance/target
      type: geometry_msgs/msg/PointStamped
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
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
    message_count: 1000
  - topic_metadata:
      name: /avoidance/u_ca
      type: std_msgs/msg/Float64
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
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
      type_description_hash: RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
    message_count: 1000
  - topic_metadata:
      name: /avoidance/u_tr
      type: std_msgs/msg/Float64
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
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
      type_description_hash: RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
    message_count: 1000
  - topic_metadata:
      name: /clock
      type: rosgraph_msgs/msg/Clock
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
      type_description_hash: RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
    message_count: 1000
  - topic_metadata:
      name: /cmd_vel
      type: geometry_msgs/msg/TwistStamped
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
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
    message_count: 1000
  - topic_metadata:
      name: /ground_truth/collision
      type: std_msgs/msg/Bool
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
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
      type_description_hash: RIHS01_feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9
    message_count: 1
  - topic_metadata:
      name: /ground_truth/range
      type: sensor_msgs/msg/Range
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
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
      type_description_hash: RIHS01_b42b62562e93cbfe9d42b82fe5994dfa3d63d7d5c90a317981703f7388adff3a
    message_count: 1000
  - topic_metadata:
      name: /obstacle/pose
      type: nav_msgs/msg/Odometry
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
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
      type_description_hash: RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
    message_count: 1000
  - topic_metadata:
      name: /odom
      type: nav_msgs/msg/Odometry
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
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
      type_description_hash: RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
    message_count: 1000
  - topic_metadata:
      name: /perception
      type: geometry_msgs/msg/Vector3Stamped
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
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
      type_description_hash: RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
    message_count: 1000
  - topic_metadata:
      name: /perception/frame
      type: sensor_msgs/msg/TimeReference
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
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
      type_description_hash: RIHS01_dd66e84cf40bbb5d5a40472e6ecf2675a031334d4c426abdb2ad41801a8efc99
    message_count: 1000
  - topic_metadata:
      name: /perception/loom
      type: std_msgs/msg/Float64
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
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
      type_description_hash: RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
    message_count: 1000
  - topic_metadata:
      name: /perception/los
      type: std_msgs/msg/Float64
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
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
      type_description_hash: RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
    message_count: 1000
  - topic_metadata:
      name: /perception/los_rate
      type: std_msgs/msg/Float64
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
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
      type_description_hash: RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
    message_count: 1000
  - topic_metadata:
      name: /robot/pose
      type: nav_msgs/msg/Odometry
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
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
      type_description_hash: RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
    message_count: 1000
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - bag_0.mcap
  files:
  - path: bag_0.mcap
    starting_time:
      nanoseconds_since_epoch: 0
    duration:
      nanoseconds: 19980000000
    message_count: 15015
  custom_data:
    loom_avoid_ros.version: 0.1.0
    loom_avoid_ros.params: "sim:\n  ros__parameters:\n    scenario: /work/main/config/scenarios/paper_scenario_2.yaml\n\
      \    expected_subscribers: 2\n    recorder_node: recorder\n    summary_path:\
      \ /tmp/tmp.rGwEqDIg6s/paper_scenario_2/summary.json\n    trace_path: ''\n  \
      \  executor: events\n    perception: tracker\nperception_emulator:\n  ros__parameters:\n\
      \    use_sim_time: true\n    lockstep: true\n    pairing: exact\n    executor:\
      \ events\n    tracker_qos: reliable\n    seed: 2\n    los_noise_std: 0.0\n \
      \   los_rate_noise_std: 0.0\n    loom_noise_std: 0.0\n    delay: 0.0\n    dropout:\
      \ 0.0\n    max_range: 0.0\n    fov: 6.283185307179586\n    camera_yaw: 0.0\n\
      avoidance:\n  ros__parameters:\n    use_sim_time: true\n    lockstep: true\n\
      \    control_rate: 50.0\n    executor: events\n    start_armed: true\n    marker_rate:\
      \ 0.0\n    allow_unproven_gains: false\n    r: 0.5\n    tau_safe: 0.5\n    beta:\
      \ 6.3\n    omega: 1.75\n    k: 1.0\n    v_r_min: 0.2\n    v_r_max: 0.5\n   \
      \ v_o_max: 2.0\n    psi_dot_o_max: 0.5\n    a_r_max: 3.5\n    a_o_max: 0.0\n\
      \    u_tr_max: 1.0\n    engagement: threat\n    engage_ttc: 5.0\n    release_ttc:\
      \ 10.0\n    release_hold: 0.5\n    side_rule: escape\n    side_fade: 0.3\n \
      \   speed_policy: widen\n    turn_rate_limit: 4.0\n    perception_timeout: 0.3\n\
      \    odometry_timeout: 0.3\n    threat_miss: 0.5\n    threat_ttc: 2.5\n    release_margin:\
      \ 1.3\n    side_rate: 0.01\n    side_angle: 0.1\n    side_flip_rate: 0.1\n \
      \   escape_angle: 0.3\n    escape_gain: 4.0\n    threat_filter: 0.0\n    engage_hold:\
      \ 0.0\n    escape_cone: 0.0\n    rear_angle: 0.0\n    side_memory: 5.0\n   \
      \ k_heading: 3.0\n    k_speed: 1.5\n    trajectory:\n      type: polynomial\n\
      \      cx:\n      - -3.0\n      - 0.3\n      cy:\n      - -0.8\n      - 0.2\n\
      \      - -0.01\n      t_end: 20.0\n"
    loom_avoid_ros.scenario: "# The theorem does NOT cover this scenario (summary.json:\
      \ theorem_applies false, with the\n# reasons in theorem_violations). Its assumptions\
      \ fail twice: the obstacle speeds up at\n# 1 m/s^2 (obstacle.accel) while a_o,max\
      \ = 0 (Assumption 4; eq. kgain with k = 1 admits only\n# a_o,max <= 0.0027 m/s^2),\
      \ and the robot starts at rest, below V_r,min = 0.2 m/s\n# (Assumption 1). Kept\
      \ so because the paper's experiments start from rest (Scenario 1: \"the\n# obstacle\
      \ starts moving\" at 3.5 s; the robot sets off along its path), and the committed\n\
      # bags and figures are of this motion. Scenarios where the assumptions hold:\
      \ crossing_left,\n# head_on_fast, parked_on_path, pursuit_fast and the counterexamples\
      \ in\n# config/counterexamples/.\nname: paper_scenario_2\ndescription: >\n \
      \ Paper, Scenario 2: an obstacle zig-zags toward the robot's path (heading swinging\
      \ +/-0.7 rad\n  every 2.5 s at the assumed 0.5 rad/s turn-rate bound), inducing\
      \ two separate evasive\n  manoeuvres (about 0.3-4.4 s and 5.9-7.5 s with the\
      \ default controller) before the robot\n  returns to its polynomial path.\n\
      duration: 20.0\ncontrol_rate: 50.0\nseed: 2\nrobot:\n  start: {x: -3.0, y: -0.8,\
      \ yaw: 0.588, speed: 0.0}\n  limits: {v_max: 2.0, w_max: 4.0, a_max: 2.0, alpha_max:\
      \ 4.0}\ntrajectory:\n  type: polynomial\n  cx: [-3.0, 0.3]\n  cy: [-0.8, 0.2,\
      \ -0.01]\n  t_end: 20.0\nobstacle:\n  model: zigzag\n  start: {x: 0.0, y: 1.5,\
      \ heading: -2.6}\n  speed: 0.5\n  base_heading: -2.6\n  amplitude: 0.7\n  half_period:\
      \ 2.5\n  turn_rate: 0.5\n  accel: 1.0\n"
  ros_distro: jazzy
