"""A bare rclpy relay, the DDS floor for bench/loop_speed.py: copies a stamp from hop to hop.

It runs on the same executor as the nodes it is compared with (the EventsExecutor).

Usage: relay_node.py first|second
  first:  robot/pose (Odometry) -> relay/a (Vector3Stamped, same stamp)
  second: relay/a + odom -> cmd_vel (TwistStamped, same stamp), when both have that stamp
"""

import sys

from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from loom_avoid_ros.nodes.common import latched_qos


def main():
    role = sys.argv[1]
    rclpy.init()
    node = Node(f'relay_{role}')
    qos = latched_qos(100)
    if role == 'first':
        pub = node.create_publisher(Vector3Stamped, 'relay/a', qos)

        def on_pose(msg):
            out = Vector3Stamped()
            out.header = msg.header
            out.vector.x = msg.pose.pose.position.x
            pub.publish(out)

        node.create_subscription(Odometry, 'robot/pose', on_pose, qos)
    else:
        pub = node.create_publisher(TwistStamped, 'cmd_vel', qos)
        seen = {}

        def on_any(msg, kind):
            key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            seen.setdefault(key, set()).add(kind)
            if len(seen[key]) == 2:
                del seen[key]
                out = TwistStamped()
                out.header = msg.header
                pub.publish(out)

        node.create_subscription(Vector3Stamped, 'relay/a', lambda m: on_any(m, 'a'), qos)
        node.create_subscription(Odometry, 'odom', lambda m: on_any(m, 'odom'), qos)
    # the same executor as the nodes under test (launcher.node_parameters: events)
    from rclpy.experimental import EventsExecutor
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
