"""The camera model's scalar frame equals its array path bit for bit (one robot, one obstacle)."""

import math
import struct

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np

from loom_avoid_ros.core.fast_perception import scalar_frame
from loom_avoid_ros.core.perception import PerceptionConfig, PerceptionModel


def bits(x):
    """The float's bytes: equal bits, so -0.0 != 0.0."""
    return struct.pack('<d', float(x))


CONFIGS = [
    PerceptionConfig(),
    PerceptionConfig(los_noise_std=0.01, los_rate_noise_std=0.005, loom_noise_std=0.02),
    PerceptionConfig(dropout=0.3, max_range=4.0, fov=math.radians(90.0), camera_yaw=0.3),
    PerceptionConfig(delay=0.04, los_noise_std=0.5, fov=math.radians(10.0)),
    PerceptionConfig(los_noise_std=1e300, loom_noise_std=1e300),  # noise that overflows
]

coord = st.one_of(st.floats(-20.0, 20.0), st.sampled_from([0.0, -0.0, 1e-160, 1e-300, 1e200]))
speed = st.one_of(st.floats(-3.0, 3.0), st.sampled_from([0.0, -0.0, math.nan, math.inf]))
yaw = st.one_of(st.floats(-10.0, 10.0), st.sampled_from([math.pi, -math.pi, 0.0, -0.0]))
frame = st.tuples(coord, coord, speed, speed, yaw, coord, coord, speed, speed)


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.stamp == y.stamp
        assert int(x.reason) == int(y.reason)
        assert np.asarray(x.reason).dtype == np.asarray(y.reason).dtype == np.int8
        for name in ('los', 'los_rate', 'loom'):
            u, v = getattr(x, name), getattr(y, name)
            assert np.ndim(u) == np.ndim(v) == 0, name
            if not (math.isnan(u) and math.isnan(v)):
                assert bits(u) == bits(v), (name, float(u), float(v))


@settings(max_examples=300, deadline=None)
@given(st.lists(frame, min_size=1, max_size=6), st.sampled_from(range(len(CONFIGS))),
       st.integers(0, 2**31))
def test_scalar_frames_equal_the_array_path(frames, which, seed):
    """observe() (scalar path where it applies) == the array path, frame by frame."""
    fast = PerceptionModel(CONFIGS[which], seed=seed)
    slow = PerceptionModel(CONFIGS[which], seed=seed)
    for k, (rx, ry, rvx, rvy, ryaw, ox, oy, ovx, ovy) in enumerate(frames):
        t = 0.02 * k
        args = ((rx, ry), (rvx, rvy), ryaw, (ox, oy), (ovx, ovy))
        with np.errstate(all='ignore'):
            expected = slow._observe_arrays(t, *args)
        with np.errstate(all='ignore'):
            got = fast.observe(t, *args)
        _same(got, expected)
        assert int(fast.last_reason) == int(slow.last_reason)
        assert fast.pending == slow.pending


def test_scalar_frame_used_on_ordinary_frames_and_not_on_degenerate_ones():
    """The fast path really runs on a normal frame; coincident or non-finite ones fall back."""
    cfg = PerceptionConfig()
    args = ((0.0, 0.0), (0.4, 0.0), 0.0, (3.0, 0.5), (-0.6, 0.0))
    out = scalar_frame(cfg, *args, (0.0, 0.0, 0.0), 0.5)
    assert out is not None and out[0] == 0
    assert scalar_frame(cfg, (1.0, 1.0), (0.0, 0.0), 0.0, (1.0, 1.0), (0.0, 0.0),
                        (0.0, 0.0, 0.0), 0.5) is None
    assert scalar_frame(cfg, (0.0, math.nan), (0.0, 0.0), 0.0, (1.0, 1.0), (0.0, 0.0),
                        (0.0, 0.0, 0.0), 0.5) is None
    assert scalar_frame(cfg, np.zeros((3, 2)), (0.0, 0.0), 0.0, (1.0, 1.0), (0.0, 0.0),
                        (0.0, 0.0, 0.0), 0.5) is None


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(st.floats(-3.0, 3.0), st.sampled_from([0.0, -0.0, 1e-300])),
                min_size=1, max_size=6),
       st.lists(st.floats(-3.0, 3.0), min_size=1, max_size=6),
       st.one_of(st.floats(-5.0, 40.0), st.sampled_from([0.0, -0.0, 12.0, 1e-320])))
def test_polynomial_target_on_floats_equals_the_array_path(cx, cy, t):
    """PolynomialTrajectory.position(float) (scalar Horner) == its 0-d array path, bit for bit."""
    from loom_avoid_ros.core.tracking import PolynomialTrajectory

    trajectory = PolynomialTrajectory(tuple(cx), tuple(cy), 12.0)
    got = trajectory.position(float(t))
    expected = trajectory.position(np.asarray(t))
    assert got.shape == expected.shape == (2,) and got.dtype == expected.dtype
    assert [bits(v) for v in got] == [bits(v) for v in expected]


@settings(max_examples=300, deadline=None)
@given(st.tuples(*[st.one_of(st.floats(-2.0, 2.0), st.sampled_from([0.0, -0.0, 1.0, -1.0]))
                   for _ in range(4)]))
def test_yaw_from_quaternion_equals_wrap_angle_of_atan2(q):
    """yaw_from_quaternion's float wrap == wrap_angle on the same atan2, bit for bit."""
    from loom_avoid_ros.core.angles import wrap_angle, yaw_from_quaternion
    from loom_avoid_ros.core.errors import LoomAvoidError

    x, y, z, w = q
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    try:
        got = yaw_from_quaternion(x, y, z, w)
    except LoomAvoidError:
        assert norm < 1e-9
        return
    x, y, z, w = (v / norm for v in q)
    expected = float(wrap_angle(math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))))
    assert bits(got) == bits(expected)


@settings(max_examples=400, deadline=None)
@given(st.lists(st.tuples(st.one_of(st.floats(-3.0, 3.0), st.sampled_from([0.0, -0.0, 2.0])),
                          st.one_of(st.floats(-6.0, 6.0), st.sampled_from([0.0, -0.0, 4.0,
                                                                           1e-12]))),
                min_size=1, max_size=8),
       st.tuples(st.floats(-5.0, 5.0), st.floats(-5.0, 5.0), st.floats(-4.0, 4.0),
                 st.floats(-2.0, 2.0), st.floats(-4.0, 4.0)))
def test_scalar_robot_step_equals_the_array_path(commands, start):
    """core/fast_unicycle.scalar_robot_step == unicycle.robot_step, bit for bit, step by step."""
    from loom_avoid_ros.core.fast_unicycle import scalar_robot_step
    from loom_avoid_ros.core.unicycle import JACKAL_LIMITS, UnicycleState, robot_step

    limits = JACKAL_LIMITS
    assert limits.legacy
    fast = slow = UnicycleState(*start)
    for v_cmd, w_cmd in commands:
        slow = robot_step(slow, v_cmd, w_cmd, 0.02, limits)
        fast = scalar_robot_step(fast, v_cmd, w_cmd, 0.02, limits)
        assert fast is not None
        for name in ('x', 'y', 'yaw', 'v', 'w'):
            assert bits(getattr(fast, name)) == bits(getattr(slow, name)), name


def test_scalar_robot_step_leaves_other_limiters_and_bad_input_to_the_array_path():
    from loom_avoid_ros.core.fast_unicycle import scalar_robot_step
    from loom_avoid_ros.core.unicycle import (JACKAL_J100_COUPLED_LIMITS, JACKAL_LIMITS,
                                              UnicycleState)

    state = UnicycleState(0.0, 0.0, 0.0, 0.5, 0.0)
    assert scalar_robot_step(state, 1.0, 0.2, 0.02, JACKAL_J100_COUPLED_LIMITS) is None
    assert scalar_robot_step(state, math.nan, 0.2, 0.02, JACKAL_LIMITS) is None
    assert scalar_robot_step(state, 1.0, 0.2, 0.0, JACKAL_LIMITS) is None
    assert scalar_robot_step(UnicycleState(np.zeros(3), 0.0, 0.0), 1.0, 0.2, 0.02,
                             JACKAL_LIMITS) is None


@settings(max_examples=300, deadline=None)
@given(frame)
def test_scalar_range_equals_los_geometry(f):
    """fast_perception.scalar_range == los_geometry's rho and rho_dot, bit for bit."""
    from loom_avoid_ros.core.fast_perception import scalar_range
    from loom_avoid_ros.core.geometry import los_geometry

    rx, ry, rvx, rvy, _, ox, oy, ovx, ovy = f
    out = scalar_range((rx, ry), (rvx, rvy), (ox, oy), (ovx, ovy))
    with np.errstate(all='ignore'):
        geo = los_geometry((rx, ry), (rvx, rvy), (ox, oy), (ovx, ovy))
    if out is None:
        assert not all(math.isfinite(v) for v in (rx, ry, rvx, rvy, ox, oy, ovx, ovy)) or not (
            0.0 < geo.rho < math.inf)
        return
    assert (bits(out[0]), bits(out[1])) == (bits(geo.rho), bits(geo.rho_dot))
