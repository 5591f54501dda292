"""Several obstacles in the camera: blob detection, tracks with stable ids, one estimator each.

:func:`detect_all` labels the foreground of an image into 8-connected components (run-length
labelling in numpy, no OpenCV) and measures each as :func:`~.camera.detect` measures its one
blob (the other blobs' pixels left out of the weighted sums). :class:`BlobTracker` keeps ids
across frames: every track predicts its world LOS angle and log apparent size from its
estimate, detections are assigned greedily by a gated cost (bearing and size), a detection no
track takes opens a new track, and a track unseen for longer than ``max_gap`` whose estimator
publishes nothing (no coast or release phase left) is retired. Each track runs its own
:class:`~.camera_estimation.CameraEstimator`, so a track is exactly the single-obstacle
estimate of its blob, out-of-view policy included.

Ids are camera-track ids (``track_1``, ``track_2``, ... in order of creation), not the
scenario's obstacle names: the camera cannot know which obstacle is which, and the controller
needs no identity, only ids that stay the same while an obstacle is tracked (the selection
rule of :mod:`.multi_threat` and the per-id staleness key on them).

Limits (docs/camera.md): spheres of equal intensity that overlap in the image form one blob
(the farther one is occluded): that blob keeps the track it is nearest, its size jumps (a loom
spike on that track), and the hidden track is retired after ``max_gap``; when the two separate
again, one of them gets a new id. An id is never reused.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .angles import wrap_angle
from .camera import (CameraConfig, CameraRig, Detection, PixelGeometry, foreground, image_for,
                     measure_blob)
from .camera_estimation import CameraEstimator, Estimate, Outcome, angular_radius
from .errors import ParameterError
from .perception import Measurement, Reason

__all__ = ['label_components', 'detect_all', 'TrackerConfig', 'Track', 'BlobTracker',
           'MultiCameraPerception', 'TRACK_PREFIX']

TRACK_PREFIX = 'track_'
"""Ids of camera tracks: ``track_1``, ``track_2``, ..."""


def label_components(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """8-connected components of a boolean image: (labels, count); labels 1..count, 0 empty.

    Run-length labelling: the foreground runs of every row, runs of neighbouring rows that
    touch (diagonals included) joined by union-find; labels in raster order of first pixel.
    """
    labels, count, _, _ = _label_runs(mask)
    return labels, count


def _label_runs(mask: np.ndarray) -> tuple[np.ndarray, int, np.ndarray, np.ndarray]:
    """:func:`label_components` with each label's bounding box and pixel count.

    Returns (labels, count, boxes, sizes): boxes (u0, v0, u1, v1) inclusive, shape (count, 4);
    sizes shape (count + 1,), index 0 (background) counted as 0. Boxes and sizes come from the
    runs, so a blob is located without a scan of the whole image.
    """
    m = np.asarray(mask, dtype=bool)
    h, w = m.shape
    padded = np.zeros((h, w + 2), dtype=np.int8)
    padded[:, 1:-1] = m
    # every row's edges alternate start, end (the padding is empty): one scan finds both
    edge_rows, edge_cols = np.nonzero(np.diff(padded, axis=1))
    rows, starts, ends = edge_rows[::2], edge_cols[::2], edge_cols[1::2]   # ends exclusive
    n = len(rows)
    parent = list(range(n))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    first = np.searchsorted(rows, np.arange(h + 1))   # runs of row r: first[r]:first[r + 1]
    for r in range(1, h):
        lo, hi = first[r - 1], first[r]
        if lo == hi:
            continue
        for i in range(first[r], first[r + 1]):
            for j in range(lo, hi):
                if starts[j] <= ends[i] and ends[j] >= starts[i]:   # touch, diagonals too
                    a, b = root(i), root(j)
                    if a != b:
                        parent[max(a, b)] = min(a, b)
    labels = np.zeros((h, w), dtype=np.int32)
    ids: dict[int, int] = {}
    run_label = np.empty(n, dtype=np.intp)
    for i in range(n):
        label = ids.setdefault(root(i), len(ids) + 1)
        labels[rows[i], starts[i]:ends[i]] = label
        run_label[i] = label - 1
    count = len(ids)
    boxes = np.empty((count, 4), dtype=np.intp)
    boxes[:, :2], boxes[:, 2:] = np.iinfo(np.intp).max, -1
    np.minimum.at(boxes[:, 0], run_label, starts)
    np.minimum.at(boxes[:, 1], run_label, rows)
    np.maximum.at(boxes[:, 2], run_label, ends - 1)    # ends are exclusive
    np.maximum.at(boxes[:, 3], run_label, rows)
    sizes = np.bincount(run_label + 1, weights=ends - starts, minlength=count + 1)
    return labels, count, boxes, sizes.astype(np.intp)


def detect_all(image: np.ndarray, pixels: PixelGeometry, config: CameraConfig,
               camera: int = 0) -> list[Detection]:
    """Every blob of a mono8 image that stands out of the background, largest first.

    Background and threshold as :func:`~.camera.detect`; each 8-connected component of at
    least ``min_pixels`` is measured by :func:`~.camera.measure_blob` with the other
    components' pixels ignored.
    """
    img = image_for(image, pixels)
    bg, mask = foreground(img, config)
    if not mask.any():
        return []
    labels, count, boxes, sizes = _label_runs(mask)
    blobs = labels > 0 if count > 1 else None    # every blob's pixels, once per image
    out = []
    for label in range(1, count + 1):
        if sizes[label] < config.min_pixels:
            continue
        u0, v0, u1, v1 = (int(k) for k in boxes[label - 1])
        own = labels[v0:v1 + 1, u0:u1 + 1] == label
        others = (labels != label) & blobs if blobs is not None else None
        found = measure_blob(img, pixels, config, bg, own, (u0, v0, u1, v1), camera, others)
        if found is not None:
            out.append(found)
    out.sort(key=lambda d: -d.pixels)
    return out


@dataclass(frozen=True)
class TrackerConfig:
    """Association of detections to tracks.

    Attributes:
        gate_los: Largest |detected - predicted| world LOS angle of a match [rad].
        gate_log_size: Largest |log sin(alpha) - predicted| of a match (untruncated blobs).
        size_weight: Weight of the size term against the bearing term in the cost [rad].
    """

    gate_los: float = 0.15
    gate_log_size: float = 0.7
    size_weight: float = 0.05

    def __post_init__(self) -> None:
        for name in ('gate_los', 'gate_log_size', 'size_weight'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(name, f'must be finite and > 0, got {value!r}')


class Track:
    """One tracked blob: its id, its estimator and what association predicts from.

    Args:
        track_id: The id.
        config: Camera settings of its estimator.
        yaws: Mount yaw of every camera [rad].
    """

    def __init__(self, track_id: str, config: CameraConfig, yaws: Sequence[float]) -> None:
        self.id = track_id
        self.estimator = CameraEstimator(config, yaws)
        self.last_seen = -math.inf
        self.los: float | None = None        # world LOS of the newest detection [rad]
        self.log_size: float | None = None   # log sin(alpha) of the newest untruncated one
        self.estimate: Estimate | None = None    # of the newest frame
        self.detected: Estimate | None = None    # the newest from a detection

    def predict(self, t: float) -> tuple[float, float | None]:
        """(LOS angle [rad], log sin(alpha) or None) expected at ``t`` [s]."""
        los, size, est = self.los, self.log_size, self.detected
        if est is not None and est.stamp >= self.last_seen - 1e-9:
            los = est.los + est.los_rate * (t - est.stamp)
            size = None if size is None else size - est.expansion * (t - self.last_seen)
        return float(los), size


def _log_size(d: Detection) -> float | None:
    """The log sin(alpha) of a detection (its own contrast); None if truncated or unknown."""
    if d.truncated or not d.contrast > 0.0:
        return None
    return math.log(max(math.sin(angular_radius(d.excess, d.contrast)), 1e-12))


class BlobTracker:
    """Detections of every camera of a frame -> tracks with stable ids and their estimates.

    Args:
        config: Camera, detector and estimator settings.
        tracker: Association gates.
        yaws: Mount yaw of every camera [rad] (default: the ring of ``config``).
    """

    def __init__(self, config: CameraConfig, tracker: TrackerConfig | None = None,
                 yaws: Sequence[float] | None = None) -> None:
        self.config = config
        self.tracker = tracker or TrackerConfig()
        self.yaws = np.asarray(config.yaws if yaws is None else yaws, dtype=float)
        self.tracks: list[Track] = []
        self.created = 0
        self.retired = 0

    def update(self, t: float, heading: float, detections: Sequence[Detection]
               ) -> list[tuple[str, Estimate]]:
        """Ingest frame ``t`` [s] at heading ``heading`` [rad].

        Returns:
            (id, estimate) of every track that publishes this frame, in id order.
        """
        gate = self.tracker
        world = [float(wrap_angle(heading + self.yaws[d.camera] + d.bearing))
                 for d in detections]
        sizes = [_log_size(d) for d in detections]
        pairs = []
        for i, track in enumerate(self.tracks):
            los, size = track.predict(t)
            for j in range(len(detections)):
                miss = abs(float(wrap_angle(world[j] - los)))
                if miss > gate.gate_los:
                    continue
                cost = miss
                if size is not None and sizes[j] is not None:
                    gap = abs(sizes[j] - size)
                    if gap > gate.gate_log_size:
                        continue
                    cost += gate.size_weight * gap
                pairs.append((cost, i, j))
        pairs.sort()
        assigned: dict[int, list[int]] = {}
        taken: set[int] = set()
        for _, i, j in pairs:
            cams = {detections[k].camera for k in assigned.get(i, [])}
            if j in taken or detections[j].camera in cams:
                continue        # one detection per camera per track
            assigned.setdefault(i, []).append(j)
            taken.add(j)
        for j in range(len(detections)):
            if j not in taken:
                self.created += 1
                self.tracks.append(Track(f'{TRACK_PREFIX}{self.created}', self.config,
                                         self.yaws))
                assigned[len(self.tracks) - 1] = [j]
        out, keep = [], []
        for i, track in enumerate(self.tracks):
            mine = [detections[j] for j in assigned.get(i, [])]
            est = track.estimator.update(t, heading, mine)
            if mine:
                track.last_seen = t
                best = min(assigned[i], key=lambda j: (detections[j].truncated,
                                                       abs(detections[j].bearing)))
                track.los = world[best]
                if sizes[best] is not None:
                    track.log_size = sizes[best]
            track.estimate = est
            if est is not None and est.outcome is Outcome.DETECTED:
                track.detected = est
            if est is None and not mine and t - track.last_seen > self.config.max_gap:
                self.retired += 1
                continue
            keep.append(track)
            if est is not None:
                out.append((track.id, est))
        self.tracks = keep
        return out


class MultiCameraPerception:
    """Render several obstacles, detect every blob and track them: the camera with N obstacles.

    Has the ``observe`` interface of :class:`~.perception.MultiPerception` (a list of
    (position, velocity) per obstacle), so :func:`~.simulate.simulate` runs it for a scenario
    with several obstacles; the measurements carry the track ids, not the obstacle names.

    Args:
        config: Camera settings.
        seed: Seed of the image noise streams.
        tracker: Association gates.
    """

    sees_several = True
    """Marks a perception source that takes every obstacle (simulate)."""

    def __init__(self, config: CameraConfig, seed: int | None = 0,
                 tracker: TrackerConfig | None = None) -> None:
        self.config = config
        self.rig = CameraRig(config, seed)
        self.tracker = BlobTracker(config, tracker)
        self.last_tracks: list[tuple[str, Estimate]] = []
        self.last_detections: list[Detection] = []

    def process(self, t: float, heading: float, images: Sequence[np.ndarray]
                ) -> list[tuple[str, Estimate]]:
        """Detect every blob in every image of frame ``t`` [s] and update the tracks."""
        detections = [d for k, img in enumerate(images)
                      for d in detect_all(img, self.rig.pixels, self.config, k)]
        self.last_detections = detections
        self.last_tracks = self.tracker.update(t, heading, detections)
        return self.last_tracks

    def observe(self, t: float, robot_xy: Any, robot_vxy: Any, robot_yaw: Any,
                obstacles: list[tuple[Any, Any]]) -> list[Measurement]:
        """Render frame ``t`` of every obstacle, detect and track; one measurement per track.

        Velocities are not used: a camera does not see them. The tracker gets the frame time
        at the nanosecond resolution of a message stamp (what camera_perception gets), so a
        gap or timeout that ends exactly on a frame ends on the same frame on both paths.
        """
        images = self.rig.render_scene(robot_xy, float(robot_yaw), [xy for xy, _ in obstacles])
        stamp = round(float(t) * 1e9) * 1e-9
        return [Measurement(float(t), est.los, est.los_rate, est.loom, int(Reason.DETECTED),
                            '', track_id)
                for track_id, est in self.process(stamp, float(robot_yaw), images)]
