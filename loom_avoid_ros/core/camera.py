"""A pinhole camera (or a ring of them) that renders the obstacle, and a detector for its images.

The world the camera sees is simple on purpose: a uniform background and the obstacle, a
sphere of physical radius R_o whose centre is at the camera's height. :class:`CameraRig`
renders it into mono8 images with analytic anti-aliasing (each pixel's coverage of the
sphere's silhouette, so edges move by fractions of a pixel), optional Gaussian blur, exposure
jitter and pixel noise. :func:`detect` finds the obstacle from one image alone (no range, no
R_o): its bearing from the intensity-weighted mean of the pixel rays through the intrinsics,
and its apparent size as the solid angle it covers.

Conventions: camera optical frame x right, y down, z forward; body frame REP-103 (x forward,
y left). A camera mounted at yaw psi_c sees a body-frame bearing beta at the optical-axis angle
beta - psi_c (positive to the left, i.e. toward negative image x).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from .angles import wrap_angle
from .errors import ParameterError

__all__ = ['COAST_MODES', 'CameraConfig', 'Intrinsics', 'Detection', 'CameraRig',
           'PixelGeometry', 'detect', 'detection_from_box', 'ideal_detection',
           'camera_config_from_mapping', 'foreground', 'measure_blob', 'image_for']


COAST_MODES = ('hold', 'predict')
"""Out-of-view policies (``CameraConfig.coast_mode``)."""


@dataclass(frozen=True)
class CameraConfig:
    """A camera (or a ring of ``count`` equal cameras), its world, detector and estimator.

    Attributes:
        width: Image width [px].
        height: Image height [px].
        hfov: Horizontal field of view of one camera [rad].
        count: Number of cameras in a ring; camera k looks at mount_yaw + 2 pi k / count.
        mount_yaw: Yaw of camera 0's optical axis relative to the robot heading [rad].
        object_radius: R_o, physical radius of the obstacle [m]; only the renderer uses it.
        background: Background intensity [DN].
        foreground: Obstacle intensity [DN].
        noise_std: Std of Gaussian pixel noise [DN].
        blur_sigma: Std of the Gaussian blur (optics, motion) [px]; 0: none.
        exposure_jitter: Relative std of a per-frame gain on the whole image.
        threshold_sigma: Detector: a pixel is foreground above background + this many noise
            stds (and at least ``min_contrast``).
        min_contrast: Detector: smallest foreground excess [DN].
        min_pixels: Detector: fewest foreground pixels of a detection.
        window: Estimator: length of the fit window of log size and LOS angle [s].
        fit_order: Estimator: polynomial order of the window fit (1 or 2).
        min_points: Estimator: fewest detections in the window before it publishes.
        max_gap: Estimator: a gap between detections longer than this restarts the fit [s].
        coast_time: Out-of-view policy: how long after the obstacle left the view the last
            estimate keeps being published [s]; 0: not at all (the controller's
            stale-perception stop acts at once). After it, the stop acts.
        coast_mode: ``hold``: the last LOS angle and loom, LOS rate 0 (the escape goes on
            straight away from where the obstacle was last seen); ``predict``: a scale-free
            constant-relative-velocity prediction (:mod:`.out_of_view`).
        release_time: Out-of-view policy: after the coast, publish loom 0 (at the held LOS
            angle) this long [s], so the controller releases and tracking resumes; 0: no
            release phase (the stale-perception stop acts after the coast). Only for an
            obstacle that left through a side of the image; one that vanished inside the
            image is lost, and the stop acts at once.
        spacing: Yaw between neighbouring cameras [rad]; 0: an even ring (2 pi / count).
    """

    width: int = 640
    height: int = 480
    hfov: float = math.radians(120.0)
    count: int = 1
    mount_yaw: float = 0.0
    object_radius: float = 0.3
    background: float = 60.0
    foreground: float = 200.0
    noise_std: float = 0.0
    blur_sigma: float = 0.0
    exposure_jitter: float = 0.0
    threshold_sigma: float = 5.0
    min_contrast: float = 12.0
    min_pixels: int = 2
    window: float = 0.4
    fit_order: int = 2
    min_points: int = 10
    max_gap: float = 0.3
    coast_time: float = 2.0
    coast_mode: str = 'predict'
    release_time: float = 2.0
    spacing: float = 0.0

    def __post_init__(self) -> None:
        for name in ('width', 'height', 'count', 'min_pixels', 'fit_order', 'min_points'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    value != int(value) or value < 1:
                raise ParameterError(name, f'must be a positive integer, got {value!r}')
            object.__setattr__(self, name, int(value))
        if self.width < 8 or self.height < 8:
            raise ParameterError('width', 'images must be at least 8 x 8 px')
        if not 0.0 < self.hfov < math.radians(170.0):
            raise ParameterError('hfov', f'must be in (0, 170 deg) for a pinhole camera, got '
                                         f'{self.hfov!r} rad')
        if self.fit_order not in (1, 2):
            raise ParameterError('fit_order', f'must be 1 or 2, got {self.fit_order}')
        if self.min_points < self.fit_order + 2:
            raise ParameterError('min_points', f'must be >= fit_order + 2 = '
                                               f'{self.fit_order + 2}')
        for name in ('object_radius', 'window', 'max_gap'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(name, f'must be finite and > 0, got {value!r}')
        for name in ('noise_std', 'blur_sigma', 'exposure_jitter', 'threshold_sigma',
                     'min_contrast', 'coast_time', 'release_time'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ParameterError(name, f'must be finite and >= 0, got {value!r}')
        if not (0.0 <= self.background < self.foreground <= 255.0):
            raise ParameterError('foreground', 'need 0 <= background < foreground <= 255 DN')
        if not math.isfinite(self.mount_yaw):
            raise ParameterError('mount_yaw', 'must be finite')
        if self.coast_mode not in COAST_MODES:
            raise ParameterError('coast_mode', f'must be one of {", ".join(COAST_MODES)}, got '
                                               f'{self.coast_mode!r}')
        if not (math.isfinite(self.spacing) and 0.0 <= self.spacing <= 2.0 * math.pi):
            raise ParameterError('spacing', f'must be in [0, 2 pi] rad, got {self.spacing!r}')

    @property
    def yaws(self) -> np.ndarray:
        """Mount yaw of every camera of the ring [rad], wrapped."""
        k = np.arange(self.count)
        step = self.spacing if self.spacing > 0.0 else 2.0 * np.pi / self.count
        return np.asarray(wrap_angle(self.mount_yaw + step * k))


_DEGREES = ('hfov', 'mount_yaw', 'spacing')


def camera_config_from_mapping(data: Mapping[str, Any], where: str = 'camera') -> CameraConfig:
    """A :class:`CameraConfig` from a scenario's ``camera:`` mapping (degrees as ``*_deg``).

    ``hfov_deg``, ``mount_yaw_deg`` and ``spacing_deg`` may replace the fields in [rad].

    Raises:
        ParameterError: Unknown keys, non-numbers or unphysical values (names the key).
    """
    known = {f.name for f in fields(CameraConfig)}
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        name = key[:-4] if key.endswith('_deg') and key[:-4] in _DEGREES else key
        if name not in known:
            raise ParameterError(f'{where}.{key}', f'unknown key (known: '
                                                   f'{", ".join(sorted(known))})')
        if name == 'coast_mode':
            kwargs[name] = value
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f'{where}.{key}', f'expected a number, got {value!r}')
        kwargs[name] = math.radians(value) if name != key else value
    try:
        return CameraConfig(**kwargs)
    except ParameterError as exc:
        raise ParameterError(f'{where}.{exc.field}', exc.reason) from None


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics (no distortion), as sensor_msgs/CameraInfo's K holds them.

    Attributes:
        width: Image width [px].
        height: Image height [px].
        fx: Focal length along x [px].
        fy: Focal length along y [px].
        cx: Principal point x [px] (pixel u's centre is at u + 0.5).
        cy: Principal point y [px].
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fov(cls, width: int, height: int, hfov: float) -> Intrinsics:
        """Square pixels, principal point at the image centre, horizontal FOV ``hfov`` [rad]."""
        f = 0.5 * width / math.tan(0.5 * hfov)
        return cls(int(width), int(height), f, f, 0.5 * width, 0.5 * height)

    def k_matrix(self) -> list[float]:
        """Row-major 3x3 camera matrix K (CameraInfo.k)."""
        return [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0]

    @classmethod
    def from_k(cls, width: int, height: int, k: Any) -> Intrinsics:
        """From CameraInfo's width, height and K.

        Raises:
            ParameterError: Non-positive focal lengths or image size.
        """
        fx, fy, cx, cy = float(k[0]), float(k[4]), float(k[2]), float(k[5])
        if not (width > 0 and height > 0 and fx > 0 and fy > 0):
            raise ParameterError('camera_info', f'invalid intrinsics: {width}x{height}, '
                                                f'fx {fx}, fy {fy}')
        return cls(int(width), int(height), fx, fy, cx, cy)


class PixelGeometry:
    """Per-pixel unit rays, solid angles and angular pitch of one camera (computed once)."""

    def __init__(self, intrinsics: Intrinsics) -> None:
        self.intrinsics = k = intrinsics
        x = (np.arange(k.width) + 0.5 - k.cx) / k.fx
        y = (np.arange(k.height) + 0.5 - k.cy) / k.fy
        xx, yy = np.meshgrid(x, y)
        norm = np.sqrt(xx * xx + yy * yy + 1.0)
        self.rays = np.stack((xx / norm, yy / norm, 1.0 / norm), axis=-1)   # (H, W, 3)
        # solid angle of a pixel: cos^3 of its off-axis angle / (fx fy)   [sr]
        self.solid_angle = self.rays[..., 2] ** 3 / (k.fx * k.fy)
        self.pitch = np.sqrt(self.solid_angle)                               # [rad]


def _blur(image: np.ndarray, sigma: float) -> np.ndarray:
    """Separable Gaussian blur of a float image (edges replicated)."""
    radius = max(1, math.ceil(3.0 * sigma))
    taps = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma) ** 2)
    taps /= taps.sum()
    out = image
    for axis in (0, 1):
        padded = np.pad(out, [(radius, radius) if a == axis else (0, 0) for a in (0, 1)],
                        mode='edge')
        n = out.shape[axis]
        acc = np.zeros_like(out)
        for i, w in enumerate(taps):
            acc += w * (padded[i:i + n] if axis == 0 else padded[:, i:i + n])
        out = acc
    return out


class CameraRig:
    """Renders what each camera of a ring sees of the obstacle sphere.

    Args:
        config: Cameras, world and image realism.
        seed: Seed of the noise and exposure streams (one per camera, independent).
    """

    def __init__(self, config: CameraConfig, seed: int | None = 0) -> None:
        self.config = config
        self.intrinsics = Intrinsics.from_fov(config.width, config.height, config.hfov)
        self.pixels = PixelGeometry(self.intrinsics)
        self._yaws = [float(y) for y in config.yaws]
        streams = np.random.SeedSequence(seed).spawn(config.count)
        self._rngs = [np.random.default_rng(s) for s in streams]

    def render_all(self, robot_xy: Any, robot_yaw: float, obstacle_xy: Any) -> list[np.ndarray]:
        """Every camera's mono8 image (H, W) of the obstacle at ``obstacle_xy`` [m]."""
        dx = float(obstacle_xy[0]) - float(robot_xy[0])
        dy = float(obstacle_xy[1]) - float(robot_xy[1])
        c, s = math.cos(robot_yaw), math.sin(robot_yaw)
        body = (c * dx + s * dy, -s * dx + c * dy)
        return [self.render(k, body) for k in range(self.config.count)]

    def render_scene(self, robot_xy: Any, robot_yaw: float, obstacles_xy: Any
                     ) -> list[np.ndarray]:
        """Every camera's image of several spheres at ``obstacles_xy`` [m] (a list of (x, y)).

        Nearer spheres hide farther ones (:meth:`render_many`). One obstacle gives exactly
        :meth:`render_all`'s images (same noise streams, bit-identical).
        """
        c, s = math.cos(robot_yaw), math.sin(robot_yaw)
        bodies = []
        for xy in obstacles_xy:
            dx = float(xy[0]) - float(robot_xy[0])
            dy = float(xy[1]) - float(robot_xy[1])
            bodies.append((c * dx + s * dy, -s * dx + c * dy))
        return [self.render_many(k, bodies) for k in range(self.config.count)]

    def render_many(self, index: int, bodies_xy: list[tuple[float, float]]) -> np.ndarray:
        """Camera ``index``'s image of spheres centred at ``bodies_xy`` [m] (body frame).

        Occlusion by the painter's rule on coverage: farthest first, each nearer sphere's
        coverage c replaces that fraction of what is behind it (cover = c + (1 - c) cover).
        Every sphere has the same intensity, so two overlapping spheres form one blob.
        One sphere: :meth:`render`.
        """
        if len(bodies_xy) == 1:
            return self.render(index, bodies_xy[0])
        rois = [r for r in (self._roi(index, b) for b in
                            sorted(bodies_xy, key=lambda b: -math.hypot(*b))) if r is not None]
        return self._compose(index, rois)

    def render(self, index: int, body_xy: tuple[float, float]) -> np.ndarray:
        """Camera ``index``'s image of the sphere centred at ``body_xy`` [m] (body frame)."""
        roi = self._roi(index, body_xy)
        return self._compose(index, [] if roi is None else [roi])

    def _cover(self, roi: Any) -> np.ndarray:
        """Coverage in [0, 1] of each pixel of ``roi``'s box by its sphere's silhouette."""
        v0, v1, u0, u1, centre, alpha = roi
        rays = self.pixels.rays[v0:v1, u0:u1]
        chord = np.linalg.norm(rays - centre, axis=-1)
        gamma = 2.0 * np.arcsin(np.minimum(chord * 0.5, 1.0))
        return np.clip(0.5 + (alpha - gamma) / self.pixels.pitch[v0:v1, u0:u1], 0.0, 1.0)

    def _compose(self, index: int, rois: list[Any]) -> np.ndarray:
        """The image of the spheres of ``rois`` (farthest first), noise and gain drawn."""
        cfg, k = self.config, self.intrinsics
        rng = self._rngs[index]
        gain = 1.0 + cfg.exposure_jitter * rng.standard_normal() if cfg.exposure_jitter else 1.0
        patch = None
        if len(rois) == 1:
            v0, v1, u0, u1 = rois[0][:4]
            cover = self._cover(rois[0])
        elif rois:
            v0, v1 = min(r[0] for r in rois), max(r[1] for r in rois)
            u0, u1 = min(r[2] for r in rois), max(r[3] for r in rois)
            cover = np.zeros((v1 - v0, u1 - u0))
            for r in rois:
                box = cover[r[0] - v0:r[1] - v0, r[2] - u0:r[3] - u0]
                near = self._cover(r)
                box[...] = near + (1.0 - near) * box
        if rois:
            patch = cfg.background + (cfg.foreground - cfg.background) * cover
            if cfg.blur_sigma > 0.0:
                patch = _blur(patch, cfg.blur_sigma)
        if cfg.noise_std == 0.0 and gain == 1.0:
            # the common noise-free case: only the object's box is computed in floats
            frame8 = np.full((k.height, k.width), int(round(cfg.background)), dtype=np.uint8)
            if patch is not None:
                frame8[v0:v1, u0:u1] = np.clip(np.rint(patch), 0, 255).astype(np.uint8)
            return frame8
        frame = np.full((k.height, k.width), cfg.background, dtype=np.float32)
        if patch is not None:
            frame[v0:v1, u0:u1] = patch
        if gain != 1.0:
            frame *= np.float32(gain)
        if cfg.noise_std > 0.0:
            frame += np.float32(cfg.noise_std) * rng.standard_normal(frame.shape,
                                                                     dtype=np.float32)
        return np.clip(np.rint(frame), 0, 255).astype(np.uint8)

    def _roi(self, index: int, body_xy: tuple[float, float]):
        """Pixel box (v0, v1, u0, u1), optical-frame centre ray and angular radius, or None."""
        cfg, k = self.config, self.intrinsics
        rng_m = math.hypot(*body_xy)
        if not rng_m > cfg.object_radius:
            return None                                   # inside the object: nothing to see
        alpha = math.asin(cfg.object_radius / rng_m)      # angular radius [rad]
        rel = float(wrap_angle(math.atan2(body_xy[1], body_xy[0]) - self._yaws[index]))
        # the silhouette is a cone of half-angle alpha around the centre ray
        if abs(rel) - alpha >= 0.5 * math.pi:
            return None                                   # wholly behind the image plane
        centre = np.array([-math.sin(rel), 0.0, math.cos(rel)])
        margin = 2 + math.ceil(3.0 * cfg.blur_sigma)
        lo, hi = rel - alpha, rel + alpha
        limit = 0.5 * math.pi - 1e-3
        # columns: image x = -tan(angle); clamp angles that reach the image plane's horizon
        xs = [-math.tan(max(-limit, min(limit, a))) for a in (lo, hi)]
        u_lo = math.floor(k.cx + k.fx * min(xs)) - margin
        u_hi = math.ceil(k.cx + k.fx * max(xs)) + margin
        # rows: the silhouette's vertical semi-axis f sin(alpha) / sqrt(cos^2 rel - sin^2 alpha)
        # (an ellipse for a cone in front of the image plane), with 5 % to spare
        room = math.cos(rel) ** 2 - math.sin(alpha) ** 2
        half = 1.05 * k.fy * math.sin(alpha) / math.sqrt(room) if room > 1e-6 else k.height
        v_lo = math.floor(k.cy - half) - margin
        v_hi = math.ceil(k.cy + half) + margin
        u0, u1 = max(0, u_lo), min(k.width, u_hi + 1)
        v0, v1 = max(0, v_lo), min(k.height, v_hi + 1)
        if u0 >= u1 or v0 >= v1:
            return None
        return v0, v1, u0, u1, centre, alpha


@dataclass(frozen=True)
class Detection:
    """The obstacle found in one image (camera optical frame).

    Attributes:
        camera: Index of the camera in the ring.
        bearing: Angle of the obstacle's centre from the optical axis, positive left [rad].
        elevation: Angle above the optical axis [rad].
        excess: Sum of (intensity - background)/background x pixel solid angle [sr]: the
            covered solid angle times the (unknown) contrast; exposure-invariant.
        contrast: (foreground - background)/background: the median of interior pixels, or
            the brightest pixel of a blob too small for an interior (an underestimate).
        pixels: Foreground pixel count.
        box: (u0, v0, u1, v1) bounding box of the foreground [px], inclusive.
        truncated: The blob touches the image border (bearing and size are biased).
    """

    camera: int
    bearing: float
    elevation: float
    excess: float
    contrast: float
    pixels: int
    box: tuple[int, int, int, int]
    truncated: bool


def _best_run(counts: np.ndarray) -> tuple[int, int] | None:
    """Inclusive index range of the contiguous run of nonzero counts with the largest sum."""
    nz = counts > 0
    if not nz.any():
        return None
    edges = np.flatnonzero(np.diff(np.concatenate(([0], nz.view(np.int8), [0]))))
    starts, ends = edges[::2], edges[1::2]
    sums = np.array([counts[a:b].sum() for a, b in zip(starts, ends)])
    i = int(np.argmax(sums))
    return int(starts[i]), int(ends[i]) - 1


def foreground(img: np.ndarray, config: CameraConfig) -> tuple[float, np.ndarray]:
    """Background level [DN] (median of a sparse grid) and the foreground mask of an image.

    Foreground: above background + max(threshold_sigma x noise (the grid's MAD), min_contrast).
    """
    grid = img[3::8, 3::8].astype(float)
    bg = float(np.median(grid))
    sigma = 1.4826 * float(np.median(np.abs(grid - bg)))
    threshold = bg + max(config.threshold_sigma * sigma, config.min_contrast)
    return bg, img > threshold



def image_for(image: np.ndarray, pixels: PixelGeometry) -> np.ndarray:
    """The image as an array, checked against the size of ``pixels``' intrinsics.

    Raises:
        ParameterError: The image is not ``width x height`` of the intrinsics.
    """
    img = np.asarray(image)
    h, w = img.shape
    if (h, w) != (pixels.intrinsics.height, pixels.intrinsics.width):
        raise ParameterError('image', f'{w}x{h} image for {pixels.intrinsics.width}x'
                                      f'{pixels.intrinsics.height} intrinsics')
    return img

def detect(image: np.ndarray, pixels: PixelGeometry, config: CameraConfig,
           camera: int = 0) -> Detection | None:
    """Find the obstacle in a mono8 image; None if nothing stands out of the background.

    Background level and noise come from a sparse grid of the image (median and MAD), the
    foreground is every pixel above background + max(threshold_sigma x noise, min_contrast);
    the blob is the contiguous run of such columns (then rows) with the most pixels. Bearing
    and size use every pixel of the box plus a margin, weighted by its excess intensity, so
    blur and anti-aliased edges add sub-pixel information instead of being thresholded away.
    """
    img = image_for(image, pixels)
    bg, mask = foreground(img, config)
    cols = _best_run(np.count_nonzero(mask, axis=0))
    if cols is None:
        return None
    u0, u1 = cols
    rows = _best_run(np.count_nonzero(mask[:, u0:u1 + 1], axis=1))
    if rows is None:
        return None
    v0, v1 = rows
    blob = mask[v0:v1 + 1, u0:u1 + 1]
    return measure_blob(img, pixels, config, bg, blob, (u0, v0, u1, v1), camera)


def measure_blob(img: np.ndarray, pixels: PixelGeometry, config: CameraConfig, bg: float,
                 blob: np.ndarray, box: tuple[int, int, int, int], camera: int = 0,
                 ignore: np.ndarray | None = None) -> Detection | None:
    """The :class:`Detection` of one blob; None if too small or not brighter than ``bg``.

    Args:
        img: The mono8 image.
        pixels: Its pixel geometry.
        config: Detector settings (``min_pixels``).
        bg: Background level [DN].
        blob: Foreground mask of the blob inside ``box``.
        box: (u0, v0, u1, v1) of the blob [px], inclusive.
        camera: Camera index.
        ignore: Full-image mask of pixels left out of the weighted sums (other blobs).
    """
    h, w = img.shape
    u0, v0, u1, v1 = box
    count = int(np.count_nonzero(blob))
    if count < config.min_pixels or bg <= 0.0:
        return None
    truncated = u0 == 0 or v0 == 0 or u1 == w - 1 or v1 == h - 1
    margin = max(3, (max(u1 - u0, v1 - v0) + 1) // 4)
    a0, a1 = max(0, u0 - margin), min(w, u1 + margin + 1)
    b0, b1 = max(0, v0 - margin), min(h, v1 + margin + 1)
    excess = (img[b0:b1, a0:a1].astype(float) - bg) / bg
    weight = excess * pixels.solid_angle[b0:b1, a0:a1]
    if ignore is not None:
        weight[ignore[b0:b1, a0:a1]] = 0.0
    total = float(weight.sum())
    if not total > 0.0:
        return None
    ray = np.tensordot(weight, pixels.rays[b0:b1, a0:a1], axes=([0, 1], [0, 1]))
    bearing = math.atan2(-ray[0], ray[2])
    elevation = math.atan2(-ray[1], math.hypot(ray[0], ray[2]))
    # interior: foreground pixels whose 4-neighbours are foreground too, twice eroded
    inner = blob
    for _ in range(2):
        core = np.zeros_like(inner)
        core[1:-1, 1:-1] = (inner[1:-1, 1:-1] & inner[:-2, 1:-1] & inner[2:, 1:-1]
                            & inner[1:-1, :-2] & inner[1:-1, 2:])
        inner = core
    interior = img[v0:v1 + 1, u0:u1 + 1][inner]
    level = float(np.median(interior)) if interior.size >= 9 else float(img[v0:v1 + 1,
                                                                              u0:u1 + 1].max())
    contrast = (level - bg) / bg
    return Detection(camera, bearing, elevation, total, contrast, count, (u0, v0, u1, v1),
                     truncated)


def detection_from_box(box: tuple[float, float, float, float], intrinsics: Intrinsics,
                       camera: int = 0) -> Detection:
    """A :class:`Detection` from an external detector's bounding box (u0, v0, u1, v1) [px].

    The rays through the box's left and right edges (through the intrinsics) are the tangents
    of the object's silhouette in the horizontal plane: the bearing is their mean and the
    angular radius alpha half their angle -- exact for a sphere, whatever the perspective
    stretch of its image. The size is reported as the solid angle of a cap of radius alpha
    with contrast 1. A box touching the image's left or right border is flagged truncated.

    Raises:
        ParameterError: An empty or inverted box.
    """
    u0, v0, u1, v1 = (float(c) for c in box)
    if not (u1 > u0 and v1 > v0):
        raise ParameterError('box', f'empty or inverted box {box!r}')
    k = intrinsics
    left = math.atan(-(u0 - k.cx) / k.fx)
    right = math.atan(-(u1 - k.cx) / k.fx)
    alpha = 0.5 * (left - right)
    bearing = 0.5 * (left + right)
    elevation = -math.atan((0.5 * (v0 + v1) - k.cy) / k.fy)
    omega = 2.0 * math.pi * (1.0 - math.cos(alpha))
    truncated = u0 <= 0.5 or u1 >= k.width - 0.5
    return Detection(camera, bearing, elevation, omega, 1.0,
                     int((u1 - u0) * (v1 - v0)), (int(u0), int(v0), int(u1), int(v1)),
                     truncated)


def ideal_detection(config: CameraConfig, intrinsics: Intrinsics, yaw: float,
                    body_xy: tuple[float, float], camera: int = 0) -> Detection | None:
    """What an ideal box detector reports of the sphere at ``body_xy`` [m] (body frame).

    The silhouette's horizontal tangents through the pinhole give the box edges exactly (no
    rendering, no pixel quantisation), then :func:`detection_from_box` turns the box into a
    detection, truncated when the silhouette crosses the image's left or right side. It is the
    fast stand-in for rendering plus :func:`detect` in long campaigns
    (``CameraPerception(..., ideal=True)``); on noise-free images the two agree to a fraction of
    a pixel (``test_camera_ideal.py``).

    Args:
        config: Camera (its ``object_radius`` draws the sphere).
        intrinsics: The camera's intrinsics.
        yaw: The camera's mount yaw [rad].
        body_xy: Obstacle centre in the body frame [m].
        camera: Index of the camera in the ring.

    Returns:
        The detection, or None when no part of the sphere is in the image.
    """
    rng_m = math.hypot(*body_xy)
    if not rng_m > config.object_radius:
        return None
    alpha = math.asin(config.object_radius / rng_m)
    rel = float(wrap_angle(math.atan2(body_xy[1], body_xy[0]) - yaw))
    k = intrinsics
    edge = math.atan(k.cx / k.fx)   # angle of the image's left/right side
    if rel - alpha >= edge or rel + alpha <= -edge or abs(rel) - alpha >= 0.5 * math.pi:
        return None
    limit = 0.5 * math.pi - 1e-3
    u0 = k.cx - k.fx * math.tan(min(limit, rel + alpha))
    u1 = k.cx - k.fx * math.tan(max(-limit, rel - alpha))
    room = math.cos(rel) ** 2 - math.sin(alpha) ** 2
    half = k.fy * math.sin(alpha) / math.sqrt(room) if room > 1e-6 else 0.5 * k.height
    u0, u1 = max(0.0, u0), min(float(k.width), u1)
    v0, v1 = max(0.0, k.cy - half), min(float(k.height), k.cy + half)
    if not (u1 > u0 and v1 > v0):
        return None
    return detection_from_box((u0, v0, u1, v1), k, camera)
