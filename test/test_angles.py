"""REP-103 angle helpers."""

import math

from hypothesis import given
from hypothesis import strategies as st
import numpy as np
import pytest

from loom_avoid_ros.core import (LoomAvoidError, quaternion_from_yaw, wrap_angle,
                                 yaw_from_quaternion)


@given(st.floats(-1e3, 1e3))
def test_wrap_is_in_half_open_interval_and_idempotent(a):
    w = wrap_angle(a)
    assert -math.pi < w <= math.pi
    assert wrap_angle(w) == w
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


def test_wrap_edges_and_arrays():
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-math.pi) == math.pi
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert wrap_angle(0.3) == 0.3
    out = wrap_angle(np.array([0.0, 2 * math.pi + 0.1, -math.pi]))
    assert isinstance(out, np.ndarray)
    assert out == pytest.approx([0.0, 0.1, math.pi])


@given(st.floats(-math.pi, math.pi))
def test_quaternion_round_trip(yaw):
    back = yaw_from_quaternion(*quaternion_from_yaw(yaw))
    assert math.isclose(math.cos(back), math.cos(yaw), abs_tol=1e-12)
    assert math.isclose(math.sin(back), math.sin(yaw), abs_tol=1e-12)


def test_quaternion_normalised_and_bad():
    x, y, z, w = quaternion_from_yaw(0.7)
    assert yaw_from_quaternion(3 * x, 3 * y, 3 * z, 3 * w) == pytest.approx(0.7)
    with pytest.raises(LoomAvoidError, match='zero norm'):
        yaw_from_quaternion(0.0, 0.0, 0.0, 0.0)
    with pytest.raises(LoomAvoidError, match='non-finite'):
        yaw_from_quaternion(0.0, 0.0, float('nan'), 1.0)
