r"""loom_avoid_ros on a robot with a monocular camera instead of trackers: camera + avoidance.

    ros2 launch loom_avoid_ros camera.launch.py namespace:=j100_0001 \
        image_topic:=sensors/camera_0/image_rect camera_info_topic:=sensors/camera_0/camera_info

``camera_perception`` reads one rectified mono8 camera (``camera/image_raw`` and
``camera/camera_info``, remapped to ``image_topic`` / ``camera_info_topic``) and the robot's
odometry (``odom`` remapped to ``odom_topic``: the heading at each image's stamp), and publishes
the same ``perception`` topic as ``perception_emulator`` -- so ``avoidance`` runs unchanged,
with the same ``params_file``, and still never sees a range. ``camera_params`` (default:
``config/cameras/front.yaml``, one forward camera) holds the ``camera_perception`` parameters
(``mount_yaw``, the detector, ``coast_time``/``release_time``; docs/camera.md). For several
cameras or external detector boxes, set ``camera_names`` / ``input`` there and remap their
topics yourself (docs/robot.md). If either node exits, the whole launch shuts down, as in
robot.launch.py.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, RegisterEventHandler, Shutdown
from launch.event_handlers import OnProcessExit
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'loom_avoid_ros'


def generate_launch_description():
    """Declare the arguments and the two nodes."""
    share = FindPackageShare(PACKAGE)
    namespace = LaunchConfiguration('namespace')
    params_file = LaunchConfiguration('params_file')
    log_level = LaunchConfiguration('log_level')
    odom_topic = LaunchConfiguration('odom_topic')
    arguments = [
        DeclareLaunchArgument(
            'namespace', default_value='j100_0001',
            description='robot namespace (Clearpath: the robot serial, e.g. j100_0001)'),
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution([share, 'config', 'jackal.yaml']),
            description='main ROS params file of camera_perception and avoidance'),
        DeclareLaunchArgument(
            'camera_params',
            default_value=PathJoinSubstitution([share, 'config', 'cameras', 'front.yaml']),
            description='camera_perception parameters, applied after params_file '
                        '(mount_yaw, detector, coast_time, release_time: docs/camera.md)'),
        DeclareLaunchArgument(
            'image_topic', default_value='sensors/camera_0/image_rect',
            description='rectified mono8 sensor_msgs/Image of the camera (relative: inside '
                        'the namespace)'),
        DeclareLaunchArgument(
            'camera_info_topic', default_value='sensors/camera_0/camera_info',
            description='sensor_msgs/CameraInfo of that camera (K is read; no distortion)'),
        DeclareLaunchArgument(
            'odom_topic', default_value='platform/odom/filtered',
            description='odometry of both nodes (relative: inside the namespace)'),
        DeclareLaunchArgument(
            'estop_topic', default_value='platform/emergency_stop',
            description='e-stop state (std_msgs/Bool, true = stop) of the avoidance node'),
        DeclareLaunchArgument(
            'cmd_vel_topic', default_value='loom_avoid/cmd_vel',
            description='velocity commands of the avoidance node (a twist_mux input of its '
                        'own, docs/robot.md)'),
        DeclareLaunchArgument(
            'log_level', default_value='info', description='ROS log level of both nodes'),
    ]
    camera = Node(
        package=PACKAGE, executable='camera_perception', name='camera_perception',
        namespace=namespace, output='screen',
        parameters=[params_file, LaunchConfiguration('camera_params')],
        remappings=[('camera/image_raw', LaunchConfiguration('image_topic')),
                    ('camera/camera_info', LaunchConfiguration('camera_info_topic')),
                    ('odom', odom_topic)],
        ros_arguments=['--log-level', log_level])
    avoidance = Node(
        package=PACKAGE, executable='avoidance', name='avoidance',
        namespace=namespace, output='screen',
        parameters=[params_file],
        remappings=[('odom', odom_topic),
                    ('estop', LaunchConfiguration('estop_topic')),
                    ('cmd_vel', LaunchConfiguration('cmd_vel_topic'))],
        ros_arguments=['--log-level', log_level])
    # either node exits -> the whole launch ends (launch's OnProcessExit + Shutdown idiom)
    camera_ends = RegisterEventHandler(OnProcessExit(
        target_action=camera, on_exit=[Shutdown(reason='camera_perception exited')]))
    avoidance_ends = RegisterEventHandler(OnProcessExit(
        target_action=avoidance, on_exit=[Shutdown(reason='avoidance exited')]))
    return LaunchDescription([*arguments, camera, avoidance, camera_ends, avoidance_ends])
