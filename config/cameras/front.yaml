# camera_perception for one forward-looking camera (e.g. a Jackal's front camera), the default
# of launch/camera.launch.py. Other fields: `ros2 param describe` or docs/camera.md.
/**/camera_perception:
  ros__parameters:
    input: image          # image: rectified mono8 + CameraInfo; boxes: an external detector
    count: 1              # one camera, named `camera` (topics camera/image_raw, camera/camera_info)
    mount_yaw: 0.0        # [rad] optical axis relative to the robot's x axis (REP-103)
    odom_pairing: latest  # the heading at each image's stamp from the newest odometry
