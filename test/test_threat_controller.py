"""The threat controller (the nodes' default): distance-free threat rule, escape side, steering."""

import math

import numpy as np
import pytest

from loom_avoid_ros.core import (PAPER_PARAMS, ControlInputs, ControllerConfig, Mode,
                                 ParameterError, controller_step, initial_state, los_geometry)
from loom_avoid_ros.core.controller import PRESETS, Engagement, SideRule, SpeedPolicy
from loom_avoid_ros.core.threat import escape_side, threat_geometry

P = PAPER_PARAMS
CFG = ControllerConfig()


def inputs(**kw):
    base = dict(t=1.0, new_measurement=True, stamp=1.0, loom=-0.3, los=0.0, los_rate=0.0,
                heading=0.0, speed=0.4, accel=0.0, odometry_age=0.0, u_tr=0.0, v_tr=0.4,
                v_prev=0.4)
    base.update(kw)
    return ControlInputs(**base)


def step(config=CFG, state=None, **kw):
    return controller_step(config, P, state if state is not None else initial_state(),
                           inputs(**kw))


def test_defaults_are_the_threat_preset_and_hysteresis_is_the_old_default():
    assert CFG == PRESETS['threat'] == ControllerConfig.preset('threat')
    assert (CFG.engagement, CFG.side_rule, CFG.speed_policy) == (
        Engagement.THREAT, SideRule.ESCAPE, SpeedPolicy.WIDEN)
    old = ControllerConfig.preset('hysteresis')
    assert (old.engagement, old.engage_ttc, old.release_ttc, old.release_hold, old.side_rule,
            old.side_fade, old.speed_policy, old.turn_rate_limit, old.perception_timeout,
            old.odometry_timeout) == (Engagement.HYSTERESIS, 8.0, 16.0, 1.0, SideRule.HOLD,
                                      0.3, SpeedPolicy.MAX, 4.0, 0.3, 0.3)
    paper = PRESETS['paper']
    assert (paper.engagement, paper.side_rule, paper.side_fade, paper.speed_policy) == (
        Engagement.ALWAYS, SideRule.RAW, 0.0, SpeedPolicy.TRACKING)
    assert ControllerConfig.preset('hysteresis', engage_ttc=4.0).engage_ttc == 4.0
    with pytest.raises(ParameterError):
        ControllerConfig.preset('clever')


@pytest.mark.parametrize('kw, field', [
    ({'release_margin': 0.9}, 'release_margin'), ({'side_angle': 1.5}, 'side_angle'),
    ({'escape_angle': -0.1}, 'escape_angle'), ({'threat_miss': 0.0}, 'threat_miss'),
    ({'threat_filter': -1.0}, 'threat_filter'), ({'escape_gain': math.nan}, 'escape_gain'),
])
def test_threat_fields_are_validated(kw, field):
    with pytest.raises(ParameterError) as info:
        ControllerConfig(**kw)
    assert info.value.field == field


def test_threat_geometry_is_the_straight_line_pass_without_the_range():
    # robot at the origin heading +x at 0.4 m/s; obstacle 6 m ahead, 1.2 m left, coming at
    # 1 m/s: relative velocity (-1.4, 0), miss d = 1.2 m, closest approach in 6/1.4 s.
    robot, v_r = np.array([0.0, 0.0]), np.array([0.4, 0.0])
    obst, v_o = np.array([6.0, 1.2]), np.array([-1.0, 0.0])
    g = los_geometry(robot, v_r, obst, v_o)
    rel = 0.0 - float(g.los)
    geo = threat_geometry(g.loom, g.los_rate, rel, 0.4)
    assert float(geo.miss_ratio) * float(g.rho) == pytest.approx(1.2)
    assert float(geo.time_to_cpa) == pytest.approx(6.0 / 1.4)
    assert float(geo.rate) * float(g.rho) == pytest.approx(1.4)
    # smallest TTC of the pass: min over rho of rho / (-rho_dot) = 2 d / |v_rel|
    assert 2.0 * float(geo.miss_time) == pytest.approx(2 * 1.2 / 1.4)
    # slowest obstacle consistent with the measurement: pessimistic (the obstacle moves)
    assert 0.0 < float(geo.slow_miss) < 1.2


def test_slow_miss_is_exact_for_a_parked_obstacle_and_unknown_when_not_closing():
    robot, v_r = np.array([0.0, 0.0]), np.array([0.4, 0.0])
    obst, v_o = np.array([5.0, 0.7]), np.array([0.0, 0.0])
    g = los_geometry(robot, v_r, obst, v_o)
    geo = threat_geometry(g.loom, g.los_rate, -float(g.los), 0.4)
    assert float(geo.slow_miss) == pytest.approx(0.7)
    # moving straight away from it: no slowest obstacle is informative
    away = threat_geometry(-0.2, 0.05, math.pi, 0.4)
    assert float(away.slow_miss) == math.inf
    none = threat_geometry(0.0, 0.0, 0.0, 0.4)
    assert float(none.miss_ratio) == 0.0 and float(none.time_to_cpa) == math.inf


@pytest.mark.parametrize('los_rate, rel, side', [
    (0.2, 0.0, -1.0), (-0.2, 0.0, 1.0),            # rule 1: widen the miss the LOS shows
    (0.0, 0.5, -1.0), (0.0, -0.5, 1.0),            # rule 2: pass behind (opposite raw side)
    (0.0, 0.0, -1.0), (0.0, math.pi, -1.0),        # rule 3: starboard
])
def test_escape_side_rules(los_rate, rel, side):
    assert float(escape_side(los_rate, rel, rate_threshold=0.01, angle_threshold=0.1)) == side


def test_escape_side_thresholds_are_strict():
    # exactly at a threshold the next rule decides (a flipped comparison changes the side)
    assert float(escape_side(-0.01, 0.0, rate_threshold=0.01, angle_threshold=0.1)) == -1.0
    assert float(escape_side(-0.0100001, 0.0, rate_threshold=0.01,
                             angle_threshold=0.1)) == 1.0
    assert float(escape_side(0.0, 0.0, rate_threshold=0.0, angle_threshold=0.0)) == -1.0
    assert float(escape_side(-0.0, -0.0, rate_threshold=0.0, angle_threshold=0.0)) == -1.0


@pytest.mark.parametrize('los', [0.0, 1.0, -2.5, math.pi])
def test_the_running_controller_turns_to_starboard_at_psi_equal_lambda(los):
    # head-on / parked on the path: psi = lambda exactly, no LOS rate: turn right, every time
    for cfg in (CFG, CFG.replace(side_rate=1e-9, side_angle=0.0)):
        state, out = step(cfg, los=los, heading=los, los_rate=0.0)
        assert out.engaged and float(state.side) == -1.0
        assert float(out.omega) < 0.0
        # the LOS rate exactly at -side_rate is still a tie (strict comparison): starboard
        state, out = step(cfg, los=los, heading=los, los_rate=-cfg.side_rate)
        assert float(state.side) == -1.0 and float(out.omega) < 0.0
    vec_state, vec = controller_step(CFG, P, initial_state((3,)), inputs(
        los=np.full(3, los), heading=np.full(3, los), los_rate=np.zeros(3)))
    assert np.all(vec_state.side == -1.0) and np.all(vec.omega < 0.0)


def test_threat_rule_engages_on_a_collision_course_and_not_on_a_miss():
    # constant bearing, closing: a threat
    _, out = step(loom=-0.3, los_rate=0.0)
    assert out.engaged and out.mode == Mode.AVOIDING
    # same loom, fast-turning LOS: a miss (2 |lr| / w^2 = 2 * 0.3 / 0.18 = 3.3 s > threat_ttc)
    _, out = step(loom=-0.3, los_rate=0.3, los=0.3, heading=0.0)
    assert not out.engaged and float(out.omega) == 0.0 and float(out.v) == 0.4
    # receding, or the closest approach too far ahead
    assert not step(loom=0.0)[1].engaged
    assert not step(loom=-1.0 / (CFG.engage_ttc + 0.5))[1].engaged


def test_threat_release_needs_a_clear_miss_for_release_hold():
    state, out = step(t=0.0, stamp=0.0, loom=-0.3, los_rate=0.0)
    assert out.engaged
    clear = dict(loom=-0.2, los_rate=0.3, los=0.3)      # a clear miss: release condition
    state, out = step(state=state, t=0.1, stamp=0.1, **clear)
    assert out.engaged
    state, out = step(state=state, t=0.1 + CFG.release_hold - 0.02,
                      stamp=0.1 + CFG.release_hold - 0.02, **clear)
    assert out.engaged
    state, out = step(state=state, t=0.1 + CFG.release_hold, stamp=0.1 + CFG.release_hold,
                      **clear)
    assert not out.engaged


def test_escape_steering_turns_to_the_escape_heading_and_saturates():
    cfg = CFG.replace(turn_rate_limit=100.0)
    state, out = step(cfg, los=0.0, heading=0.0, los_rate=0.0, u_tr=0.7)
    target = -(math.pi / 2 + cfg.escape_angle)                  # starboard escape heading
    assert float(out.omega) == pytest.approx(cfg.escape_gain * target)
    assert float(out.u_tr + out.u_ca) == pytest.approx(float(out.omega))
    _, sat = step(los=0.0, heading=0.0, los_rate=0.0)
    assert float(sat.omega) == -4.0 and bool(sat.saturated)
    # at the escape heading the turn command is zero
    _, there = step(cfg, state, los=0.0, heading=target, los_rate=-0.05)
    assert float(there.omega) == pytest.approx(0.0, abs=1e-12)


def test_side_is_held_and_flipped_only_when_the_los_turns_against_it():
    state, _ = step(los_rate=0.0)
    assert float(state.side) == -1.0
    # LOS rate now says "+1" weakly: held
    state, _ = step(state=state, t=1.02, stamp=1.02, los_rate=-0.05)
    assert float(state.side) == -1.0
    # strongly against the held side (the obstacle changed course): re-chosen
    state, _ = step(state=state, t=1.04, stamp=1.04, los_rate=-0.2)
    assert float(state.side) == 1.0
    never = CFG.replace(side_flip_rate=math.inf)
    s2, _ = step(never, los_rate=0.0)
    s2, _ = step(never, s2, t=1.02, stamp=1.02, los_rate=-0.5)
    assert float(s2.side) == -1.0


def test_speed_policies_while_engaged():
    _, out = step(v_prev=0.4)
    assert float(out.v) == pytest.approx(min(P.v_r_max, 0.4 + P.a_r_max * 0.02))
    adaptive = CFG.replace(speed_policy='adaptive')
    _, toward = step(adaptive, v_prev=0.4, heading=0.2)            # heading toward it
    assert float(toward.v) == pytest.approx(0.4 - P.a_r_max * 0.02)
    _, away = step(adaptive, v_prev=0.4, heading=2.5)
    assert float(away.v) == pytest.approx(min(P.v_r_max, 0.4 + P.a_r_max * 0.02))


@pytest.mark.parametrize('los_rate, heading, slower', [
    (0.0, 0.2, True),     # constant bearing, moving across to the left: pass behind (right)
    (0.0, -0.2, True),    # the mirror image
    (0.5, -0.3, False),   # LOS turns left, side -1 (right), moving right: widen, faster
    (0.5, 0.3, True),     # the same side, still moving left: slower
    (-0.5, 0.3, False),   # mirror: side +1, moving left
    (-0.5, -0.3, True),   # mirror: side +1, moving right
])
def test_the_widen_speed_policy_slows_while_moving_to_the_non_escape_side(los_rate, heading,
                                                                        slower):
    widen = CFG.replace(speed_policy='widen')
    state, out = step(widen, v_prev=0.4, heading=heading, los_rate=los_rate)
    assert bool(out.engaged)
    side = float(state.side)
    assert (side * math.sin(heading) < 0.0) == slower
    expected = 0.4 - P.a_r_max * 0.02 if slower else min(P.v_r_max, 0.4 + P.a_r_max * 0.02)
    assert float(out.v) == pytest.approx(expected)


def test_threat_filter_smooths_after_the_first_measurement():
    cfg = CFG.replace(threat_filter=0.5)
    state, _ = step(cfg, t=0.0, stamp=0.0, loom=-0.3, los_rate=0.1)
    assert float(state.smooth_loom) == -0.3 and float(state.smooth_los_rate) == 0.1
    state, _ = step(cfg, state, t=0.02, stamp=0.02, loom=-0.5, los_rate=0.3)
    gain = 1.0 - math.exp(-0.02 / 0.5)
    assert float(state.smooth_loom) == pytest.approx(-0.3 - 0.2 * gain)
    assert float(state.smooth_los_rate) == pytest.approx(0.1 + 0.2 * gain)
    raw, _ = step(t=0.0, stamp=0.0, loom=-0.5, los_rate=0.3)
    assert float(raw.smooth_loom) == -0.5


@pytest.mark.parametrize('field', ['heading', 'speed', 'u_tr', 'v_tr', 'los_rate', 'los'])
def test_non_finite_inputs_stop_the_threat_controller(field):
    _, out = step(**{field: float('nan')})
    assert np.isfinite(out.v) and np.isfinite(out.omega)
    if out.mode == Mode.STOP_INVALID_INPUT:
        assert float(out.v) == 0.0 and float(out.omega) == 0.0


def test_threat_controller_vectorised_equals_scalar():
    rng = np.random.default_rng(2)
    n = 64
    vals = dict(loom=rng.uniform(-1, 0, n), los=rng.uniform(-3, 3, n),
                los_rate=rng.uniform(-0.5, 0.5, n), heading=rng.uniform(-3, 3, n),
                speed=rng.uniform(0.2, 0.5, n))
    state_v, out_v = controller_step(CFG, P, initial_state((n,)), inputs(**vals))
    for i in range(n):
        state, out = step(**{k: float(v[i]) for k, v in vals.items()})
        assert float(out.omega) == out_v.omega[i] and bool(out.engaged) == out_v.engaged[i]
        assert float(out.v) == out_v.v[i] and float(state.side) == state_v.side[i]


def test_engage_hold_debounces_the_threat_condition():
    cfg = CFG.replace(engage_hold=0.1)
    state, out = step(cfg, t=0.0, stamp=0.0)
    assert not out.engaged and float(state.threat_since) == 0.0
    state, out = step(cfg, state, t=0.08, stamp=0.08)
    assert not out.engaged
    # a dip out of the condition restarts the clock
    state, out = step(cfg, state, t=0.1, stamp=0.1, loom=0.0)
    assert not out.engaged and float(state.threat_since) == math.inf
    state, out = step(cfg, state, t=0.12, stamp=0.12)
    state, out = step(cfg, state, t=0.2, stamp=0.2)
    assert not out.engaged
    state, out = step(cfg, state, t=0.22, stamp=0.22)
    assert out.engaged


def test_escape_cone_keeps_tracking_inside_the_band_and_turns_outside():
    cfg = CFG.replace(escape_cone=0.5, turn_rate_limit=100.0)
    edge = math.pi / 2 + cfg.escape_angle
    state, _ = step(cfg, los=0.0, heading=0.0, los_rate=0.0)       # side -1 (starboard)
    assert float(state.side) == -1.0
    # inside the band (heading -(edge - 0.2)): the mission's turn command, untouched
    _, inside = step(cfg, state, los=0.0, heading=-(edge - 0.2), los_rate=0.0, u_tr=0.3)
    assert float(inside.omega) == 0.3 and float(inside.u_ca) == 0.0
    # short of the band: turned to its near edge
    _, short = step(cfg, state, los=0.0, heading=-0.2, los_rate=0.0, u_tr=0.3)
    assert float(short.omega) == pytest.approx(cfg.escape_gain * (-(edge - 0.5) + 0.2))
    # without a cone (the default) the same heading turns to the escape heading itself
    _, full = step(CFG.replace(turn_rate_limit=100.0), state, los=0.0, heading=-(edge - 0.2),
                   los_rate=0.0, u_tr=0.3)
    assert float(full.omega) == pytest.approx(CFG.escape_gain * -0.2)


def test_rear_angle_leaves_an_obstacle_behind_off_its_course_without_turning_back():
    # obstacle behind-left (LOS 0.3 rad short of straight back), escape side +1 (the robot's
    # heading is clockwise of the LOS: pass behind means to the right)
    los = math.pi - 0.3
    cfg = CFG.replace(rear_angle=0.6, turn_rate_limit=100.0)
    state, _ = step(cfg, los=los, heading=0.0, los_rate=0.0)
    assert bool(state.engaged) and float(state.side) == 1.0
    top = math.pi - 0.6                       # heading off the LOS accepted at most
    # heading nearly straight away (0.44 rad short of pi off the LOS): turned to the rear edge
    _, away = step(cfg, state, los=los, heading=-0.4, los_rate=0.0, u_tr=0.3)
    assert float(away.omega) == pytest.approx(cfg.escape_gain * (los + top - 2 * math.pi + 0.4))
    assert float(away.omega) < 0.0            # to the right, off the obstacle's course
    # between the escape heading and the rear edge: the mission's command, untouched
    _, inside = step(cfg, state, los=los, heading=-1.2, los_rate=0.0, u_tr=0.3)
    assert float(inside.omega) == 0.3 and float(inside.u_ca) == 0.0
    # without rear_angle the same heading is turned back to the escape heading
    plain = cfg.replace(rear_angle=0.0)
    _, back = step(plain, state, los=los, heading=-1.2, los_rate=0.0, u_tr=0.3)
    hi = math.pi / 2 + cfg.escape_angle
    assert float(back.omega) == pytest.approx(cfg.escape_gain * (los + hi - 2 * math.pi + 1.2))
    # an obstacle ahead is unaffected: short of the escape heading it turns to it
    _, ahead = step(cfg, state, los=0.0, heading=-0.2, los_rate=0.0)
    assert float(ahead.omega) == pytest.approx(cfg.escape_gain * (hi + 0.2))


def test_rear_angle_is_validated():
    for bad in (-0.1, 2.0, math.nan, True):
        with pytest.raises(ParameterError):
            CFG.replace(rear_angle=bad)


def test_side_memory_keeps_the_side_for_a_re_engagement_soon_after_a_release():
    # engaged on side +1 (LOS turning clockwise), released, re-engaged with lambda_dot weakly of
    # the other sign (the robot's own rejoin turn): the side is kept within side_memory, chosen
    # afresh after it, and re-chosen when the LOS turns against it faster than side_flip_rate
    from loom_avoid_ros.core.fast_step import from_arrays, scalar_step, to_arrays
    clear = dict(loom=-0.2, los_rate=-0.3, los=-0.3)     # a clear miss, on the held side

    def release_then_engage(cfg, gap, los_rate):
        state, _ = step(cfg, t=0.0, stamp=0.0, loom=-0.3, los_rate=-0.05)
        assert float(state.side) == 1.0
        state, _ = step(cfg, state, t=0.1, stamp=0.1, **clear)
        t = 0.1 + cfg.release_hold
        state, out = step(cfg, state, t=t, stamp=t, **clear)
        assert not out.engaged and float(state.released_at) == pytest.approx(t)
        kw = dict(t=t + gap, stamp=t + gap, loom=-0.3, los_rate=los_rate)
        new, out = step(cfg, state, **kw)
        fast, fout = scalar_step(cfg, P, from_arrays(state), inputs(**kw))
        assert fast == from_arrays(new) and fout.engaged and bool(out.engaged)
        assert to_arrays(fast).released_at == pytest.approx(t)
        return float(new.side)

    assert CFG.side_memory == 5.0
    assert release_then_engage(CFG, 2.0, 0.03) == 1.0                  # kept
    assert release_then_engage(CFG, CFG.side_memory + 0.1, 0.03) == -1.0  # too late: afresh
    assert release_then_engage(CFG, 2.0, 0.15) == -1.0                 # against it: re-chosen
    assert release_then_engage(CFG.replace(side_memory=0.0), 2.0, 0.03) == -1.0


def test_side_memory_is_validated():
    for bad in (-1.0, math.inf, math.nan, True):
        with pytest.raises(ParameterError) as info:
            ControllerConfig(side_memory=bad)
        assert info.value.field == 'side_memory'
