"""The N-obstacle selection rule: identity with one obstacle, hysteresis, array form."""

import math

import numpy as np
import pytest

from loom_avoid_ros.core import ControllerConfig, Measurement
from loom_avoid_ros.core.control_loop import ControlLoop
from loom_avoid_ros.core.errors import ParameterError
from loom_avoid_ros.core.multi_threat import (SelectionConfig, SelectionRule, ThreatSelector,
                                              initial_selection, select_threat, switch_side,
                                              threat_scores)
from loom_avoid_ros.core.perception import PerceptionModel
from loom_avoid_ros.core.scenario import builtin_scenarios, load_scenario
from loom_avoid_ros.core.session import AvoidanceSession
from loom_avoid_ros.core.simulate import simulate

CTRL = ControllerConfig()
HOLD = SelectionConfig()


def step(config, state, t, looms, rates=None, valid=None, los=None):
    n = len(looms)
    return select_threat(config, CTRL, state, t=t, loom=np.array(looms, dtype=float),
                         los=np.zeros(n) if los is None else np.array(los, dtype=float),
                         los_rate=np.zeros(n) if rates is None else np.array(rates, dtype=float),
                         valid=np.ones(n, bool) if valid is None else np.array(valid),
                         heading=0.0, speed=0.4)


def test_one_obstacle_is_always_index_zero_and_the_state_is_untouched():
    rng = np.random.default_rng(0)
    state = initial_selection()
    for _ in range(50):
        index, new = select_threat(HOLD, CTRL, state, t=rng.random(),
                                   loom=-rng.random((1,)), los=rng.normal(size=1),
                                   los_rate=rng.normal(size=1), valid=rng.random(1) < 0.5,
                                   heading=rng.normal(), speed=0.4)
        assert index == 0 and new is state
    index, new = select_threat(HOLD, CTRL, initial_selection((7,)), t=0.0,
                               loom=np.zeros((7, 1)), los=np.zeros((7, 1)),
                               los_rate=np.zeros((7, 1)), valid=np.ones((7, 1), bool),
                               heading=np.zeros(7), speed=np.zeros(7))
    assert index.shape == (7,) and not index.any()


def test_threat_classes():
    # the robot moves across the LOS (heading pi/2, every LOS at 0): no slow-obstacle miss
    s = threat_scores(CTRL, loom=np.array([-0.2, -0.05, -0.1, 0.0, -0.5]),
                      los=np.zeros(5), los_rate=np.array([0.0, 0.0, 0.5, 0.0, 0.0]),
                      valid=np.array([True, True, True, True, False]), heading=math.pi / 2,
                      speed=0.4)
    # constant bearing at tcpa 5 s: engage; tcpa 20 s: approaching; a fast-turning LOS with
    # a 2 x 1.92 s miss time (> 1.3 x 2.5 s): a clear miss; receding; no measurement
    assert s.level.tolist() == [3, 1, 1, 0, -1]
    assert s.time_to_cpa[0] == pytest.approx(5.0)
    assert np.argmax(s.score) == 0


def test_first_choice_then_switch_only_after_dwell_and_margin():
    state = initial_selection()
    index, state = step(HOLD, state, 0.0, [-0.2, -0.1])     # tcpa 5 s vs 10 s
    assert index == 0
    # within the margin (4.76 s vs 5 s): never a switch
    for k in range(30):
        index, state = step(HOLD, state, 0.02 * k, [-0.2, -0.21])
        assert index == 0
    # clearly more threatening (2 s vs 5 s): only after switch_dwell
    t0 = 1.0
    times = []
    for k in range(20):
        t = t0 + 0.02 * k
        index, state = step(HOLD, state, t, [-0.2, -0.5])
        times.append((t, int(index)))
    first = next(t for t, i in times if i == 1)
    assert first == pytest.approx(t0 + HOLD.switch_dwell)
    assert all(i == 1 for t, i in times if t >= first)


def test_a_dip_shorter_than_the_dwell_does_not_switch():
    state = initial_selection()
    _, state = step(HOLD, state, 0.0, [-0.2, -0.1])
    for k in range(5):  # 0.1 s of a clearly better challenger, then it is gone
        index, state = step(HOLD, state, 0.02 * (k + 1), [-0.2, -0.5])
        assert index == 0
    index, state = step(HOLD, state, 0.12, [-0.2, -0.1])
    assert index == 0 and math.isinf(float(state.since))
    index, state = step(HOLD, state, 0.30, [-0.2, -0.5])
    assert index == 0  # the dwell restarts


def test_a_stale_incumbent_is_replaced_at_once_and_greedy_does_not_wait():
    state = initial_selection()
    _, state = step(HOLD, state, 0.0, [-0.5, -0.1])
    index, state = step(HOLD, state, 0.02, [-0.5, -0.1], valid=[False, True])
    assert index == 1
    greedy = SelectionConfig(rule=SelectionRule.GREEDY)
    state = initial_selection()
    _, state = step(greedy, state, 0.0, [-0.2, -0.1])
    index, _ = step(greedy, state, 0.02, [-0.2, -0.21])
    assert index == 1
    loom = SelectionConfig(rule='loom')
    index, _ = step(loom, initial_selection(), 0.0, [-0.2, -0.3], rates=[0.0, 1.0])
    assert index == 1  # the most negative loom, though it is a clear miss


def test_nothing_valid_keeps_the_incumbent():
    state = initial_selection()
    _, state = step(HOLD, state, 0.0, [-0.1, -0.5])
    index, state = step(HOLD, state, 0.02, [-0.1, -0.5], valid=[False, False])
    assert index == 1


def test_array_form_equals_row_by_row():
    rng = np.random.default_rng(3)
    n, k = 40, 3
    state = initial_selection((n,))
    rows = [initial_selection() for _ in range(n)]
    for i in range(60):
        t = 0.02 * i
        loom = -rng.random((n, k)) * 0.6
        rate = rng.normal(size=(n, k)) * 0.05
        los = rng.normal(size=(n, k))
        valid = rng.random((n, k)) < 0.9
        heading = rng.normal(size=n)
        index, state = select_threat(HOLD, CTRL, state, t=t, loom=loom, los=los,
                                     los_rate=rate, valid=valid, heading=heading,
                                     speed=np.full(n, 0.4))
        for r in range(n):
            one, rows[r] = select_threat(HOLD, CTRL, rows[r], t=t, loom=loom[r], los=los[r],
                                         los_rate=rate[r], valid=valid[r],
                                         heading=heading[r], speed=0.4)
            assert int(one) == int(index[r])


def test_switch_side_keeps_the_held_side_unless_the_new_obstacle_decides():
    assert switch_side(CTRL, 1.0, 0.0, 0.0) == 1.0           # head-on: undecided, kept
    assert switch_side(CTRL, 1.0, 0.2, 0.0) == -1.0          # LOS turns CCW: widen it, CW
    assert switch_side(CTRL, -1.0, 0.2, 0.0) == -1.0
    assert switch_side(CTRL, 1.0, 0.0, 0.5) == -1.0          # collision course: pass behind


def test_config_validation():
    with pytest.raises(ParameterError):
        SelectionConfig(rule='vote')
    with pytest.raises(ParameterError):
        SelectionConfig(switch_margin=math.inf)


def m(stamp, loom, oid, los=0.0, rate=0.0):
    return Measurement.detected(stamp, los, rate, loom, obstacle_id=oid)


def test_selector_with_one_id_passes_the_new_measurement_through():
    sel = ThreatSelector(HOLD, CTRL)
    assert sel.update(0.0, [], 0.0, 0.4).measurement is None
    a = m(0.0, -0.1, '')
    out = sel.update(0.0, [a], 0.0, 0.4)
    assert out.measurement is a and not out.switched and out.obstacle_id == ''
    assert sel.update(0.02, [], 0.0, 0.4).measurement is None
    b, c = m(0.02, -0.1, ''), m(0.04, -0.2, '')
    assert sel.update(0.04, [b, c], 0.0, 0.4).measurement is c


def test_selector_switch_feeds_the_new_obstacles_newest_measurement():
    sel = ThreatSelector(SelectionConfig(switch_dwell=0.0), CTRL)
    sel.update(0.0, [m(0.0, -0.2, 'a'), m(0.0, -0.1, 'b')], 0.0, 0.4)
    assert sel.current == 'a'
    fed = m(0.02, -0.5, 'b')
    out = sel.update(0.02, [fed], 0.0, 0.4)
    assert out.switched and out.obstacle_id == 'b' and out.measurement is fed
    # a new frame of 'a' only: the controller gets nothing new for 'b'
    out = sel.update(0.04, [m(0.04, -0.2, 'a')], 0.0, 0.4)
    assert out.obstacle_id == 'b' and out.measurement is None and not out.switched


def test_session_orders_stamps_per_obstacle():
    s = load_scenario(builtin_scenarios()['crossing_left'])
    session = AvoidanceSession(params=s.params, controller=s.controller, tracking=s.tracking,
                               mission=s.trajectory, dt=s.dt)
    assert session.check_measurement(m(1.0, -0.1, 'a'), None) is None
    assert session.check_measurement(m(0.9, -0.1, 'b'), None) is None
    assert session.check_measurement(m(0.8, -0.1, 'a'), None).reason == \
        'perception_stamp_backwards'
    assert session.last_measurement_stamp == 1.0


def test_control_loop_refuses_both_inputs():
    s = load_scenario(builtin_scenarios()['crossing_left'])
    loop = ControlLoop(s)
    with pytest.raises(ParameterError):
        loop.step(0.0, measurement=m(0.0, -0.1, ''), measurements=[], x=0.0, y=0.0,
                  heading=0.0, speed=0.4, accel=0.0, odometry_stamp=0.0)


@pytest.mark.parametrize('name, duration', [('paper_scenario_1_noisy', None),
                                            ('paper_scenario_2', 9.0)])
def test_single_obstacle_simulate_is_bit_identical_to_the_single_measurement_path(name,
                                                                                  duration):
    """The multi path (MultiPerception, measurements=[...], the selector) of simulate equals
    the single-measurement path (a PerceptionModel given as ``perception``) bit for bit."""
    s = load_scenario(builtin_scenarios()[name])
    if duration is not None:
        s = s.with_changes(duration=duration)
    multi = simulate(s)
    single = simulate(s, perception=PerceptionModel(s.perception, seed=s.seed))
    assert set(multi.columns) == set(single.columns)
    for key, col in single.columns.items():
        np.testing.assert_array_equal(multi.columns[key], col, err_msg=key)
    assert multi.summary == single.summary and 'per_obstacle' not in multi.summary


def test_the_one_robot_float_path_decides_as_the_array_form():
    from loom_avoid_ros.core.multi_threat import _select_one

    rng = np.random.default_rng(11)
    for config in (HOLD, SelectionConfig(rule='greedy'), SelectionConfig(rule='loom'),
                   SelectionConfig(switch_dwell=0.1, switch_margin=0.2)):
        for _ in range(20):
            k = int(rng.integers(2, 5))
            state = initial_selection()
            index, since = -1, math.inf
            for i in range(40):
                t = 0.02 * i
                loom = -rng.random(k) * 0.6 * (rng.random(k) < 0.9)
                rate = rng.normal(size=k) * rng.choice([0.0, 0.02, 0.3])
                los = rng.uniform(-4, 4, size=k)
                valid = rng.random(k) < 0.85
                heading, speed = float(rng.uniform(-4, 4)), float(rng.uniform(0.0, 0.5))
                a, state = select_threat(config, CTRL, state, t=t, loom=loom, los=los,
                                         los_rate=rate, valid=valid, heading=heading,
                                         speed=speed)
                index, since = _select_one(config, CTRL, index, since, t,
                                           list(zip(loom, los, rate, valid)), heading, speed)
                assert index == int(a) and since == float(state.since)


def test_a_switch_keeps_the_engagement_and_re_chooses_the_side_only_if_needed():
    s = load_scenario(builtin_scenarios()['crossing_left'])
    loop = ControlLoop(s, selection=SelectionConfig(switch_dwell=0.1))
    kw = dict(x=0.0, y=0.0, heading=0.0, speed=0.4, accel=0.0)
    # obstacle a dead ahead on a collision course (constant bearing, tcpa 4 s): engaged,
    # starboard (side -1: psi = lambda, no LOS rate)
    t = 0.0
    cmd = loop.step(t, measurements=[m(t, -0.25, 'a')], odometry_stamp=t, **kw)
    assert cmd.engaged and float(loop.state.side) == -1.0 and loop.acting_on == 'a'
    # b appears, more urgent (tcpa 1.25 s), its LOS turning clockwise (rate -0.1):
    # widening its miss wants side +1
    switched_at = None
    for k in range(1, 15):
        t = 0.02 * k
        cmd = loop.step(t, measurements=[m(t, -0.25, 'a'), m(t, -0.8, 'b', 0.3, -0.1)],
                        odometry_stamp=t, **kw)
        assert cmd.engaged
        if loop.acting_on == 'b' and switched_at is None:
            switched_at = t
    assert switched_at == pytest.approx(0.02 + 0.1)
    assert loop.switches == loop.engaged_switches == 1
    assert float(loop.state.side) == 1.0


def test_no_side_change_when_the_new_obstacle_does_not_decide_it():
    s = load_scenario(builtin_scenarios()['crossing_left'])
    loop = ControlLoop(s, selection=SelectionConfig(switch_dwell=0.0))
    kw = dict(x=0.0, y=0.0, heading=0.0, speed=0.4, accel=0.0)
    # a: ahead, LOS turning clockwise (rate -0.05): side +1
    loop.step(0.0, measurements=[m(0.0, -0.25, 'a', 0.0, -0.05)], odometry_stamp=0.0, **kw)
    assert bool(loop.state.engaged) and float(loop.state.side) == 1.0
    # b: dead ahead, constant bearing, the robot not moving across its LOS: undecided
    loop.step(0.02, measurements=[m(0.02, -0.8, 'b')], odometry_stamp=0.02, **kw)
    assert loop.acting_on == 'b' and float(loop.state.side) == 1.0
