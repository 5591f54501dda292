"""Helpers for in-process ROS tests: message builders and a collecting subscriber."""

import math

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry

from loom_avoid_ros.core import quaternion_from_yaw
from loom_avoid_ros.nodes.common import to_stamp


def odometry(t, x, y, yaw, speed=0.0, turn=0.0, frame='map', child='base_link'):
    msg = Odometry()
    msg.header.stamp = to_stamp(t)
    msg.header.frame_id = frame
    msg.child_frame_id = child
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
    q = msg.pose.pose.orientation
    q.x, q.y, q.z, q.w = quaternion_from_yaw(yaw)
    msg.twist.twist.linear.x = float(speed)
    msg.twist.twist.angular.z = float(turn)
    return msg


def pose(t, x, y, yaw, frame='map'):
    msg = PoseStamped()
    msg.header.stamp = to_stamp(t)
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y = float(x), float(y)
    q = msg.pose.orientation
    q.x, q.y, q.z, q.w = quaternion_from_yaw(yaw)
    return msg


class Collector:
    """Subscribes to a topic on a test node and keeps every message."""

    def __init__(self, node, msg_type, topic, qos=100):
        self.messages = []
        self.sub = node.create_subscription(msg_type, topic, self.messages.append, qos)

    def __len__(self):
        return len(self.messages)

    @property
    def last(self):
        return self.messages[-1]


def finite(*values):
    return all(math.isfinite(v) for v in values)
