# Tracker input profile: libsurvive_ros2, through a /tf -> PoseStamped relay (see docs/trackers.md).
# Pass after the main params file:  --params-file jackal.yaml --params-file trackers/libsurvive.yaml
#
# What the driver publishes (asymingt/libsurvive_ros2 main, src/component.cpp): tracker poses
# ONLY on /tf (tf2_msgs/TFMessage), one geometry_msgs/TransformStamped per pose update with
# header.frame_id = the tracking_frame parameter (libsurvive_world in its launch file) and
# child_frame_id = the tracker's serial number (e.g. LHR-1A2B3C4D), stamped from the device's
# timecode; lighthouses go to /tf_static. There is no pose topic, no covariance and no velocity.
# (An unmerged 2023 branch published /pose/tracker, PoseWithCovarianceStamped for ALL trackers on
# one topic with header.frame_id = the serial: that cannot feed two pose inputs either.)
#
# So the emulator cannot subscribe to the driver itself. Run a relay that picks the transforms
# libsurvive_world -> <robot serial> and libsurvive_world -> <obstacle serial> out of /tf and
# republishes each as geometry_msgs/PoseStamped (stamp and header.frame_id kept:
# libsurvive_world) on robot/pose and obstacle/pose. Velocities are then differentiated from
# successive poses (velocity_time_constant).
/**/perception_emulator:
  ros__parameters:
    robot_input_type: pose
    obstacle_input_type: pose
    tracker_qos: sensor_data        # best effort: matches the relay whatever its reliability
