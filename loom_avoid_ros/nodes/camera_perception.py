"""camera_perception: monocular camera images (or detector boxes) -> LOS angle, LOS rate, loom.

The camera counterpart of perception_emulator: it publishes the same ``perception`` contract,
so the avoidance node is unchanged, and it never sees a range. The obstacle is found in each
image (``core.camera.detect``), or taken from an external detector's boxes; bearing and
apparent size go through the intrinsics of CameraInfo; the robot's heading at the image's
stamp (odometry) turns the bearing into the world-frame LOS angle; a window fit differentiates
(``core.camera_estimation``). An obstacle that leaves through a side of the image is coasted
and then released (``coast_time``, ``release_time``); one that vanishes inside it is lost.

Subscriptions (per camera ``<name>`` of ``camera_names``; default ``camera`` for one camera,
``camera_0`` ... for a ring):
    <name>/image_raw (sensor_msgs/Image, mono8, rectified) and <name>/camera_info
        (sensor_msgs/CameraInfo, no distortion) -- ``input: image``; or
    <name>/detections (geometry_msgs/PolygonStamped) -- ``input: boxes``: one message per
        processed image, header.stamp = the image's stamp; points[0] = (u_min, v_min),
        points[1] = (u_max, v_max) [px] of the obstacle's box; no points = nothing detected.
        Also needs <name>/camera_info.
    odom (nav_msgs/Odometry): the robot's heading at each frame (exact stamp in lockstep;
        otherwise the newest odometry within ``max_odom_age``, extrapolated with its yaw rate).

Publications:
    perception (geometry_msgs/Vector3Stamped): x = lambda [rad] (odometry frame), y =
        lambda-dot [rad/s], z = loom [1/s]; header.stamp = the frame's stamp.
    perception/frame (sensor_msgs/TimeReference): one per frame (as perception_emulator);
        source = detected, warming_up, truncated, no_detection, coasting or releasing.
    perception/theta (std_msgs/Float64): apparent angular size of the obstacle [rad].
    diagnostics (diagnostic_msgs/DiagnosticArray): every ``diagnostics_every`` frames:
        frames, detection rate, frames without a detection, processing time per frame.

Several obstacles (``perception_output: multi``; default ``single``, the one-obstacle
estimate above, unchanged): every blob is tracked with a stable camera-track id and its own
estimator, and each frame goes out as one sensor_msgs/JointState on ``perception/multi``
instead of ``perception`` (the emulator's contract; :mod:`.camera_tracks`); diagnostics add
the track counts. The camera cannot know how many obstacles there are, so there is no
``auto``: the launcher sets ``multi`` for a scenario with several.
"""

from __future__ import annotations

import math
import time
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PolygonStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, TimeReference
from std_msgs.msg import Float64

from ..core.camera import (COAST_MODES, CameraConfig, Detection, PixelGeometry, detect,
                           detection_from_box)
from ..core.camera_estimation import CameraEstimator, Outcome
from ..core.errors import LoomAvoidError
from .common import (EXIT_FLUSH, LOCKSTEP_DEPTH, ThrottledCounter, describe, latched_qos,
                     reliable_qos, require_choice, run_node, sensor_qos, to_nanoseconds, to_stamp,
                     tracker_from_msg)
from .camera_tracks import PERCEPTION_OUTPUTS, CameraTracks
from .image_io import image_to_array, intrinsics_from_info

__all__ = ['CameraPerceptionNode', 'main', 'default_camera_names', 'ESTIMATOR_PARAMETERS',
           'MAX_PENDING_FRAMES']

# detector and estimator settings declared as parameters: (description, low, high)
_FIELDS = {
    'count': ('number of cameras (a ring)', 1, 16),
    'mount_yaw': ("yaw of camera 0's optical axis relative to the robot heading [rad]",
                  -math.pi, math.pi),
    'spacing': ('yaw between neighbouring cameras [rad]; 0: an even ring', 0.0, 2 * math.pi),
    'threshold_sigma': ('foreground threshold in noise stds', 0.0, 100.0),
    'min_contrast': ('smallest foreground excess [DN]', 0.0, 255.0),
    'min_pixels': ('fewest foreground pixels of a detection', 1, 10**6),
    'window': ('fit window of log size and LOS angle [s]', 1e-3, 10.0),
    'fit_order': ('polynomial order of the fit (1 or 2)', 1, 2),
    'min_points': ('fewest detections in the window before publishing', 2, 10**4),
    'max_gap': ('a gap between detections longer than this restarts the fit [s]', 1e-3, 60.0),
    'coast_time': ('out of view through a side: keep publishing the last estimate this long '
                   '[s]; 0: stop at once', 0.0, 60.0),
    'release_time': ('after the coast: publish loom 0 this long so avoidance releases [s]',
                     0.0, 60.0),
}
_INTEGERS = ('count', 'min_pixels', 'fit_order', 'min_points')
ESTIMATOR_PARAMETERS = tuple(_FIELDS)
"""CameraConfig fields this node declares as parameters (plus ``coast_mode``)."""
MAX_PENDING_FRAMES = 50
"""Incomplete frames kept waiting for their other cameras or odometry; older ones drop."""


def default_camera_names(count: int) -> list[str]:
    """``camera`` for one camera, ``camera_0`` ... ``camera_<n-1>`` for a ring."""
    return ['camera'] if count == 1 else [f'camera_{k}' for k in range(count)]


class CameraPerceptionNode(Node):
    """Synchronises the cameras' frames by stamp and publishes camera measurements."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('camera_perception', **kwargs)
        p = self.declare_parameter
        defaults = CameraConfig()
        values: dict[str, Any] = {}
        for name, (text, low, high) in _FIELDS.items():
            integer = name in _INTEGERS
            default = getattr(defaults, name)
            values[name] = p(name, int(default) if integer else float(default), describe(
                text, low=low, high=high, integer=integer, read_only=True)).value
        values['coast_mode'] = p('coast_mode', defaults.coast_mode, describe(
            'out-of-view prediction: hold (last LOS angle and loom) or predict (scale-free '
            'constant relative velocity)', read_only=True)).value
        require_choice('coast_mode', values['coast_mode'], COAST_MODES)
        self._input = p('input', 'image', describe(
            'image: detect in mono8 images; boxes: external detector boxes '
            '(PolygonStamped)', read_only=True)).value
        require_choice('input', self._input, ('image', 'boxes'))
        names = list(p('camera_names', [''], describe(
            'topic namespace of every camera; [""]: camera, or camera_0 ... for a ring',
            read_only=True)).value)
        if names == ['']:
            names = default_camera_names(int(values['count']))
        if len(names) != int(values['count']):
            raise LoomAvoidError(f'parameter camera_names: {len(names)} names for count '
                                 f'{values["count"]}')
        self._names = names
        self._pairing = p('odom_pairing', 'latest', describe(
            'exact: the odometry of equal stamp (simulation); latest: the newest within '
            'max_odom_age, heading extrapolated with its yaw rate', read_only=True)).value
        require_choice('odom_pairing', self._pairing, ('exact', 'latest'))
        self._max_odom_age = p('max_odom_age', 0.1, describe(
            'latest pairing: largest |image stamp - odometry stamp| [s]', low=0.0, high=10.0,
            read_only=True)).value
        lockstep = p('lockstep', False, describe(
            'simulation: inputs and outputs are reliable transient-local', read_only=True)).value
        self._diag_every = p('diagnostics_every', 50, describe(
            'publish diagnostics every this many frames', low=1, high=10**6, integer=True,
            read_only=True)).value
        output = p('perception_output', 'single', describe(
            'single: the one-obstacle estimate on perception (Vector3Stamped); multi: every '
            'blob tracked, sensor_msgs/JointState on perception/multi (name = track id)',
            read_only=True)).value
        require_choice('perception_output', output, PERCEPTION_OUTPUTS)
        self._values = values
        self._config: CameraConfig | None = None
        self._estimator: CameraEstimator | None = None
        self._pixels: dict[int, PixelGeometry] = {}
        self._pending: dict[int, dict[int, Any]] = {}
        self._odom: dict[int, tuple[float, float, float, str]] = {}
        self._rejects = ThrottledCounter(self)
        self.frames = 0
        self.detected = 0
        self.published = 0
        self.outcomes: dict[str, int] = {}
        self._busy = 0.0
        self._busy_max = 0.0

        qos_in = latched_qos(10) if lockstep else sensor_qos(10)
        out = latched_qos(LOCKSTEP_DEPTH) if lockstep else reliable_qos(100)
        self.exit_flush = EXIT_FLUSH if lockstep else 0.0  # run_node: readers ack the tail
        for k, name in enumerate(names):
            self.create_subscription(CameraInfo, f'{name}/camera_info',
                                     lambda m, k=k: self._on_info(k, m), qos_in)
            if self._input == 'image':
                self.create_subscription(Image, f'{name}/image_raw',
                                         lambda m, k=k: self._on_input(k, m), qos_in)
            else:
                self.create_subscription(PolygonStamped, f'{name}/detections',
                                         lambda m, k=k: self._on_input(k, m), qos_in)
        self.create_subscription(Odometry, 'odom', self._on_odom,
                                 latched_qos(100) if lockstep else sensor_qos(50))
        self._tracks = CameraTracks(self, out) if output == 'multi' else None
        if self._tracks is None:
            self._pub = self.create_publisher(Vector3Stamped, 'perception', out)
        self._pub_frame = self.create_publisher(TimeReference, 'perception/frame', out)
        self._pub_theta = self.create_publisher(Float64, 'perception/theta', out)
        self._pub_diag = self.create_publisher(DiagnosticArray, 'diagnostics', 10)

    # inputs -------------------------------------------------------------------------------

    def _on_info(self, k: int, msg: CameraInfo) -> None:
        if k not in self._pixels:
            try:
                intrinsics = intrinsics_from_info(msg)
                hfov = 2.0 * math.atan(0.5 * intrinsics.width / intrinsics.fx)
                if self._config is None:
                    self._config = CameraConfig(width=intrinsics.width,
                                                height=intrinsics.height, hfov=hfov,
                                                **self._values)
                    self._estimator = CameraEstimator(self._config)
                    if self._tracks is not None:
                        self._tracks.start(self._config)
            except LoomAvoidError as exc:
                self._rejects.reject('camera_info', f'{self._names[k]}: {exc}')
                return
            self._pixels[k] = PixelGeometry(intrinsics)
            self._try_frames()

    def _on_input(self, k: int, msg: Any) -> None:
        stamp = to_nanoseconds(msg.header.stamp)
        self._pending.setdefault(stamp, {})[k] = msg
        while len(self._pending) > MAX_PENDING_FRAMES:
            self._pending.pop(min(self._pending))
            self._rejects.reject('incomplete_frame', 'no odometry or camera for '
                                                     f'{MAX_PENDING_FRAMES} frames')
        self._try_frames()

    def _on_odom(self, msg: Odometry) -> None:
        try:
            sample = tracker_from_msg(msg)
        except LoomAvoidError as exc:
            self._rejects.reject('odom_invalid', str(exc))
            return
        stamp = to_nanoseconds(msg.header.stamp)
        self._odom[stamp] = (sample.stamp, sample.yaw, float(msg.twist.twist.angular.z),
                             msg.header.frame_id)
        while len(self._odom) > 200:
            self._odom.pop(min(self._odom))
        self._try_frames()

    def _heading(self, stamp: int) -> tuple[float, str] | None:
        """Heading [rad] and odometry frame at ``stamp`` [ns], or None (not yet known)."""
        if stamp in self._odom:
            _, yaw, _, frame = self._odom[stamp]
            return yaw, frame
        if self._pairing == 'exact' or not self._odom:
            return None
        newest = max(self._odom)
        t_odom, yaw, rate, frame = self._odom[newest]
        age = stamp * 1e-9 - t_odom
        if abs(age) > self._max_odom_age:
            return None
        return yaw + rate * age, frame

    def _try_frames(self) -> None:
        """Process every complete frame, oldest first.

        Complete: an input of every camera with one stamp, each camera's intrinsics known
        (CameraInfo, read once: a camera's calibration does not change), and the heading at
        that stamp.
        """
        n = len(self._names)
        while self._pending:
            stamp = min(self._pending)
            parts = self._pending[stamp]
            complete = len(parts) == n and all(k in self._pixels for k in range(n))
            heading = self._heading(stamp) if complete else None
            if heading is None:
                newer = [s for s in self._pending if s > stamp and len(self._pending[s]) == n]
                if newer and self._pairing == 'latest':
                    self._pending.pop(stamp)            # superseded: a real camera dropped it
                    self._rejects.reject('incomplete_frame', f'frame {stamp} ns incomplete')
                    continue
                return
            self._pending.pop(stamp)
            self._frame(stamp, parts, *heading)
            for s in [s for s in self._odom if s < stamp]:
                del self._odom[s]

    # one frame ------------------------------------------------------------------------------

    def _detect(self, k: int, msg: Any) -> Detection | None | list[Detection]:
        pixels = self._pixels[k]
        if self._tracks is not None:
            return self._tracks.detect(self._input, msg, pixels, self._config, k)
        if self._input == 'image':
            return detect(image_to_array(msg), pixels, self._config, k)
        if len(msg.polygon.points) < 2:
            return None
        a, b = msg.polygon.points[0], msg.polygon.points[1]
        return detection_from_box((a.x, a.y, b.x, b.y), pixels.intrinsics, k)

    def _frame(self, stamp: int, parts: dict[int, Any], heading: float, frame_id: str) -> None:
        start = time.perf_counter()
        t = stamp * 1e-9
        detections = []
        for k in range(len(self._names)):
            try:
                detections.append(self._detect(k, parts[k]))
            except LoomAvoidError as exc:
                self._rejects.reject('bad_input', f'{self._names[k]}: {exc}')
                detections.append(None)
        self.frames += 1
        if self._tracks is not None:
            found = [d for ds in detections if ds for d in ds]
            self.detected += any(not d.truncated for d in found)
            sent, outcome = self._tracks.frame(t, heading, found, frame_id)
            self.published += sent
            est = sent or None
        else:
            est = self._estimator.update(t, heading, detections)
            self.detected += any(d is not None and not d.truncated for d in detections)
            outcome = self._estimator.outcome
        self.outcomes[outcome.value] = self.outcomes.get(outcome.value, 0) + 1
        if est is not None and self._tracks is None:
            msg = Vector3Stamped()
            msg.header.stamp = to_stamp(t)
            msg.header.frame_id = frame_id
            msg.vector.x, msg.vector.y, msg.vector.z = est.los, est.los_rate, est.loom
            self._pub.publish(msg)
            self.published += 1
            if est.outcome is Outcome.DETECTED:
                self._pub_theta.publish(Float64(data=float(est.theta)))
        marker = TimeReference()
        marker.header.stamp = to_stamp(t)
        marker.header.frame_id = frame_id
        marker.time_ref = to_stamp(t) if est is not None else Time(sec=-1)
        marker.source = outcome.value
        self._pub_frame.publish(marker)
        busy = time.perf_counter() - start
        self._busy += busy
        self._busy_max = max(self._busy_max, busy)
        if self.frames % self._diag_every == 0:
            self._publish_diagnostics(t)

    def _publish_diagnostics(self, t: float) -> None:
        status = DiagnosticStatus(name='camera_perception', hardware_id=','.join(self._names))
        rate = self.detected / self.frames
        status.level = DiagnosticStatus.OK if rate > 0.0 else DiagnosticStatus.WARN
        status.message = f'detection rate {100.0 * rate:.1f} %'
        values = {'frames': self.frames, 'detected': self.detected,
                  'frames_without_detection': self.frames - self.detected,
                  'published': self.published,
                  'processing_ms_mean': 1e3 * self._busy / self.frames,
                  'processing_ms_max': 1e3 * self._busy_max,
                  **{f'outcome_{k}': v for k, v in sorted(self.outcomes.items())},
                  **{f'rejected_{k}': v for k, v in sorted(self._rejects.counts.items())},
                  **(self._tracks.diagnostics() if self._tracks is not None else {})}
        status.values = [KeyValue(key=k, value=f'{v:.3f}' if isinstance(v, float) else str(v))
                         for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = to_stamp(t)
        self._pub_diag.publish(msg)

    @property
    def processing_time(self) -> float:
        """Mean wall-clock processing time per frame [s]."""
        return self._busy / self.frames if self.frames else math.nan


def main(args=None) -> int:
    """Entry point of ``ros2 run loom_avoid_ros camera_perception``."""
    return run_node(CameraPerceptionNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
