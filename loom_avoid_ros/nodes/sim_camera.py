"""The simulator's cameras: render every step and publish Image, CameraInfo and PNG.

Used by the sim node when the scenario has a ``camera:`` section or its ``perception``
parameter is ``camera``. Each camera ``<name>`` (``camera``, or ``camera_0`` ... for a ring)
publishes, stamped with the step's sim time:
    <name>/image_raw (sensor_msgs/Image, mono8), <name>/camera_info (sensor_msgs/CameraInfo),
    <name>/image_raw/compressed (sensor_msgs/CompressedImage, PNG; only when ``compressed``,
    for bags: the raw images of one 640x480 camera are 15 MB per simulated second).
The renderer is :class:`~loom_avoid_ros.core.camera.CameraRig` seeded with the scenario's
seed, as in the pure-core simulation, so both paths see the same images; with several
obstacles it renders them all (:meth:`SimCamera.publish_scene`).
"""

from __future__ import annotations

from typing import Any

from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

from ..core.camera import CameraConfig, CameraRig
from .camera_perception import default_camera_names
from .image_io import array_to_image, camera_info, compressed_png

__all__ = ['SimCamera']


class SimCamera:
    """Publishers and renderer of the simulated cameras of one sim node.

    Args:
        node: The sim node.
        config: The cameras.
        seed: Seed of the image noise (the scenario's seed).
        qos: QoS of the publishers.
        compressed: Also publish PNG CompressedImage.
    """

    def __init__(self, node: Node, config: CameraConfig, seed: int, qos: Any,
                 compressed: bool = False) -> None:
        self.config = config
        self.rig = CameraRig(config, seed)
        self.names = default_camera_names(config.count)
        self._image = [node.create_publisher(Image, f'{n}/image_raw', qos) for n in self.names]
        self._info = [node.create_publisher(CameraInfo, f'{n}/camera_info', qos)
                      for n in self.names]
        self._png = [node.create_publisher(CompressedImage, f'{n}/image_raw/compressed', qos)
                     for n in self.names] if compressed else []

    def ready(self) -> bool:
        """Every raw image and CameraInfo topic (and PNG topic) has a subscriber."""
        return all(p.get_subscription_count() >= 1 for p in self._image + self._info
                   + self._png)

    def publish(self, stamp: Any, robot: Any, obstacle: Any) -> None:
        """Render the state and publish every camera's messages stamped ``stamp``."""
        images = self.rig.render_all(robot.position_xy(), float(robot.yaw),
                                     obstacle.position_xy())
        self._send(stamp, images)

    def publish_scene(self, stamp: Any, robot: Any, obstacles: list[Any]) -> None:
        """Render several obstacles (nearer over farther) and publish, stamped ``stamp``."""
        self._send(stamp, self.rig.render_scene(robot.position_xy(), float(robot.yaw),
                                                [o.position_xy() for o in obstacles]))

    def _send(self, stamp: Any, images: list[Any]) -> None:
        for k, image in enumerate(images):
            frame = f'{self.names[k]}_optical'
            self._info[k].publish(camera_info(self.rig.intrinsics, stamp, frame))
            self._image[k].publish(array_to_image(image, stamp, frame))
            if self._png:
                self._png[k].publish(compressed_png(image, stamp, frame))
