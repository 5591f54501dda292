"""sensor_msgs Image, CompressedImage and CameraInfo <-> numpy, without cv_bridge.

cv_bridge is not installable here (docs/robot.md); mono8 needs nothing more than this.
PNG (for sensor_msgs/CompressedImage in bags) is written with the standard library's zlib.
"""

from __future__ import annotations

import struct
import zlib
from typing import Any

import numpy as np
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

from ..core.camera import Intrinsics
from ..core.errors import LoomAvoidError

__all__ = ['image_to_array', 'array_to_image', 'camera_info', 'intrinsics_from_info',
           'encode_png', 'compressed_png']

_GRAY_ENCODINGS = ('mono8', '8UC1')


def image_to_array(msg: Image) -> np.ndarray:
    """A mono8 sensor_msgs/Image as an (H, W) uint8 array (a copy; row padding removed).

    Raises:
        LoomAvoidError: Not mono8 or a data size that does not match height x step.
    """
    if msg.encoding not in _GRAY_ENCODINGS:
        raise LoomAvoidError(f'image encoding {msg.encoding!r}: only mono8 is supported '
                             '(convert colour images to grey first)')
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if h <= 0 or w <= 0 or step < w or data.size != h * step:
        raise LoomAvoidError(f'image {w}x{h}, step {step}: {data.size} bytes of data')
    return data.reshape(h, step)[:, :w].copy()


def array_to_image(array: np.ndarray, stamp: Any, frame_id: str) -> Image:
    """An (H, W) uint8 array as a mono8 sensor_msgs/Image."""
    img = np.ascontiguousarray(array, dtype=np.uint8)
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(img.shape[0]), int(img.shape[1])
    msg.encoding = 'mono8'
    msg.is_bigendian = 0
    msg.step = int(img.shape[1])
    msg.data = img.tobytes()
    return msg


def camera_info(intrinsics: Intrinsics, stamp: Any, frame_id: str) -> CameraInfo:
    """CameraInfo of an undistorted pinhole camera (plumb_bob, zero distortion)."""
    k = intrinsics
    msg = CameraInfo()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.width, msg.height = k.width, k.height
    msg.distortion_model = 'plumb_bob'
    msg.d = [0.0] * 5
    msg.k = k.k_matrix()
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg


def intrinsics_from_info(msg: CameraInfo) -> Intrinsics:
    """Intrinsics from CameraInfo's K.

    Raises:
        LoomAvoidError: Invalid K, or a distortion this package does not undo.
    """
    if any(abs(float(c)) > 1e-12 for c in msg.d):
        raise LoomAvoidError('camera_info: nonzero distortion; publish rectified images '
                             '(image_rect) and their CameraInfo')
    return Intrinsics.from_k(int(msg.width), int(msg.height), list(msg.k))


def encode_png(array: np.ndarray) -> bytes:
    """An (H, W) uint8 array as a greyscale PNG file (zlib level 1)."""
    img = np.ascontiguousarray(array, dtype=np.uint8)
    h, w = img.shape
    raw = np.zeros((h, w + 1), dtype=np.uint8)   # filter byte 0 per row
    raw[:, 1:] = img

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack('>I', len(data)) + body + struct.pack('>I', zlib.crc32(body))

    header = struct.pack('>IIBBBBB', w, h, 8, 0, 0, 0, 0)
    return (b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', header)
            + chunk(b'IDAT', zlib.compress(raw.tobytes(), 1)) + chunk(b'IEND', b''))


def compressed_png(array: np.ndarray, stamp: Any, frame_id: str) -> CompressedImage:
    """sensor_msgs/CompressedImage (format ``mono8; png compressed``) of a mono8 array."""
    msg = CompressedImage()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.format = 'mono8; png compressed'
    msg.data = encode_png(array)
    return msg
