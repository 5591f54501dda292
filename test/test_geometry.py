"""LOS geometry: eq. lambdadot and the range rate agree with finite differences."""

import math

from hypothesis import assume, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from loom_avoid_ros.core import loom_from_range, los_geometry, wrap_angle

coord = st.floats(-20.0, 20.0)
speed = st.floats(0.0, 3.0)
angle = st.floats(-math.pi, math.pi)


@settings(max_examples=300, deadline=None)
@given(coord, coord, angle, speed, coord, coord, angle, speed)
def test_rates_match_finite_differences(xr, yr, psr, vr, xo, yo, pso, vo):
    pr, po = np.array([xr, yr]), np.array([xo, yo])
    assume(np.linalg.norm(po - pr) > 0.5)
    vel_r = vr * np.array([math.cos(psr), math.sin(psr)])
    vel_o = vo * np.array([math.cos(pso), math.sin(pso)])
    g = los_geometry(pr, vel_r, po, vel_o)
    h = 1e-6
    ahead = los_geometry(pr + h * vel_r, vel_r, po + h * vel_o, vel_o)
    behind = los_geometry(pr - h * vel_r, vel_r, po - h * vel_o, vel_o)
    assert (ahead.rho - behind.rho) / (2 * h) == pytest.approx(g.rho_dot, abs=1e-5)
    dlos = float(wrap_angle(ahead.los - behind.los))
    assert dlos / (2 * h) == pytest.approx(g.los_rate, abs=1e-5)
    # eq. lambdadot in the paper's form
    lam = g.los
    printed = (vo * math.sin(pso - lam) - vr * math.sin(psr - lam)) / g.rho
    assert g.los_rate == pytest.approx(printed, abs=1e-9)
    # eq. loom
    assert g.loom == pytest.approx(min(g.rho_dot / g.rho, 0.0))
    assert g.loom <= 0.0


def test_known_configuration():
    # obstacle 2 m straight ahead (+x) closing at 1 m/s: lambda 0, no LOS rate, loom -0.5
    g = los_geometry([0, 0], [0.5, 0], [2, 0], [-0.5, 0])
    assert (g.rho, g.los, g.los_rate, g.rho_dot, g.loom) == pytest.approx((2, 0, 0, -1, -0.5))
    # obstacle directly behind: lambda is +pi, never -pi
    assert los_geometry([0, 0], [0, 0], [-1, 0], [0, 0]).los == math.pi
    # receding: loom is 0
    assert los_geometry([0, 0], [0, 0], [0, 3], [0, 1]).loom == 0.0


def test_coincident_points_give_nan_rates():
    g = los_geometry([1, 1], [0, 0], [1, 1], [1, 0])
    assert g.rho == 0.0
    assert math.isnan(g.los_rate) and math.isnan(g.rho_dot) and math.isnan(g.loom)
    assert math.isnan(loom_from_range(0.0, -1.0))


def test_vectorised_over_encounters():
    n = 50
    rng = np.random.default_rng(0)
    pr, po = rng.normal(size=(n, 2)), rng.normal(size=(n, 2)) + 5
    vr, vo = rng.normal(size=(n, 2)), rng.normal(size=(n, 2))
    g = los_geometry(pr, vr, po, vo)
    for i in range(n):
        gi = los_geometry(pr[i], vr[i], po[i], vo[i])
        assert gi.los_rate == g.los_rate[i] and gi.loom == g.loom[i]
