"""Eq. ca_control: hand-computed values, mirror symmetry, broadcasting."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from loom_avoid_ros.core import PAPER_PARAMS, raw_side, u_ca, u_ca_magnitude, wrap_angle

P = PAPER_PARAMS


def printed_u_ca(x1, x2, x3, x5, x6, a_r, p=P):
    """Independent scalar transcription of eq. ca_control with the math module."""
    d = math.remainder(x5 - x2, 2 * math.pi)
    if d == -math.pi:
        d = math.pi
    alpha0 = 1.0 if d >= 0 else -1.0
    gamma = p.tau_safe * p.beta + math.pi
    delta_t = (math.pi - abs(d)) / p.beta
    alpha1 = (p.k * x1 ** 2 + x6 * max(0.0, -x3 * math.sin(d))
              - min(0.0, -a_r * math.cos(d))) / (p.r + (x6 + p.v_o_max) * delta_t)
    alpha2 = -2 * p.beta * p.omega * x1 / (x6 + p.v_o_max)
    return alpha0 * (gamma ** 2 / p.beta * (x1 ** 2 + alpha1) + alpha2) + x3


def test_hand_computed_head_on_state():
    # x1 = -0.5 (TTC 2 s), robot heading straight at the obstacle (x5 - x2 = 0), V = 0.5,
    # no LOS rate, no acceleration:
    #   gamma = 6.2915927, gamma^2/beta = 6.2832136, Delta_t = pi/6.3 = 0.4986655
    #   alpha1 = (1 * 0.25 + 0 - min(0, -0)) / (0.5 + 2.5 * 0.4986655) = 0.25 / 1.7466637
    #          = 0.1431298
    #   alpha2 = -2 * 6.3 * 1.75 * (-0.5) / 2.5 = 4.41
    #   u_ca = +1 * (6.2832136 * (0.25 + 0.1431298) + 4.41) + 0 = 6.8801...
    value = u_ca(P, loom=-0.5, los=0.3, los_rate=0.0, heading=0.3, speed=0.5, accel=0.0)
    assert value == pytest.approx(6.2832136 * (0.25 + 0.1431298) + 4.41, rel=1e-6)
    assert value == pytest.approx(6.88011, abs=1e-4)


def test_hand_computed_crossing_state():
    # x1 = -0.25, x5 - x2 = -pi/2 (obstacle on the robot's left... robot turned right of LOS),
    # x3 = 0.2, V = 0.3, a = -1.0:
    #   Delta_t = (pi - pi/2)/6.3 = 0.2493327, buffer = 0.5 + 2.3 * 0.2493327 = 1.0734653
    #   max(0, -x3 sin d) = max(0, -0.2 * -1) = 0.2 -> x6 * 0.2 = 0.06
    #   -min(0, -a cos d) = -min(0, 1.0 * 0) = 0
    #   alpha1 = (0.0625 + 0.06) / 1.0734653 = 0.1141159
    #   alpha2 = -2 * 6.3 * 1.75 * (-0.25) / 2.3 = 2.3967391
    #   u_ca = -1 * (6.2832136 * (0.0625 + 0.1141159) + 2.3967391) + 0.2 = -3.3064...
    value = u_ca(P, loom=-0.25, los=1.0, los_rate=0.2, heading=1.0 - math.pi / 2, speed=0.3,
                 accel=-1.0)
    expected = -(6.2832136 * (0.0625 + 0.1141159) + 2.3967391) + 0.2
    assert value == pytest.approx(expected, rel=1e-6)


def test_hand_computed_braking_term():
    # a_r enters only through -min(0, -a_r cos d): braking while facing the obstacle (cos > 0)
    # with a < 0 makes -a cos d > 0 -> no contribution; accelerating (a > 0) adds a cos d.
    base = dict(loom=-0.2, los=0.0, los_rate=0.0, heading=0.1, speed=0.4)
    braking = u_ca(P, accel=-2.0, **base)
    coasting = u_ca(P, accel=0.0, **base)
    accelerating = u_ca(P, accel=2.0, **base)
    assert braking == pytest.approx(coasting)
    buffer = P.r + (0.4 + P.v_o_max) * (math.pi - 0.1) / P.beta
    assert accelerating - coasting == pytest.approx(
        P.gamma ** 2 / P.beta * 2.0 * math.cos(0.1) / buffer)


@pytest.mark.parametrize('state', [
    (-0.5, 0.3, 0.0, 0.3, 0.5, 0.0), (-0.25, 1.0, 0.2, 1.0 - math.pi / 2, 0.3, -1.0),
    (-1.9, -2.5, -0.7, 2.9, 0.2, 3.5), (0.0, 0.0, 0.4, 3.0, 0.45, 0.1),
    (-0.1, 3.1, 1.5, -3.1, 0.25, -0.5),
])
def test_matches_independent_transcription(state):
    x1, x2, x3, x5, x6, a = state
    assert u_ca(P, loom=x1, los=x2, los_rate=x3, heading=x5, speed=x6, accel=a) == \
        pytest.approx(printed_u_ca(*state), rel=1e-12, abs=1e-12)


def test_alpha0_sign_convention_and_wrap():
    # x5 - x2 = 0 -> +1 (">= 0"); x5 - x2 = pi is kept as +pi; -pi wraps to +pi.
    assert raw_side(0.4, 0.4) == 1.0
    assert raw_side(0.0, -math.pi) == 1.0
    assert raw_side(0.0, math.pi) == 1.0
    assert raw_side(-0.1, 0.0) == -1.0
    # wrapping: 2 pi apart is the same state
    a = u_ca(P, loom=-0.3, los=0.2, los_rate=0.1, heading=2.0, speed=0.3, accel=0.0)
    b = u_ca(P, loom=-0.3, los=0.2 + 2 * math.pi, los_rate=0.1, heading=2.0 - 4 * math.pi,
             speed=0.3, accel=0.0)
    assert a == pytest.approx(b, rel=1e-12)


states = st.tuples(
    st.floats(-5.0, 0.0), st.floats(-math.pi, math.pi), st.floats(-5.0, 5.0),
    st.floats(-math.pi, math.pi), st.floats(0.2, 0.5), st.floats(-3.5, 3.5))


@settings(max_examples=300, deadline=None)
@given(states)
def test_mirror_symmetry(state):
    x1, x2, x3, x5, x6, a = state
    d = float(wrap_angle(x5 - x2))
    if abs(d) < 1e-9 or abs(abs(d) - math.pi) < 1e-9:
        return  # on the switching surfaces alpha_0 is not odd
    u = u_ca(P, loom=x1, los=x2, los_rate=x3, heading=x5, speed=x6, accel=a)
    mirrored = u_ca(P, loom=x1, los=-x2, los_rate=-x3, heading=-x5, speed=x6, accel=a)
    assert mirrored == pytest.approx(-u, rel=1e-9, abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(states)
def test_magnitude_is_nonnegative_when_approaching(state):
    x1, x2, x3, x5, x6, a = state
    m = u_ca_magnitude(P, loom=x1, los=x2, los_rate=x3, heading=x5, speed=x6, accel=a)
    assert float(m) >= 0.0


def test_scalar_equals_vectorised_and_broadcasts():
    rng = np.random.default_rng(3)
    n = 1000
    cols = dict(loom=rng.uniform(-3, 0, n), los=rng.uniform(-4, 4, n),
                los_rate=rng.uniform(-2, 2, n), heading=rng.uniform(-4, 4, n),
                speed=rng.uniform(0.2, 0.5, n), accel=rng.uniform(-3, 3, n))
    vec = u_ca(P, **cols)
    assert isinstance(vec, np.ndarray) and vec.shape == (n,)
    scalar = [u_ca(P, **{k: float(v[i]) for k, v in cols.items()}) for i in range(n)]
    assert all(isinstance(s, float) for s in scalar)
    np.testing.assert_array_equal(vec, np.array(scalar))
    grid = u_ca(P, loom=np.array([[-0.1], [-0.2]]), los=0.0, los_rate=0.0,
                heading=np.array([0.1, 0.2, 0.3]), speed=0.4, accel=0.0)
    assert grid.shape == (2, 3)
