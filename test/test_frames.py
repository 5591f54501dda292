"""core.frames: perception/odometry frame pairings that match by name accident, tilted trackers."""

import math

from hypothesis import given
from hypothesis import strategies as st
import pytest

from loom_avoid_ros.core.angles import quaternion_from_yaw
from loom_avoid_ros.core.errors import ParameterError
from loom_avoid_ros.core.frames import (check_frame_pairing, reserved_frame_warning,
                                        roll_pitch_from_quaternion, tilt_angle, tilt_warning)


def axis_angle(axis, angle):
    ax, ay, az = axis
    n = math.sqrt(ax * ax + ay * ay + az * az)
    s = math.sin(angle / 2.0) / n
    return (ax * s, ay * s, az * s, math.cos(angle / 2.0))


def multiply(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


# frame pairings ----------------------------------------------------------------------------


def test_vive_ros2_defaults_against_the_jackal_odometry_are_a_name_accident():
    # vive_ros2: Odometry frame_id odom, child tracker_link; Jackal: odom -> base_link
    pairing = check_frame_pairing('odom', 'odom', 'base_link', tracker_child_frame='tracker_link')
    assert pairing.kind == 'name_accident' and not pairing.accepted
    assert 'link_name' in pairing.reason and "'odom'" in pairing.reason


def test_real_pairings_are_accepted():
    # world: the avoidance odometry remapped to the robot tracker's own Odometry
    assert check_frame_pairing('vive_world', 'vive_world', 'tracker_link',
                               tracker_child_frame='tracker_link') == \
        check_frame_pairing('vive_world', 'vive_world', 'tracker_link')
    real = check_frame_pairing('odom', 'odom', 'tracker_link', tracker_child_frame='tracker_link')
    assert real.kind == 'world' and real.accepted and real.reason == ''
    # body: a bearing in the odometry's child frame (config/jackal.yaml's setup)
    body = check_frame_pairing('base_link', 'odom', 'base_link', tracker_child_frame='T_1')
    assert body.kind == 'body' and body.accepted


def test_unknown_tracker_child_in_a_robot_frame_name_is_accepted_with_a_remark():
    pairing = check_frame_pairing('odom', 'odom', 'base_link')
    assert pairing.accepted and pairing.kind == 'world' and 'REP-105' in pairing.reason
    assert check_frame_pairing('odom', 'odom', 'base_link', shared_frame=True).reason == ''
    shared = check_frame_pairing('odom', 'odom', 'base_link', tracker_child_frame='tracker_link',
                                 shared_frame=True)
    assert shared.accepted  # the user says the two are one frame (fused odometry)


def test_mismatch_and_empty_frames():
    pairing = check_frame_pairing('libsurvive_world', 'odom', 'base_link')
    assert pairing.kind == 'mismatch' and not pairing.accepted
    with pytest.raises(ParameterError, match='perception_frame'):
        check_frame_pairing('', 'odom', 'base_link')
    with pytest.raises(ParameterError, match='odom_child_frame'):
        check_frame_pairing('odom', 'odom', '')


def test_reserved_world_frame_names():
    assert 'link_name' in reserved_frame_warning('odom')
    assert reserved_frame_warning('base_link') is not None
    assert reserved_frame_warning('vive_world') is None
    assert reserved_frame_warning('libsurvive_world') is None
    assert reserved_frame_warning('odom', 'body') is None  # never reaches the avoidance node
    with pytest.raises(ParameterError, match='los_frame'):
        reserved_frame_warning('odom', 'camera')


# tilt --------------------------------------------------------------------------------------


@given(st.floats(-math.pi, math.pi))
def test_a_level_tracker_never_warns_whatever_its_heading(yaw):
    q = quaternion_from_yaw(yaw)
    assert tilt_angle(*q) == pytest.approx(0.0, abs=1e-7)
    assert tilt_warning(q) is None


@given(st.floats(-math.pi, math.pi))
def test_a_flat_tracker_in_a_y_up_frame_warns_at_every_heading(yaw):
    # z-up -> y-up (OpenVR): +90 deg about x maps the world's z onto y
    y_up = multiply(axis_angle((1, 0, 0), math.pi / 2), quaternion_from_yaw(yaw))
    assert tilt_angle(*y_up) == pytest.approx(math.pi / 2, abs=1e-9)
    warning = tilt_warning(y_up)
    assert warning is not None and 'tilted 90 deg' in warning and 'z-up' in warning
    # the inverse rotation (what vive_ros2 publishes as the orientation) is tilted as much
    inverse = (-y_up[0], -y_up[1], -y_up[2], y_up[3])
    assert tilt_warning(inverse) is not None


@pytest.mark.parametrize('axis, angle, roll, pitch', [
    ((1, 0, 0), 0.3, 0.3, 0.0),
    ((0, 1, 0), -0.2, 0.0, -0.2),
    ((1, 0, 0), math.pi, math.pi, 0.0),
])
def test_tilt_and_roll_pitch_by_hand(axis, angle, roll, pitch):
    q = axis_angle(axis, angle)
    assert tilt_angle(*q) == pytest.approx(abs(angle), abs=1e-12)
    r, p = roll_pitch_from_quaternion(*q)
    assert abs(math.remainder(r - roll, 2 * math.pi)) < 1e-12 and p == pytest.approx(pitch)


def test_tilt_limit_and_unnormalised_input():
    q = axis_angle((1, 1, 0), math.radians(25.0))
    assert tilt_warning(q) is None  # 25 deg < the default 30 deg
    assert tilt_warning(q, math.radians(20.0)) is not None
    assert tilt_angle(*(2.0 * c for c in q)) == pytest.approx(math.radians(25.0))
    with pytest.raises(ParameterError, match='limit'):
        tilt_warning(q, 0.0)
    with pytest.raises(ParameterError, match='quaternion'):
        tilt_angle(0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ParameterError, match='quaternion'):
        roll_pitch_from_quaternion(math.nan, 0.0, 0.0, 1.0)
