"""camera_perception in-process: the core's camera estimates over DDS, boxes, bad input."""

import math

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point32, PolygonStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Image, TimeReference

from conftest import spin_until
from loom_avoid_ros.core import los_geometry
from loom_avoid_ros.core.camera import CameraConfig, CameraRig
from loom_avoid_ros.core.camera_estimation import CameraPerception
from loom_avoid_ros.nodes.camera_perception import CameraPerceptionNode
from loom_avoid_ros.nodes.common import latched_qos, to_stamp
from loom_avoid_ros.nodes.image_io import (array_to_image, camera_info, encode_png,
                                           image_to_array)
from rosutil import Collector, odometry

pytestmark = pytest.mark.ros
DT = 0.02


def make(ros, count=1, inputs='image', **params):
    context, executor = ros
    # a namespace per test: a previous test's latched outputs must not reach this one
    namespace = f'/cam_{count}_{inputs}_{len(params)}_{id(context) % 100000}'
    overrides = [Parameter('lockstep', value=True), Parameter('odom_pairing', value='exact'),
                 Parameter('count', value=count), Parameter('input', value=inputs),
                 Parameter('diagnostics_every', value=5)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    node = CameraPerceptionNode(context=context, parameter_overrides=overrides,
                                namespace=namespace)
    test = node.__class__.__mro__[1]('camera_test', context=context, namespace=namespace)
    executor.add_node(node)
    executor.add_node(test)
    names = ['camera'] if count == 1 else [f'camera_{k}' for k in range(count)]
    kind, suffix = (Image, 'image_raw') if inputs == 'image' else (PolygonStamped, 'detections')
    pubs = {'odom': test.create_publisher(Odometry, 'odom', latched_qos(100)),
            'info': [test.create_publisher(CameraInfo, f'{n}/camera_info', latched_qos(10))
                     for n in names],
            'input': [test.create_publisher(kind, f'{n}/{suffix}', latched_qos(10))
                      for n in names]}
    out = {'perception': Collector(test, Vector3Stamped, 'perception', latched_qos(100)),
           'frame': Collector(test, TimeReference, 'perception/frame', latched_qos(100)),
           'diag': Collector(test, DiagnosticArray, 'diagnostics')}
    every = [pubs['odom'], *pubs['info'], *pubs['input']]
    spin_until(executor, lambda: all(p.get_subscription_count() for p in every)
               and all(c.sub.get_publisher_count() for name, c in out.items()
                       if name != 'perception' or params.get('perception_output') != 'multi'),
               10)
    return node, pubs, out, executor


def approach(n):
    """Robot at rest turning slowly; obstacle on a straight line toward it."""
    for k in range(n):
        t = k * DT
        yield t, 0.3 * t, (5.0 - 1.0 * t, 0.8)


def send_frame(ex, pubs, out, t, yaw, inputs, rig=None):
    stamp = to_stamp(t)
    pubs['odom'].publish(odometry(t, 0.0, 0.0, yaw, turn=0.3))
    for k, pub in enumerate(pubs['input']):
        pubs['info'][k].publish(camera_info(rig.intrinsics, stamp, f'camera_{k}'))
        msg = inputs[k]
        msg.header.stamp = stamp
        pub.publish(msg)
    spin_until(ex, lambda: len(out['frame']) and out['frame'].last.header.stamp == stamp, 5)
    want = out['frame'].last.time_ref
    if want.sec >= 0:
        spin_until(ex, lambda: len(out['perception'])
                   and out['perception'].last.header.stamp == want, 5)


@pytest.mark.parametrize('count', [1, 2])
def test_images_over_dds_give_the_cores_estimates(ros, count):
    cfg = CameraConfig(count=count, hfov=math.radians(100.0), noise_std=3.0,
                       width=320, height=240)
    node, pubs, out, ex = make(ros, count=count)
    render = CameraRig(cfg, seed=7)
    core = CameraPerception(cfg, seed=7)
    expected = []
    for t, yaw, obstacle in approach(30):
        images = render.render_all((0.0, 0.0), yaw, obstacle)
        est = core.process(t, yaw, images)
        if est is not None:
            expected.append((t, est.los, est.los_rate, est.loom))
        send_frame(ex, pubs, out, t, yaw, [array_to_image(i, to_stamp(t), 'cam')
                                           for i in images], render)
    got = [(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.vector.x, m.vector.y,
            m.vector.z) for m in out['perception'].messages]
    assert len(expected) == 30 - cfg.min_points + 1 and len(got) == len(expected)
    np.testing.assert_allclose(np.array(got), np.array(expected), rtol=0, atol=1e-12)
    assert out['frame'].messages[0].source == 'warming_up'
    assert out['frame'].last.source == 'detected'
    g = los_geometry((0, 0), (0, 0), (5.0 - 29 * DT, 0.8), (-1.0, 0.0))
    assert got[-1][3] == pytest.approx(float(g.rho_dot / g.rho), rel=0.05)
    spin_until(ex, lambda: len(out['diag']) >= 6, 5)
    values = {kv.key: kv.value for kv in out['diag'].last.status[0].values}
    assert values['frames'] == '30' and values['frames_without_detection'] == '0'
    assert float(values['processing_ms_mean']) > 0.0
    assert node.frames == 30 and node.detected == 30


def box_msg(box):
    msg = PolygonStamped()
    if box is not None:
        msg.polygon.points = [Point32(x=float(box[0]), y=float(box[1])),
                              Point32(x=float(box[2]), y=float(box[3]))]
    return msg


def test_detector_boxes_give_bearing_and_loom(ros):
    cfg = CameraConfig(hfov=math.radians(100.0))
    node, pubs, out, ex = make(ros, inputs='boxes')
    rig = CameraRig(cfg)
    k = rig.intrinsics
    for n, (t, yaw, obstacle) in enumerate(approach(30)):
        rel = math.atan2(obstacle[1], obstacle[0]) - yaw
        alpha = math.asin(cfg.object_radius / math.hypot(*obstacle))
        u0 = k.cx - k.fx * math.tan(rel + alpha)
        u1 = k.cx - k.fx * math.tan(rel - alpha)
        box = None if n == 12 else (u0, k.cy - 20.0, u1, k.cy + 20.0)
        send_frame(ex, pubs, out, t, yaw, [box_msg(box)], rig)
    assert 'no_detection' in [m.source for m in out['frame'].messages]
    last = out['perception'].last
    g = los_geometry((0, 0), (0, 0), (5.0 - 29 * DT, 0.8), (-1.0, 0.0))
    assert last.vector.x == pytest.approx(float(g.los), abs=1e-4)   # Point32 is float32
    assert last.vector.y == pytest.approx(float(g.los_rate), abs=2e-3)
    assert last.vector.z == pytest.approx(float(g.rho_dot / g.rho), rel=0.02)


def test_a_colour_image_is_rejected_not_fatal(ros):
    cfg = CameraConfig(width=64, height=48)
    node, pubs, out, ex = make(ros)
    rig = CameraRig(cfg)
    bad = array_to_image(np.zeros((48, 64), np.uint8), to_stamp(0.0), 'cam')
    bad.encoding = 'rgb8'
    send_frame(ex, pubs, out, 0.0, 0.0, [bad], rig)
    assert out['frame'].last.source == 'no_detection'
    assert node._rejects.counts == {'bad_input': 1}


def test_image_conversions_round_trip():
    img = (np.arange(12 * 10) % 251).astype(np.uint8).reshape(12, 10)
    msg = array_to_image(img, to_stamp(1.0), 'cam')
    np.testing.assert_array_equal(image_to_array(msg), img)
    png = encode_png(img)
    assert png.startswith(b'\x89PNG\r\n\x1a\n') and png.endswith(b'IEND\xaeB`\x82')
    import zlib
    idat = png[png.index(b'IDAT') + 4:png.index(b'IEND') - 8]
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(12, 11)
    np.testing.assert_array_equal(raw[:, 1:], img)


def test_several_obstacles_go_out_as_tracks_on_perception_multi(ros):
    from sensor_msgs.msg import JointState
    from loom_avoid_ros.core.camera_tracks import MultiCameraPerception
    cfg = CameraConfig(hfov=math.radians(100.0), noise_std=3.0, width=320, height=240)
    node, pubs, out, ex = make(ros, perception_output='multi')
    listener = node.__class__.__mro__[1]('multi_test', context=ros[0],
                                         namespace=node.get_namespace())
    ex.add_node(listener)
    multi = Collector(listener, JointState, 'perception/multi', latched_qos(100))
    spin_until(ex, lambda: multi.sub.get_publisher_count() >= 1, 10)
    render = CameraRig(cfg, seed=3)
    core = MultiCameraPerception(cfg, seed=3)
    expected = []
    for k in range(25):
        t, yaw = k * DT, 0.1 * k * DT
        images = render.render_scene((0.0, 0.0), yaw, [(5.0 - t, 0.9), (4.0, -1.2 + 0.5 * t)])
        tracks = core.process(t, yaw, images)
        if tracks:
            expected.append([(tid, e.los, e.los_rate, e.loom) for tid, e in tracks])
        stamp = to_stamp(t)
        pubs['odom'].publish(odometry(t, 0.0, 0.0, yaw, turn=0.1))
        pubs['info'][0].publish(camera_info(render.intrinsics, stamp, 'camera'))
        pubs['input'][0].publish(array_to_image(images[0], stamp, 'camera'))
        spin_until(ex, lambda s=stamp: len(out['frame']) and out['frame'].last.header.stamp == s,
                   5)
        if tracks:
            spin_until(ex, lambda s=stamp: len(multi) and multi.last.header.stamp == s, 5)
    got = [list(zip(m.name, m.position, m.velocity, m.effort)) for m in multi.messages]
    assert len(expected) == 25 - cfg.min_points + 1 and len(got) == len(expected)
    assert [[e[0] for e in g] for g in got] == [['track_1', 'track_2']] * len(expected)
    for g, e in zip(got, expected):
        np.testing.assert_allclose(np.array([x[1:] for x in g]), np.array([x[1:] for x in e]),
                                   rtol=0, atol=1e-12)
    assert len(out['perception']) == 0                 # nothing on the single-obstacle topic
    spin_until(ex, lambda: len(out['diag']) >= 5, 5)
    values = {kv.key: kv.value for kv in out['diag'].last.status[0].values}
    assert values['tracks_active'] == '2' and values['tracks_created'] == '2'
    assert values['frames_with_2_tracks'] == str(len(got))
    assert values['frames_with_0_tracks'] == str(25 - len(got))    # warming up
