# Tracker input profile: libsurvive_ros2 (geometry_msgs/PoseWithCovarianceStamped, reliable).
# Pass after the main params file:  --params-file jackal.yaml --params-file trackers/libsurvive.yaml
# Both trackers are published in the driver's world frame (libsurvive_world); the perception
# emulator pairs them only when their frame_ids are equal. Velocities are differentiated from
# successive poses (velocity_time_constant).
/**/perception_emulator:
  ros__parameters:
    robot_input_type: pose_with_covariance
    obstacle_input_type: pose_with_covariance
    tracker_qos: sensor_data        # a best-effort subscription matches a reliable publisher
