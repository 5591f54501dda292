"""The avoidance node's lockstep odometry input as bytes (the sim's hot path, nodes/wire.py)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message

from ..core.errors import LoomAvoidError
from ..core.session import OdometrySample
from .wire import odometry_fields, tracker_from_fields

__all__ = ['odometry_bytes_callback']


def odometry_bytes_callback(node: Any) -> Callable[[bytes], None]:
    """The ``odom`` callback of a lockstep avoidance node for a ``raw=True`` subscription.

    It does what the node's ``_on_odom`` does with an Odometry message, reading the fields from
    the serialised bytes (:func:`.wire.odometry_fields`); bytes it cannot read go to
    ``_on_odom`` deserialised.
    """
    def on_bytes(data: bytes) -> None:
        f = odometry_fields(data)
        if f is None:  # not the layout wire.py reads: the ordinary conversion
            return node._on_odom(deserialize_message(data, Odometry))
        node.received['odom'] += 1
        try:
            pose = tracker_from_fields(f)
        except LoomAvoidError as exc:
            return node._rejects.reject('odometry_invalid', str(exc))
        sample = OdometrySample(pose.stamp, pose.x, pose.y, pose.yaw, pose.speed)
        rejection = node.session.check_odometry(sample, node._check_clock())
        if rejection is not None:
            return node._reject(rejection)
        accel = node.session.add_odometry(sample, (f.frame_id, f.child_frame_id))
        node._lock.add_odometry(f.stamp_ns, sample, accel)
        node._run_lockstep()
        return None

    return on_bytes
