# Tracker input profile: vive_ros2 (nav_msgs/Odometry, best-effort QoS).
# Pass after the main params file:  --params-file jackal.yaml --params-file trackers/vive_ros2.yaml
# Velocities come from the Odometry twist, read (as ROS specifies) in the child frame and
# rotated into the world frame by the tracker's yaw. Both trackers must share one world frame.
/**/perception_emulator:
  ros__parameters:
    robot_input_type: odometry
    obstacle_input_type: odometry
    tracker_qos: sensor_data        # required: a reliable subscription misses best-effort data
