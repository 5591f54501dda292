"""camera_perception with several obstacles (``perception_output: multi``; helper of the node).

Every blob of every image (``core.camera_tracks.detect_all``), or every box of an external
detector's message, goes to a :class:`~loom_avoid_ros.core.camera_tracks.BlobTracker`; each
frame with at least one track publishing gives one sensor_msgs/JointState on
``perception/multi`` in the emulator's contract (:mod:`.multi_perception`): name = track id
(``track_1`` ...: camera-track ids, not obstacle names; stable while the obstacle is tracked),
position = LOS angle [rad], velocity = LOS rate [rad/s], effort = loom [1/s], in id order.
Boxes input: ``points`` holds (u_min, v_min), (u_max, v_max) of each box in turn.
"""

from __future__ import annotations

from typing import Any

from sensor_msgs.msg import JointState

from ..core.camera import CameraConfig, Detection, PixelGeometry, detection_from_box
from ..core.camera_estimation import Outcome
from ..core.camera_tracks import BlobTracker, detect_all
from ..core.node_params import MULTI_PERCEPTION_TOPIC
from .image_io import image_to_array
from .multi_perception import multi_message

__all__ = ['CameraTracks', 'PERCEPTION_OUTPUTS']

PERCEPTION_OUTPUTS = ('single', 'multi')
"""Values of camera_perception's ``perception_output``."""

# the frame marker's source with several tracks: the first of these any track gave
_PRECEDENCE = (Outcome.DETECTED, Outcome.COASTING, Outcome.RELEASING, Outcome.WARMING_UP,
               Outcome.TRUNCATED, Outcome.NO_DETECTION)


class CameraTracks:
    """The tracker and the perception/multi publisher of a camera_perception node.

    Args:
        node: The node.
        qos: QoS of perception/multi.
    """

    def __init__(self, node: Any, qos: Any) -> None:
        self.node = node
        self.pub = node.create_publisher(JointState, MULTI_PERCEPTION_TOPIC, qos)
        self.tracker: BlobTracker | None = None
        self.frames_by_tracks: dict[int, int] = {}   # frames by number of tracks published

    def start(self, config: CameraConfig) -> None:
        """Create the tracker once the intrinsics are known."""
        self.tracker = BlobTracker(config)

    @staticmethod
    def detect(kind: str, msg: Any, pixels: PixelGeometry, config: CameraConfig,
               camera: int) -> list[Detection]:
        """Every detection of one camera's input (``kind`` image or boxes)."""
        if kind == 'image':
            return detect_all(image_to_array(msg), pixels, config, camera)
        p = msg.polygon.points
        return [detection_from_box((p[i].x, p[i].y, p[i + 1].x, p[i + 1].y),
                                   pixels.intrinsics, camera) for i in range(0, len(p) - 1, 2)]

    def frame(self, t: float, heading: float, detections: list[Detection],
              frame_id: str) -> tuple[bool, Outcome]:
        """Track one frame and publish; (anything published, the frame's outcome)."""
        published = self.tracker.update(t, heading, detections)
        count = len(published)
        self.frames_by_tracks[count] = self.frames_by_tracks.get(count, 0) + 1
        if published:
            self.pub.publish(multi_message(t, frame_id, [
                (tid, est.los, est.los_rate, est.loom) for tid, est in published]))
        outcomes = {tr.estimator.outcome for tr in self.tracker.tracks}
        outcome = next((o for o in _PRECEDENCE if o in outcomes), Outcome.NO_DETECTION)
        return bool(published), outcome

    def diagnostics(self) -> dict[str, int]:
        """Track counts for the node's diagnostics."""
        tr = self.tracker
        out = {'tracks_active': len(tr.tracks) if tr else 0,
               'tracks_created': tr.created if tr else 0,
               'tracks_retired': tr.retired if tr else 0}
        out.update({f'frames_with_{n}_tracks': v for n, v in sorted(
            self.frames_by_tracks.items())})
        return out
