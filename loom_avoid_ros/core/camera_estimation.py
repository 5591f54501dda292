"""LOS angle, LOS rate and loom from camera detections alone: no range, no object size.

The apparent angular radius alpha of a sphere of radius R_o at range rho obeys
sin(alpha) = R_o / rho exactly, so d/dt log sin(alpha) = -rho_dot/rho whatever R_o is: the
loom l = min(rho_dot/rho, 0) (eq. ``loom``) comes from image expansion, and a constant error in
the size scale (e.g. an unknown contrast) cancels. The LOS angle lambda (eq. ``los``) is the
robot's own heading plus the camera's mount yaw plus the detected bearing; it depends on the
relative position only, so it stays smooth while the robot turns fast.

A differentiated pixel measurement needs filtering: :class:`WindowFit` fits a polynomial of
order 1 or 2 over a short window (``CameraConfig.window``) to log sin(alpha) and to the
unwrapped lambda, and reports the fitted value and slope at the newest frame
(``bench/camera_perception.py`` measures window and order).

:class:`CameraEstimator` is what the camera_perception node runs; :class:`CameraPerception`
renders and estimates in one object with the interface of
:class:`~.perception.PerceptionModel`, for the pure-core simulation.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .angles import wrap_angle
from .camera import CameraConfig, CameraRig, Detection, PixelGeometry, detect, ideal_detection
from .errors import ParameterError
from .out_of_view import predict_scale_free
from .perception import Measurement, Reason

__all__ = ['Outcome', 'Estimate', 'WindowFit', 'CameraEstimator', 'CameraPerception',
           'angular_radius', 'PERCEPTION_SOURCES', 'perception_source']


class Outcome(str, enum.Enum):
    """What a camera frame gave (the ``source`` of the perception/frame marker)."""

    DETECTED = 'detected'          # a measurement from this frame's detection
    WARMING_UP = 'warming_up'      # detected, but the fit window has too few frames yet
    TRUNCATED = 'truncated'        # only a blob cut by the image border: not used
    NO_DETECTION = 'no_detection'  # nothing in any image
    COASTING = 'coasting'          # left the view; the last estimate, held or predicted
    RELEASING = 'releasing'        # left the view, coast over: loom 0 so avoidance releases


@dataclass(frozen=True)
class Estimate:
    """One estimate from the camera.

    Attributes:
        stamp: Frame time [s].
        los: LOS angle lambda [rad], world frame (odometry's).
        los_rate: LOS rate [rad/s].
        loom: Loom min(rho_dot/rho, 0) [1/s].
        expansion: Signed -d/dt log sin(alpha) = rho_dot/rho [1/s].
        theta: Apparent angular size 2 alpha of the newest detection [rad] (nan when coasting).
        camera: Camera that saw it (-1 when coasting).
        outcome: DETECTED or COASTING.
    """

    stamp: float
    los: float
    los_rate: float
    loom: float
    expansion: float
    theta: float
    camera: int
    outcome: Outcome


def angular_radius(excess: float, contrast: float) -> float:
    """Angular radius alpha [rad] of a spherical cap of solid angle excess / contrast [sr]."""
    omega = excess / contrast
    return math.acos(max(-1.0, 1.0 - omega / (2.0 * math.pi)))


class WindowFit:
    """Least-squares polynomial fit of several series over a sliding time window.

    Args:
        window: Window length [s]; frames older than the newest minus this are dropped.
        order: Polynomial order (1: straight line, 2: with curvature).
        min_points: Fewest frames before :meth:`fit` answers.
    """

    def __init__(self, window: float, order: int = 1, min_points: int = 3) -> None:
        self.window = window
        self.order = order
        self.min_points = min_points
        self._t: deque[float] = deque()
        self._y: deque[np.ndarray] = deque()

    def __len__(self) -> int:
        return len(self._t)

    def clear(self) -> None:
        """Forget every frame."""
        self._t.clear()
        self._y.clear()

    def add(self, t: float, values: Sequence[float]) -> None:
        """Add a frame at time ``t`` [s]; drop frames that left the window."""
        self._t.append(t)
        self._y.append(np.asarray(values, dtype=float))
        while self._t and self._t[0] < t - self.window - 1e-9:
            self._t.popleft()
            self._y.popleft()

    @property
    def last(self) -> np.ndarray | None:
        """The newest frame's values."""
        return self._y[-1] if self._y else None

    def fit(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(values, slopes) of the fit at the newest frame, or None with too few frames."""
        if len(self._t) < self.min_points:
            return None
        t = np.fromiter(self._t, float) - self._t[-1]
        design = np.vander(t, self.order + 1, increasing=True)
        coef = np.linalg.lstsq(design, np.stack(list(self._y)), rcond=None)[0]
        return coef[0], coef[1]


class CameraEstimator:
    """Detections of one frame of the rig plus the robot's heading -> (lambda, lambda-dot, l).

    Args:
        config: Camera, detector and estimator settings (``count`` cameras at ``yaws``).
        yaws: Mount yaw of every camera [rad] (default: the ring of ``config``).
    """

    def __init__(self, config: CameraConfig, yaws: Sequence[float] | None = None) -> None:
        self.config = config
        self.yaws = np.asarray(config.yaws if yaws is None else yaws, dtype=float)
        self._fit = WindowFit(config.window, config.fit_order, config.min_points)
        self._contrast_sum = 0.0
        self._contrast_weight = 0.0
        self._fallback_contrast: float | None = None
        self._last_seen = -math.inf
        self._last: Estimate | None = None
        self._unwrapped: float | None = None
        self._left_view = False
        self.outcome = Outcome.NO_DETECTION

    def contrast(self) -> float | None:
        """Current estimate of (foreground - background)/background."""
        if self._contrast_weight > 0.0:
            return self._contrast_sum / self._contrast_weight
        return self._fallback_contrast

    @staticmethod
    def choose(detections: Sequence[Detection | None]) -> tuple[Detection | None, bool]:
        """The untruncated detection nearest its optical axis; and whether any was truncated."""
        found = [d for d in detections if d is not None]
        whole = [d for d in found if not d.truncated]
        if not whole:
            return None, bool(found)
        return min(whole, key=lambda d: abs(d.bearing)), False

    def update(self, t: float, heading: float, detections: Sequence[Detection | None]
               ) -> Estimate | None:
        """Ingest frame ``t`` [s] taken at robot heading ``heading`` [rad]; the estimate or None.

        :attr:`outcome` says what the frame gave.
        """
        cfg = self.config
        best, truncated = self.choose(detections)
        if best is None:
            # a blob cut by the border means the obstacle is leaving through a side
            self._left_view = self._left_view or truncated
            return self._missing(t, Outcome.TRUNCATED if truncated else Outcome.NO_DETECTION)
        self._left_view = self._near_side(best)
        if t - self._last_seen > cfg.max_gap:
            self._fit.clear()
            self._unwrapped = None
        self._last_seen = t
        if best.contrast > 0.0:
            if best.pixels >= 49:   # an interior exists: its median is the object's level
                self._contrast_sum += best.contrast * best.pixels
                self._contrast_weight += best.pixels
            else:
                self._fallback_contrast = best.contrast
        contrast = self.contrast()
        if contrast is None or not contrast > 0.0:
            self.outcome = Outcome.WARMING_UP
            return None
        alpha = angular_radius(best.excess, contrast)
        los = float(wrap_angle(heading + self.yaws[best.camera] + best.bearing))
        if self._unwrapped is None:
            self._unwrapped = los
        else:
            self._unwrapped += float(wrap_angle(los - self._unwrapped))
        self._fit.add(t, (self._unwrapped, math.log(max(math.sin(alpha), 1e-12))))
        fitted = self._fit.fit()
        if fitted is None:
            self.outcome = Outcome.WARMING_UP
            return None
        (lam, _), (lam_rate, log_rate) = fitted
        expansion = -float(log_rate)
        self._last = Estimate(t, float(wrap_angle(lam)), float(lam_rate), min(expansion, 0.0),
                              expansion, 2.0 * alpha, best.camera, Outcome.DETECTED)
        self.outcome = Outcome.DETECTED
        return self._last

    def _near_side(self, detection: Detection) -> bool:
        """The detection's box is within a few pixels of the image's left or right side."""
        u0, _, u1, _ = detection.box
        edge = max(2, self.config.width // 100)
        return u0 <= edge or u1 >= self.config.width - 1 - edge

    def _missing(self, t: float, outcome: Outcome) -> Estimate | None:
        """A frame without a usable detection: coast on the last estimate, or nothing.

        Only an obstacle that left through a side of the image is coasted; one that vanished
        inside the image is lost (nothing is published, the controller's stop acts).
        """
        self.outcome = outcome
        last, cfg = self._last, self.config
        if last is None or not self._left_view or last.outcome is not Outcome.DETECTED:
            return None
        tau = t - last.stamp
        if tau > cfg.coast_time:
            if tau > cfg.coast_time + cfg.release_time:
                return None
            self.outcome = Outcome.RELEASING
            return Estimate(t, last.los, 0.0, 0.0, 0.0, math.nan, -1, Outcome.RELEASING)
        if cfg.coast_mode == 'hold':
            los, los_rate, expansion = last.los, 0.0, last.expansion
        else:
            predicted = predict_scale_free(last.los, last.los_rate, last.expansion,
                                           t - last.stamp)
            if predicted is None:
                return None
            los, los_rate, expansion = predicted
        self.outcome = Outcome.COASTING
        return Estimate(t, los, los_rate, min(expansion, 0.0), expansion, math.nan, -1,
                        Outcome.COASTING)


class CameraPerception:
    """Render, detect and estimate in one step: the camera as a perception source.

    Has the ``observe`` interface of :class:`~.perception.PerceptionModel`, so the pure-core
    simulation can use it in place of the tracker emulator; the sim node renders with the same
    :class:`~.camera.CameraRig` and the camera_perception node runs the same detector and
    :class:`CameraEstimator`, so both paths give the same measurements.

    Args:
        config: Camera settings.
        seed: Seed of the image noise streams.
        ideal: Skip the images: an ideal box detector (:func:`~.camera.ideal_detection`)
            reports the silhouette exactly (fast; for long campaigns).
    """

    def __init__(self, config: CameraConfig, seed: int | None = 0, ideal: bool = False
                 ) -> None:
        self.config = config
        self.ideal = bool(ideal)
        self.rig = CameraRig(config, seed)
        self.estimator = CameraEstimator(config)
        self.last_reason = np.int8(int(Reason.INVALID_INPUT))
        self.last_estimate: Estimate | None = None

    @property
    def pixels(self) -> PixelGeometry:
        """Pixel geometry shared by every camera of the rig."""
        return self.rig.pixels

    def process(self, t: float, heading: float, images: Sequence[np.ndarray]) -> Estimate | None:
        """Detect in every image of frame ``t`` [s] and update the estimate."""
        detections = [detect(img, self.rig.pixels, self.config, k) for k, img in
                      enumerate(images)]
        estimate = self.estimator.update(t, heading, detections)
        self.last_estimate = estimate
        return estimate

    def observe(self, t: float, robot_xy: Any, robot_vxy: Any, robot_yaw: Any,
                obstacle_xy: Any, obstacle_vxy: Any) -> list[Measurement]:
        """Render frame ``t``, detect and estimate; a one-element list like PerceptionModel's.

        ``robot_vxy`` and ``obstacle_vxy`` are not used: a camera does not see velocities.
        """
        if self.ideal:
            dx = float(obstacle_xy[0]) - float(robot_xy[0])
            dy = float(obstacle_xy[1]) - float(robot_xy[1])
            c, s = math.cos(float(robot_yaw)), math.sin(float(robot_yaw))
            body = (c * dx + s * dy, -s * dx + c * dy)
            intrinsics = self.rig.intrinsics
            detections = [ideal_detection(self.config, intrinsics, float(yaw), body, k)
                          for k, yaw in enumerate(self.config.yaws)]
            est = self.estimator.update(t, float(robot_yaw), detections)
            self.last_estimate = est
        else:
            images = self.rig.render_all(robot_xy, float(robot_yaw), obstacle_xy)
            est = self.process(t, float(robot_yaw), images)
        ok = est is not None
        reason = np.int8(int(Reason.DETECTED) if ok else int(Reason.OUT_OF_FOV))
        self.last_reason = reason
        nan = np.array(math.nan)
        return [Measurement(stamp=float(t), los=np.array(est.los) if ok else nan,
                            los_rate=np.array(est.los_rate) if ok else nan,
                            loom=np.array(est.loom) if ok else nan, reason=reason)]


PERCEPTION_SOURCES = ('tracker', 'camera')
"""Values of ``--perception``: the tracker-pose emulator or the monocular camera."""


def perception_source(scenario: Any, kind: str | None = None) -> tuple[str, Any]:
    """(name, perception source for :func:`~.simulate.simulate`) of a scenario.

    Args:
        scenario: The scenario.
        kind: ``tracker``, ``camera``, or None: camera if the scenario has a ``camera:``
            section, else tracker.

    Returns:
        ``('tracker', None)`` (simulate's default emulator) or ``('camera', a
        CameraPerception)`` with the scenario's camera (default: one 120 deg camera) and seed;
        with several obstacles a :class:`~.camera_tracks.MultiCameraPerception`.

    Raises:
        ParameterError: An unknown kind.
    """
    if kind is None:
        kind = 'camera' if getattr(scenario, 'camera', None) is not None else 'tracker'
    if kind not in PERCEPTION_SOURCES:
        raise ParameterError('perception', f'{kind!r} is not one of '
                                           f'{", ".join(PERCEPTION_SOURCES)}')
    if kind == 'tracker':
        return kind, None
    config = scenario.camera if scenario.camera is not None else CameraConfig()
    if len(scenario.obstacles) > 1:
        from .camera_tracks import MultiCameraPerception
        return kind, MultiCameraPerception(config, seed=scenario.seed)
    return kind, CameraPerception(config, seed=scenario.seed)
