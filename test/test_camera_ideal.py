"""The ideal box detector, the view-keeping escape and the PNG reader of camera bags."""

import math

import numpy as np
import pytest

from loom_avoid_ros.bag.camera_frames import decode_png
from loom_avoid_ros.core.camera import (CameraConfig, CameraRig, Intrinsics, detect,
                                        ideal_detection)
from loom_avoid_ros.core.controller import ControllerConfig
from loom_avoid_ros.core.errors import BagError
from loom_avoid_ros.core.out_of_view import view_half_width, view_keeping


@pytest.mark.parametrize('body', [(6.0, 0.0), (3.0, 1.5), (2.0, -2.5), (1.2, 0.4), (9.0, -4.0)])
def test_the_ideal_detector_agrees_with_rendering_and_detecting(body):
    cfg = CameraConfig(width=320, height=240, hfov=math.radians(120.0))
    rig = CameraRig(cfg, seed=0)
    image = rig.render(0, body)
    rendered = detect(image, rig.pixels, cfg)
    ideal = ideal_detection(cfg, rig.intrinsics, 0.0, body)
    true_bearing = math.atan2(body[1], body[0])
    true_alpha = math.asin(cfg.object_radius / math.hypot(*body))
    pitch = math.radians(120.0) / 320
    assert ideal.bearing == pytest.approx(true_bearing, abs=1e-12)
    alpha = math.acos(1.0 - ideal.excess / ideal.contrast / (2.0 * math.pi))
    assert alpha == pytest.approx(true_alpha, rel=1e-9)
    assert rendered.bearing == pytest.approx(ideal.bearing, abs=0.2 * pitch)
    assert ideal.truncated == rendered.truncated is False


def test_the_ideal_detector_sees_only_what_is_in_the_image():
    cfg = CameraConfig(width=320, height=240, hfov=math.radians(90.0))
    k = Intrinsics.from_fov(320, 240, cfg.hfov)
    assert ideal_detection(cfg, k, 0.0, (-3.0, 0.0)) is None           # behind
    assert ideal_detection(cfg, k, 0.0, (1.0, 3.0)) is None            # beyond the side
    edge = ideal_detection(cfg, k, 0.0, (3.0, 3.0))                     # on the side: cut
    assert edge is not None and edge.truncated
    assert ideal_detection(cfg, k, 0.0, (0.1, 0.1)) is None            # inside the sphere
    side = ideal_detection(cfg, k, math.pi / 2, (1.0, 3.0))            # a camera looking left
    assert side is not None and not side.truncated
    assert side.bearing == pytest.approx(math.atan2(3.0, 1.0) - math.pi / 2, abs=1e-12)


def test_view_half_width_chains_the_cameras_from_the_front():
    deg = math.radians
    assert view_half_width(CameraConfig(hfov=deg(120))) == pytest.approx(deg(60))
    two = CameraConfig(count=2, hfov=deg(95), spacing=deg(90), mount_yaw=deg(-45))
    assert view_half_width(two) == pytest.approx(deg(92.5))
    assert view_half_width(CameraConfig(count=4, hfov=deg(100))) == pytest.approx(math.pi)
    # a camera looking back does not widen the front view
    gap = CameraConfig(count=2, hfov=deg(90), spacing=deg(180))
    assert view_half_width(gap) == pytest.approx(deg(45))


def test_view_keeping_widens_the_escape_band_to_the_edge_of_the_view():
    deg = math.radians
    base = ControllerConfig()
    keep = view_keeping(base, CameraConfig(hfov=deg(120)), margin=deg(10))
    assert 0.5 * math.pi + base.escape_angle - keep.escape_cone == pytest.approx(deg(50))
    assert view_keeping(base, CameraConfig(count=4, hfov=deg(100))) == base
    hysteresis = ControllerConfig.preset('hysteresis')
    assert view_keeping(hysteresis, CameraConfig(hfov=deg(120))) == hysteresis


def test_decode_png_reads_what_the_sim_writes():
    from loom_avoid_ros.nodes.image_io import encode_png
    image = np.random.default_rng(3).integers(0, 256, (24, 37), dtype=np.uint8)
    np.testing.assert_array_equal(decode_png(encode_png(image)), image)
    with pytest.raises(BagError, match='not a PNG'):
        decode_png(b'GIF89a')
    data = bytearray(encode_png(image))
    with pytest.raises(BagError):
        decode_png(bytes(data[:40]))


def test_the_camera_campaign_runs_every_column_of_an_encounter():
    from loom_avoid_ros.campaign.camera_section import camera_table, run_campaign
    records = run_campaign(['head-on'], 1, 7, 12.0, ('tracker', '120'))
    (r,) = records
    assert r['family'] == 'head-on' and set(r) >= {'none', 'tracker', '120'}
    assert set(r['120']) == {'collided', 'entered', 'rho_min', 'unseen'}
    assert r['120']['rho_min'] > 0.0
    text = camera_table(records, ('tracker', '120'))
    assert '| head-on | 1 |' in text and '120: collided unseen [%]' in text
