"""Unicycle step, robot limits, obstacle models, tracking controller and trajectories."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from loom_avoid_ros.core import (PAPER_PARAMS, BoundedRandom, ConstantVelocity, LineTrajectory,
                                 ObstacleState, ParameterError, PolynomialTrajectory, Pursuit,
                                 RobotLimits, TrackingGains, UnicycleState, WaypointFollower,
                                 WaypointTrajectory, ZigZag, path_distance, robot_step,
                                 tracking_command, unicycle_step, wrap_angle)


@settings(max_examples=100, deadline=None)
@given(st.floats(-2, 2), st.floats(-5, 5), st.floats(-math.pi, math.pi), st.floats(0.001, 0.5))
def test_exact_step_matches_fine_integration(v, w, yaw, dt):
    x, y, th = unicycle_step(0.0, 0.0, yaw, v, w, dt)
    n = 2000
    xi, yi, ti = 0.0, 0.0, yaw
    for _ in range(n):  # midpoint rule
        mid = ti + 0.5 * w * dt / n
        xi += v * math.cos(mid) * dt / n
        yi += v * math.sin(mid) * dt / n
        ti += w * dt / n
    assert float(x) == pytest.approx(xi, abs=1e-7)
    assert float(y) == pytest.approx(yi, abs=1e-7)
    assert float(th) == pytest.approx(float(wrap_angle(ti)), abs=1e-9)


def test_straight_line_and_full_circle():
    assert np.allclose(unicycle_step(1.0, 2.0, 0.0, 1.0, 0.0, 2.0), (3.0, 2.0, 0.0))
    x, y, th = unicycle_step(0.0, 0.0, 0.0, 1.0, 1.0, 2 * math.pi)
    assert abs(x) < 1e-12 and abs(y) < 1e-12 and abs(wrap_angle(th)) < 1e-9


def test_robot_limits_saturate_and_slew():
    lim = RobotLimits(v_max=2.0, w_max=4.0, a_max=2.0, alpha_max=4.0)
    s = UnicycleState(0.0, 0.0, 0.0, 0.0, 0.0)
    s = robot_step(s, 10.0, -10.0, 0.1, lim)
    assert s.v == pytest.approx(0.2) and s.w == pytest.approx(-0.4)
    for _ in range(100):
        s = robot_step(s, 10.0, -10.0, 0.1, lim)
    assert s.v == pytest.approx(2.0) and s.w == pytest.approx(-4.0)
    with pytest.raises(ParameterError, match='dt'):
        robot_step(s, 0.0, 0.0, 0.0, lim)
    with pytest.raises(ParameterError, match='w_max'):
        RobotLimits(w_max=-1.0)


models = [
    ConstantVelocity(1.2, start_time=1.0, accel=0.8),
    ZigZag(0.9, base_heading=2.0, amplitude=0.6, half_period=2.0, turn_rate=0.5),
    Pursuit(1.5, turn_rate=0.5),
    WaypointFollower(((3.0, 3.0), (-2.0, 4.0), (0.0, -3.0)), 1.0, turn_rate=0.5),
    BoundedRandom(0.3, 1.1, turn_rate=0.5, accel=0.5, segment=1.5, duration=30.0, seed=4),
]


@pytest.mark.parametrize('model', models, ids=lambda m: type(m).__name__)
def test_obstacle_models_respect_their_bounds(model):
    state = ObstacleState(0.0, 0.0, 0.3)
    dt = 0.02
    robot = np.array([2.0, -1.0])
    speeds, rates = [], []
    for k in range(1500):
        prev = state
        state = model.step(state, k * dt, dt, robot)
        speeds.append(float(state.speed))
        rates.append(float(wrap_angle(state.heading - prev.heading)) / dt)
        robot = robot + np.array([0.004, 0.002])
    assert max(speeds) <= model.max_speed() + 1e-12
    assert max(abs(r) for r in rates) <= model.max_turn_rate() + 1e-9
    assert max(speeds) > 0.0


def test_constant_velocity_parks_then_ramps():
    m = ConstantVelocity(1.0, start_time=0.5, accel=2.0)
    s = ObstacleState(0.0, 0.0, 0.0)
    for k in range(25):
        s = m.step(s, k * 0.02, 0.02, np.zeros(2))
    assert float(s.x) == 0.0 and float(s.speed) == 0.0
    for k in range(25, 100):
        s = m.step(s, k * 0.02, 0.02, np.zeros(2))
    assert float(s.speed) == pytest.approx(1.0)


def test_pursuit_turns_toward_the_robot():
    m = Pursuit(1.0, turn_rate=0.5)
    s = ObstacleState(0.0, 0.0, 0.0, 1.0)
    s = m.step(s, 0.0, 0.1, np.array([0.0, 5.0]))
    assert float(s.turn_rate) == pytest.approx(0.5)


def test_tracking_command_formula_and_saturation():
    gains, p = TrackingGains(), PAPER_PARAMS
    # target 0.2 m straight ahead: psi_e = 0 -> u_tr = 0, V = 1.5 * 0.2 = 0.3
    u, v = tracking_command(gains, p, x=0, y=0, heading=0, target=np.array([0.2, 0.0]),
                            v_prev=0.3, dt=0.02)
    assert float(u) == 0.0 and float(v) == pytest.approx(0.3)
    # psi_e = +0.1 rad: u_tr = -3 sin(0.1)
    u, v = tracking_command(gains, p, x=0, y=0, heading=0.1, target=np.array([0.2, 0.0]),
                            v_prev=0.3, dt=0.02)
    assert float(u) == pytest.approx(-3 * math.sin(0.1))
    assert float(v) == pytest.approx(1.5 * 0.2 * math.cos(0.1))
    # saturations: u_tr_max = 1, V in [0.2, 0.5], |dV| <= 3.5 * dt
    u, v = tracking_command(gains, p, x=0, y=0, heading=1.5, target=np.array([5.0, 0.0]),
                            v_prev=0.2, dt=0.02)
    assert float(u) == -1.0
    assert float(v) == pytest.approx(0.2 + 3.5 * 0.02)
    _, v = tracking_command(gains, p, x=0, y=0, heading=math.pi, target=np.array([5.0, 0.0]),
                            v_prev=0.2, dt=0.02)
    assert float(v) == 0.2


def test_trajectories():
    poly = PolynomialTrajectory((1.0, 0.5), (0.0, 0.0, 0.1), t_end=10.0)
    assert np.allclose(poly.position(2.0), (2.0, 0.4))
    assert np.allclose(poly.position(20.0), poly.position(10.0))
    assert poly.position(np.array([0.0, 1.0])).shape == (2, 2)
    line = LineTrajectory((0, 0), (4, 0), speed=0.5, start_time=1.0)
    assert np.allclose(line.position(0.5), (0, 0)) and np.allclose(line.position(3.0), (1, 0))
    assert np.allclose(line.position(100.0), (4, 0))
    way = WaypointTrajectory(((0, 0), (2, 0), (2, 2)), speed=1.0)
    assert np.allclose(way.position(3.0), (2, 1))
    assert path_distance(way, (1.0, 0.5)) == pytest.approx(0.5)
    with pytest.raises(ParameterError, match='points'):
        WaypointTrajectory(((0, 0),), speed=1.0)
    with pytest.raises(ParameterError, match='t_end'):
        PolynomialTrajectory((0.0,), (0.0,), t_end=-1.0)


def test_odometry_differentiator_guards_and_filters():
    from loom_avoid_ros.core import OdometryDifferentiator
    raw = OdometryDifferentiator()
    assert raw.update(0.0, 0.3) == 0.0
    assert raw.update(0.02, 0.32) == pytest.approx(1.0)
    assert raw.update(0.021, 0.40) == pytest.approx(1.0)     # 1 ms later: skipped, no spike
    assert raw.update(0.04, 0.34) == pytest.approx(1.0)
    smooth = OdometryDifferentiator(time_constant=0.1)
    rng = np.random.default_rng(0)
    noisy = [smooth.update(0.02 * k, 0.3 + 0.005 * rng.standard_normal()) for k in range(500)]
    unfiltered = OdometryDifferentiator()
    rng = np.random.default_rng(0)
    spiky = [unfiltered.update(0.02 * k, 0.3 + 0.005 * rng.standard_normal())
             for k in range(500)]
    assert np.std(noisy[50:]) < 0.3 * np.std(spiky[50:])
    with pytest.raises(ParameterError, match='time_constant'):
        OdometryDifferentiator(time_constant=-1.0)
