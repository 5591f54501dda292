"""``evaluate`` on a bag recorded on the camera path: the camera pipeline re-run from its images.

A camera run (``demo --perception camera``, or a robot running camera_perception) has no
perception_emulator: the tracker poses in its bag are ground truth only, and re-running the
emulator on them (what ``evaluate`` does for a tracker run) computes different measurements
from those the avoidance node received. Here the camera_perception node's own work is
repeated instead: every recorded PNG image (``<camera>/image_raw/compressed``, as the sim
writes it: 8-bit greyscale rows without a PNG filter) or raw mono8 image
(``<camera>/image_raw``) is decoded, detected (:func:`~..core.camera.detect`) with the
intrinsics of its ``<camera>/camera_info``, and fed with the robot's heading at its stamp (the
recorded odometry) to the node's :class:`~..core.camera_estimation.CameraEstimator`,
configured from the run's ``camera_perception`` parameters. The images are bit-exact (PNG is
lossless), so a lockstep run's commands come out as recorded.

A camera bag without images (a robot that recorded only ``perception``) is re-run from the
recorded ``perception`` and ``perception/frame`` topics: the avoidance node's part only.
"""

from __future__ import annotations

import math
import struct
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import yaml

from ..core.camera import CameraConfig, Intrinsics, PixelGeometry, detect
from ..core.camera_estimation import CameraEstimator
from ..core.camera_tracks import BlobTracker, detect_all
from ..core.errors import BagError
from ..core.perception import Measurement, Reason
from .data import _LOADER, RunData, _ns, seconds
from .record import PARAMS_KEY

__all__ = ['CameraFrames', 'camera_parameters', 'camera_frames', 'decode_png']

_ESTIMATOR_FIELDS = ('count', 'mount_yaw', 'spacing', 'threshold_sigma', 'min_contrast',
                     'min_pixels', 'window', 'fit_order', 'min_points', 'max_gap',
                     'coast_time', 'release_time', 'coast_mode')


@dataclass
class CameraFrames:
    """What the camera path released per frame.

    Attributes:
        t_ns: Frame stamps [ns], in order.
        measurements: Per frame the measurement published (None: none); with several
            obstacles (``perception_output: multi``) the list of the frame's track
            measurements (``obstacle_id`` = track id; :mod:`..core.camera_tracks`).
        source: ``camera images`` (the pipeline re-run) or ``recorded perception``.
    """

    t_ns: np.ndarray
    measurements: list[Any]
    source: str


def camera_parameters(run: RunData) -> dict[str, Any] | None:
    """The run's camera_perception parameters, or None (not a camera run)."""
    text = run.bag.custom_data.get(PARAMS_KEY)
    if not text:
        return None
    try:
        doc = yaml.load(text, Loader=_LOADER)  # noqa: S506 - a safe loader (libyaml)
    except yaml.YAMLError:
        return None
    section = doc.get('camera_perception') if isinstance(doc, Mapping) else None
    if not isinstance(section, Mapping):
        return None
    return dict(section.get('ros__parameters') or {})


def decode_png(data: bytes) -> np.ndarray:
    """An 8-bit greyscale PNG (filter type 0 rows, as the sim writes them) as an (H, W) array.

    Raises:
        BagError: Not such a PNG.
    """
    if data[:8] != b'\x89PNG\r\n\x1a\n':
        raise BagError('not a PNG image')
    pos, idat, size = 8, [], None
    while pos + 8 <= len(data):
        length, kind = struct.unpack('>I4s', data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        if kind == b'IHDR':
            w, h, depth, colour, _, _, interlace = struct.unpack('>IIBBBBB', body)
            if depth != 8 or colour != 0 or interlace != 0:
                raise BagError(f'PNG {w}x{h}: only 8-bit greyscale, non-interlaced is read')
            size = (h, w)
        elif kind == b'IDAT':
            idat.append(body)
        elif kind == b'IEND':
            break
        pos += 12 + length
    if size is None:
        raise BagError('PNG without a header')
    h, w = size
    try:
        raw = np.frombuffer(zlib.decompress(b''.join(idat)), np.uint8)
    except zlib.error as exc:
        raise BagError(f'PNG {w}x{h}: {exc}') from None
    if raw.size != h * (w + 1):
        raise BagError(f'PNG {w}x{h}: {raw.size} bytes of image data')
    rows = raw.reshape(h, w + 1)
    if np.any(rows[:, 0] != 0):
        raise BagError('PNG rows with a filter other than none are not read')
    return rows[:, 1:]


def _names(prefix: str, count: int) -> list[str]:
    """The cameras' topic namespaces (camera_perception's default_camera_names)."""
    names = ['camera'] if count == 1 else [f'camera_{k}' for k in range(count)]
    return [prefix + n for n in names]


def camera_frames(run: RunData, lockstep: bool) -> CameraFrames | None:
    """The camera path's frames of a camera run; None for a tracker run.

    Args:
        run: The bag.
        lockstep: The heading is the odometry of the image's exact stamp (simulation);
            otherwise the newest odometry at or before it.

    Raises:
        BagError: A camera run with neither images nor a recorded perception topic.
    """
    values = camera_parameters(run)
    if values is None:
        return None
    prefix = run.topics['perception'][:-len('perception')]
    count = int(values.get('count', 1))
    names = [n if n.startswith('/') else prefix + n for n in values.get('camera_names', [''])]
    if names == [prefix]:
        names = _names(prefix, count)
    infos = [f'{n}/camera_info' for n in names]
    # per camera its PNG images (what the sim records) or, else, its raw mono8 images
    images = [f'{n}/image_raw/compressed' if run.bag.has(f'{n}/image_raw/compressed')
              else f'{n}/image_raw' for n in names]
    if all(run.bag.has(t) for t in images + infos):
        return _rerun(run, values, images, infos, lockstep)
    return _recorded(run)


def _pixels(msg: Any) -> np.ndarray:
    """The mono8 array of a recorded CompressedImage (PNG) or Image message.

    Raises:
        BagError: Not a mono8 image.
    """
    if hasattr(msg, 'format'):
        return decode_png(bytes(msg.data))
    if msg.encoding != 'mono8':
        raise BagError(f'image encoding {msg.encoding!r}: camera_perception reads mono8')
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    return np.frombuffer(bytes(msg.data), np.uint8).reshape(h, step)[:, :w]


def _rerun(run: RunData, values: Mapping[str, Any], images: list[str], infos: list[str],
           lockstep: bool) -> CameraFrames:
    """The camera pipeline on the recorded images (camera_perception's _frame)."""
    info = run.bag.decode(infos[0])[0]
    intrinsics = [Intrinsics.from_k(int(m.width), int(m.height), m.k)
                  for m in (run.bag.decode(t)[0] for t in infos)]
    first = intrinsics[0]
    hfov = 2.0 * math.atan(0.5 * first.width / first.fx)
    fields = {k: values[k] for k in _ESTIMATOR_FIELDS if k in values}
    config = CameraConfig(width=int(info.width), height=int(info.height), hfov=hfov, **fields)
    estimator = CameraEstimator(config)
    tracker = BlobTracker(config) if values.get('perception_output') == 'multi' else None
    pixels = [PixelGeometry(k) for k in intrinsics]
    per_camera = [{_ns(m.header.stamp): m for m in run.bag.decode(t)} for t in images]
    stamps = sorted(set.intersection(*(set(d) for d in per_camera)))
    odom = run.poses('odom', 'the camera re-run (robot heading)')
    ok = odom.valid
    odom_ns, odom_yaw = odom.t_ns[ok], odom.yaw[ok]
    out_ns, out = [], []
    for ns in stamps:
        j = int(np.searchsorted(odom_ns, ns, side='right')) - 1
        if j < 0 or (lockstep and odom_ns[j] != ns):
            continue   # the node waits for the heading at this stamp
        t = ns * 1e-9
        out_ns.append(ns)
        if tracker is not None:   # several obstacles: every blob, one measurement per track
            found = [d for k, c in enumerate(per_camera)
                     for d in detect_all(_pixels(c[ns]), pixels[k], config, k)]
            stamp = float(seconds(np.array([ns]))[0])
            out.append([Measurement.detected(stamp, e.los, e.los_rate, e.loom, '', tid)
                        for tid, e in tracker.update(t, float(odom_yaw[j]), found)])
            continue
        detections = [detect(_pixels(d[ns]), pixels[k], config, k)
                      for k, d in enumerate(per_camera)]
        est = estimator.update(t, float(odom_yaw[j]), detections)
        # the avoidance node reads the published stamp as sec + nanosec * 1e-9
        out.append(None if est is None else Measurement(
            float(seconds(np.array([ns]))[0]), est.los, est.los_rate, est.loom,
            int(Reason.DETECTED)))
    return CameraFrames(np.array(out_ns, dtype=np.int64), out, 'camera images')


def _recorded(run: RunData) -> CameraFrames:
    """Frames and measurements as recorded (perception/frame markers, perception)."""
    frame_topic = run.topics['frame']
    run.bag.require(frame_topic, 'a camera run without images (the frame markers)',
                    ('sensor_msgs/msg/TimeReference',))
    markers = np.array(sorted({_ns(m.header.stamp) for m in run.bag.decode(frame_topic)}),
                       dtype=np.int64)
    rec = run.perception() if run.has('perception') else {'t_ns': np.zeros(0, np.int64)}
    by_ns = {int(ns): k for k, ns in enumerate(rec['t_ns'])}
    out: list[Measurement | None] = []
    for ns in markers.tolist():
        k = by_ns.get(ns)
        out.append(None if k is None else Measurement(
            float(seconds(np.array([ns]))[0]), float(rec['los'][k]), float(rec['los_rate'][k]),
            float(rec['loom'][k]), int(Reason.DETECTED)))
    return CameraFrames(markers, out, 'recorded perception')
