"""The platform velocity limiter: J100 braking limit and the coupled (turning-radius) limiter."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from loom_avoid_ros.core.errors import ParameterError, ScenarioError
from loom_avoid_ros.core.scenario import load_scenario, scenario_from_mapping
from loom_avoid_ros.core.unicycle import (JACKAL_J100_COUPLED_LIMITS, JACKAL_J100_LIMITS,
                                          JACKAL_LIMITS, RobotLimits, UnicycleState,
                                          limit_velocity, robot_step)

DT = 0.02  # [s] the J100 controller's 50 Hz


def _old_robot_step(state, v_cmd, w_cmd, dt, limits):
    """The limiter as it was before decel_max / preserve_turning_radius existed."""
    v_target = np.clip(np.asarray(v_cmd, float), -limits.v_max, limits.v_max)
    w_target = np.clip(np.asarray(w_cmd, float), -limits.w_max, limits.w_max)
    v_old, w_old = np.asarray(state.v, float), np.asarray(state.w, float)
    v = v_old + np.clip(v_target - v_old, -limits.a_max * dt, limits.a_max * dt)
    w = w_old + np.clip(w_target - w_old, -limits.alpha_max * dt, limits.alpha_max * dt)
    return v, w


def test_defaults_keep_the_original_model_bit_for_bit():
    rng = np.random.default_rng(3)
    v0, w0 = rng.uniform(-2, 2, 500), rng.uniform(-4, 4, 500)
    vc, wc = rng.uniform(-5, 5, 500), rng.uniform(-30, 30, 500)
    state = UnicycleState(0.0, 0.0, 0.0, v0, w0)
    new = robot_step(state, vc, wc, DT, JACKAL_LIMITS)
    old_v, old_w = _old_robot_step(state, vc, wc, DT, JACKAL_LIMITS)
    assert np.array_equal(new.v, old_v) and np.array_equal(new.w, old_w)
    assert JACKAL_LIMITS.legacy and not JACKAL_J100_LIMITS.legacy


@pytest.mark.parametrize('v0, v_cmd, symmetric, j100', [
    (1.0, 2.0, 1.04, 1.04),     # speeding up forward: 2.0 m/s^2 either way
    (1.0, 0.0, 0.96, 0.92),     # braking forward: the J100 brakes at 4.0 m/s^2
    (-1.0, -2.0, -1.04, -1.04),  # speeding up in reverse
    (-1.0, 0.0, -0.96, -0.92),  # braking in reverse
    (0.0, -1.0, -0.04, -0.04),  # from rest: the speed-up limit in both directions
    (0.05, -1.0, 0.01, -0.03),  # the sign of the previous speed picks the side: brakes through 0
    (1.99, 5.0, 2.0, 2.0),      # velocity limit
])
def test_linear_accelerating_vs_braking(v0, v_cmd, symmetric, j100):
    for limits, expected in ((JACKAL_LIMITS, symmetric), (JACKAL_J100_LIMITS, j100)):
        v, w = limit_velocity(v_cmd, 0.0, v0, 0.0, DT, limits)
        assert float(v) == pytest.approx(expected, abs=1e-12), limits
        assert float(w) == 0.0


def test_angular_limits_are_symmetric_on_the_j100():
    for w0, w_cmd, expected in ((1.0, 0.0, 0.92), (1.0, 9.0, 1.08), (-3.95, -9.0, -4.0)):
        _, w = limit_velocity(0.0, w_cmd, 0.0, w0, DT, JACKAL_J100_LIMITS)
        assert float(w) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize('state, cmd, coupled, independent', [
    # a turn command above w_max scales v down with it (radius 0.1/4 = 0.5/20 kept)
    ((0.1, 4.0), (0.5, 20.0), (0.1, 4.0), (0.14, 4.0)),
    # from rest toward radius 1: both axes advance by one common factor (0.04 / 1.0)
    ((0.0, 0.0), (1.0, 1.0), (0.04, 0.04), (0.04, 0.08)),
    # braking along radius 0.5: s = 1.92 on omega, v follows it (0.96, not the 0.92 allowed)
    ((1.0, 2.0), (0.5, 1.0), (0.96, 1.92), (0.92, 1.92)),
    # the command itself is reachable: taken as is
    ((0.5, 1.0), (0.51, 1.02), (0.51, 1.02), (0.51, 1.02)),
    # a sharp turn from a straight run cannot keep the radius in one step: each axis slews
    # toward the scaled target (0.1, 4.0) at its own limit
    ((0.5, 0.0), (0.5, 20.0), (0.42, 0.08), (0.5, 0.08)),
])
def test_turning_radius_preserved_when_saturating(state, cmd, coupled, independent):
    for limits, expected in ((JACKAL_J100_COUPLED_LIMITS, coupled),
                             (JACKAL_J100_LIMITS, independent)):
        v, w = limit_velocity(cmd[0], cmd[1], state[0], state[1], DT, limits)
        assert (float(v), float(w)) == pytest.approx(expected, abs=1e-12), limits


def test_coupled_limiter_converges_to_the_scaled_command():
    s = UnicycleState(0.0, 0.0, 0.0, 0.5, 0.0)
    for _ in range(100):
        s = robot_step(s, 0.5, 20.0, DT, JACKAL_J100_COUPLED_LIMITS)
    assert float(s.v) == pytest.approx(0.1) and float(s.w) == pytest.approx(4.0)


finite = st.floats(-1e3, 1e3, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(st.floats(-2.0, 2.0), st.floats(-4.0, 4.0), finite, finite,
       st.sampled_from([JACKAL_LIMITS, JACKAL_J100_LIMITS, JACKAL_J100_COUPLED_LIMITS]))
def test_never_above_a_velocity_or_acceleration_limit(v0, w0, v_cmd, w_cmd, limits):
    v, w = (float(x) for x in limit_velocity(v_cmd, w_cmd, v0, w0, DT, limits))
    tol = 1e-12
    assert abs(v) <= limits.v_max + tol and abs(w) <= limits.w_max + tol
    dv, dw = v - v0, w - w0
    up, down = limits.a_max * DT, limits.brake_max * DT
    lo = -down if v0 > 0 else -up
    hi = down if v0 < 0 else up
    assert lo - tol <= dv <= hi + tol
    assert abs(dw) <= limits.alpha_max * DT + tol
    if limits.preserve_turning_radius:
        # either the command's radius is kept, or both axes moved at their own limit toward
        # the velocity-scaled command
        ratio = max(1.0, abs(v_cmd) / limits.v_max, abs(w_cmd) / limits.w_max)
        vt, wt = v_cmd / ratio, w_cmd / ratio
        kept = abs(v * w_cmd - w * v_cmd) <= 1e-9 * max(1.0, abs(v_cmd), abs(w_cmd))
        alone_v = v0 + min(max(vt - v0, lo), hi)
        alone_w = w0 + min(max(wt - w0, -limits.alpha_max * DT), limits.alpha_max * DT)
        assert kept or (v == pytest.approx(alone_v, abs=1e-12)
                        and w == pytest.approx(alone_w, abs=1e-12))


@pytest.mark.parametrize('limits', [JACKAL_LIMITS, JACKAL_J100_LIMITS,
                                    JACKAL_J100_COUPLED_LIMITS])
def test_vectorised_equals_scalar(limits):
    rng = np.random.default_rng(11)
    n = 400
    v0, w0 = rng.uniform(-2, 2, n), rng.uniform(-4, 4, n)
    vc, wc = rng.uniform(-3, 3, n), rng.uniform(-25, 25, n)
    vc[:20], wc[20:40], v0[40:60] = 0.0, 0.0, 0.0  # the zero branches too
    v, w = limit_velocity(vc, wc, v0, w0, DT, limits)
    for i in range(n):
        vs, ws = limit_velocity(float(vc[i]), float(wc[i]), float(v0[i]), float(w0[i]), DT,
                                limits)
        assert float(vs) == v[i] and float(ws) == w[i]


def test_limits_validate():
    with pytest.raises(ParameterError, match='decel_max'):
        RobotLimits(decel_max=0.0)
    with pytest.raises(ParameterError, match='preserve_turning_radius'):
        RobotLimits(preserve_turning_radius=1)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match='dt'):
        limit_velocity(0.0, 0.0, 0.0, 0.0, math.nan)
    assert JACKAL_LIMITS.brake_max == 2.0 and JACKAL_J100_LIMITS.brake_max == 4.0


def _mapping(limits):
    return {'name': 'x', 'duration': 1.0,
            'robot': {'start': {'x': 0.0, 'y': 0.0, 'yaw': 0.0}, 'limits': limits},
            'trajectory': {'type': 'line', 'start': [0.0, 0.0], 'end': [1.0, 0.0],
                           'speed': 0.3},
            'obstacle': {'model': 'constant_velocity', 'speed': 0.0,
                         'start': {'x': 5.0, 'y': 5.0, 'heading': 0.0}}}


def test_selectable_from_a_scenario():
    assert scenario_from_mapping(_mapping({})).limits == JACKAL_LIMITS
    assert scenario_from_mapping(_mapping({'profile': 'jackal_j100'})).limits \
        == JACKAL_J100_LIMITS
    coupled = scenario_from_mapping(_mapping({'profile': 'jackal_j100_coupled', 'v_max': 1.0}))
    assert coupled.limits == RobotLimits(v_max=1.0, decel_max=4.0, preserve_turning_radius=True)
    assert scenario_from_mapping(_mapping(
        {'decel_max': 4.0, 'preserve_turning_radius': True})).limits \
        == JACKAL_J100_COUPLED_LIMITS
    with pytest.raises(ScenarioError, match='robot.limits.profile'):
        scenario_from_mapping(_mapping({'profile': 'husky'}))
    with pytest.raises(ScenarioError, match='robot.limits.preserve_turning_radius'):
        scenario_from_mapping(_mapping({'preserve_turning_radius': 1.0}))
    with pytest.raises(ScenarioError, match='robot.limits.decel_max'):
        scenario_from_mapping(_mapping({'decel_max': -4.0}))


def test_shipped_scenarios_keep_the_original_limits():
    from loom_avoid_ros.core.scenario import builtin_scenarios
    for path in builtin_scenarios().values():
        assert load_scenario(path).limits.legacy, path


@pytest.mark.parametrize('profile', ['jackal_j100', 'jackal_j100_coupled'])
def test_batch_sim_runs_the_same_limiter_as_the_scalar_loop(profile):
    # core.batch calls robot_step with the scenario's limits on arrays: no change needed there.
    from loom_avoid_ros.core import simulate
    from loom_avoid_ros.core.batch import simulate_batch
    from loom_avoid_ros.core.encounters import FAMILIES, encounter_mapping
    from loom_avoid_ros.core.metrics import SUMMARY_KEYS

    scenarios = []
    for i, family in enumerate(FAMILIES):
        mapping = encounter_mapping(family, speed=0.9, angle=1.0 + 0.4 * i, miss=0.1, seed=i,
                                    duration=8.0, t_conflict=4.0, perception=None)
        mapping['robot']['limits'] = {'profile': profile}
        scenarios.append(scenario_from_mapping(mapping))
    batch = simulate_batch(scenarios)
    differs = 0
    for i, scenario in enumerate(scenarios):
        scalar = simulate(scenario).summary
        if profile == 'jackal_j100_coupled':
            legacy = simulate(scenario.with_changes(robot={**scenario.raw['robot'],
                                                           'limits': {}}))
            differs += scalar != legacy.summary
        for key in SUMMARY_KEYS:
            a, b = scalar[key], batch.encounter_summary(i)[key]
            assert b == a or b == pytest.approx(a, rel=1e-9, abs=1e-9), (key, a, b)
    if profile == 'jackal_j100_coupled':
        assert differs > 0  # the coupled limiter changes some run (else the check is empty)
