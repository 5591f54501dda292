r"""loom_avoid_ros on a real robot (Clearpath Jackal J100, ROS 2 Jazzy): perception + avoidance.

    ros2 launch loom_avoid_ros robot.launch.py namespace:=j100_0001
    ros2 launch loom_avoid_ros robot.launch.py namespace:=j100_0001 \
        tracker_params:=$(ros2 pkg prefix --share loom_avoid_ros)/config/trackers/vive_ros2.yaml \
        robot_pose_topic:=/vive/tracker_1/odom obstacle_pose_topic:=/vive/tracker_2/odom

Both nodes run in the robot's namespace. The perception emulator reads the two tracker streams
(remapped to ``robot_pose_topic`` / ``obstacle_pose_topic``) and publishes ``perception``; the
avoidance node reads ``perception`` and the robot's odometry (``odom`` remapped to
``odom_topic``, by default the J100's ``platform/odom/filtered``) and the platform e-stop
(``estop`` remapped to ``estop_topic``, default ``platform/emergency_stop``), and publishes
TwistStamped on ``cmd_vel_topic`` (default ``loom_avoid/cmd_vel`` in the namespace: a twist_mux
input of its own, see docs/robot.md). Parameters come from ``params_file`` (default: the
installed ``config/jackal.yaml``), then ``tracker_params`` (a tracker input profile, default
``config/trackers/libsurvive.yaml``), later files winning. If either node exits (a crash, a
refused parameter), the whole launch shuts down: avoidance without perception, or perception
without avoidance, is not a state to leave running. See docs/robot.md.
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
    tracker_params = LaunchConfiguration('tracker_params')
    log_level = LaunchConfiguration('log_level')
    arguments = [
        DeclareLaunchArgument(
            'namespace', default_value='j100_0001',
            description='robot namespace (Clearpath: the robot serial, e.g. j100_0001)'),
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution([share, 'config', 'jackal.yaml']),
            description='main ROS params file of perception_emulator and avoidance'),
        DeclareLaunchArgument(
            'tracker_params',
            default_value=PathJoinSubstitution([share, 'config', 'trackers',
                                                'libsurvive.yaml']),
            description='tracker input profile, applied after params_file '
                        '(config/trackers/libsurvive.yaml or vive_ros2.yaml)'),
        DeclareLaunchArgument(
            'robot_pose_topic', default_value='/trackers/robot/pose',
            description="the robot tracker's pose topic (type per the tracker profile)"),
        DeclareLaunchArgument(
            'obstacle_pose_topic', default_value='/trackers/obstacle/pose',
            description="the obstacle tracker's pose topic (type per the tracker profile)"),
        DeclareLaunchArgument(
            'odom_topic', default_value='platform/odom/filtered',
            description='odometry of the avoidance node (relative: inside the namespace); '
                        'with los_frame world use the robot tracker Odometry instead'),
        DeclareLaunchArgument(
            'estop_topic', default_value='platform/emergency_stop',
            description='e-stop state (std_msgs/Bool, true = stop) of the avoidance node '
                        '(relative: inside the namespace); reliable or best effort'),
        DeclareLaunchArgument(
            'cmd_vel_topic', default_value='loom_avoid/cmd_vel',
            description='velocity commands of the avoidance node (relative: inside the '
                        'namespace); give it its own twist_mux input (docs/robot.md)'),
        DeclareLaunchArgument(
            'log_level', default_value='info', description='ROS log level of both nodes'),
    ]
    perception = Node(
        package=PACKAGE, executable='perception_emulator', name='perception_emulator',
        namespace=namespace, output='screen',
        parameters=[params_file, tracker_params],
        remappings=[('robot/pose', LaunchConfiguration('robot_pose_topic')),
                    ('obstacle/pose', LaunchConfiguration('obstacle_pose_topic'))],
        ros_arguments=['--log-level', log_level])
    avoidance = Node(
        package=PACKAGE, executable='avoidance', name='avoidance',
        namespace=namespace, output='screen',
        parameters=[params_file],
        remappings=[('odom', LaunchConfiguration('odom_topic')),
                    ('estop', LaunchConfiguration('estop_topic')),
                    ('cmd_vel', LaunchConfiguration('cmd_vel_topic'))],
        ros_arguments=['--log-level', log_level])
    # either node exits -> the whole launch ends (launch's OnProcessExit + Shutdown idiom)
    perception_ends = RegisterEventHandler(OnProcessExit(
        target_action=perception, on_exit=[Shutdown(reason='perception_emulator exited')]))
    avoidance_ends = RegisterEventHandler(OnProcessExit(
        target_action=avoidance, on_exit=[Shutdown(reason='avoidance exited')]))
    return LaunchDescription([*arguments, perception, avoidance, perception_ends,
                              avoidance_ends])
