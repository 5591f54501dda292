# Tracker input profile: vive_ros2 (nav_msgs/Odometry, best-effort QoS). See docs/trackers.md.
# Pass after the main params file:  --params-file jackal.yaml --params-file trackers/vive_ros2.yaml
#
# What the driver publishes (MPC-Berkeley/vive_ros2, vive_tracker_node.py, last change 2021):
# one node per tracker, nav_msgs/Odometry on <tracker_name>/odom (or the topic parameter) with
# qos_profile_sensor_data (best effort); header.frame_id = link_name (default: odom -- the
# Jackal's odometry frame name), child_frame_id = child_link_name (default: tracker_link, the
# same for every tracker); header.stamp = the node clock when the pose arrived from the server.
# Position: in the world frame the server's calibration defines (GUI: origin, +x and +y
# trackers; uncalibrated = the raw OpenVR frame, which is y-up). Orientation: the INVERSE of
# the tracker's rotation, in the raw OpenVR frame (the calibration is not applied to it); twist:
# in the tracker's own axes (x out of the USB port).
#
# As published upstream it does not feed the emulator correctly: the yaw it gives is not the
# tracker's heading on the floor, so a body-frame bearing and the world-frame velocities (the
# twist is rotated by that yaw) come out wrong; the tilt check warns on such poses (90 deg).
# It works with a vive_ros2 that publishes the tracker's orientation in the calibrated, z-up
# world frame. Run one node per tracker with distinct names, never the default frame odom:
#   ros2 run vive_ros2 vive_tracker_node.py --ros-args -p tracker_name:=T_1 \
#       -p link_name:=vive_world -p child_link_name:=robot_tracker -p topic:=robot/pose
#   ros2 run vive_ros2 vive_tracker_node.py --ros-args -p tracker_name:=T_2 \
#       -p link_name:=vive_world -p child_link_name:=obstacle_tracker -p topic:=obstacle/pose
# (the topics resolve in each node's namespace: start them in the robot's, or remap).
/**/perception_emulator:
  ros__parameters:
    robot_input_type: odometry
    obstacle_input_type: odometry
    tracker_qos: sensor_data        # required: a reliable subscription misses best-effort data
