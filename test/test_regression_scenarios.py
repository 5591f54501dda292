"""Regression encounters (config/scenarios/harm_*, near_miss_*, parked_exactly_on_path).

Each harm mechanism found while building the threat controller is a scenario file: an
encounter that no avoidance passes outside T and a controller entered T in. The tests pin what
each controller does there (pure core; the batch simulator gives the same, tests in
test_batch.py).
"""

import numpy as np
import pytest

from conftest import KnownLimitError, known_limit

from loom_avoid_ros.core import ControllerConfig, load_scenario, simulate
from loom_avoid_ros.core.scenario import builtin_scenarios

SHIPPED = builtin_scenarios()
HYSTERESIS = ControllerConfig.preset('hysteresis')


def run(name, **kw):
    return simulate(load_scenario(SHIPPED[name]), **kw)


def known_limit_stays_out(name):
    """The default controller on ``name``: KnownLimitError (with rho_min) if it enters T."""
    summary = run(name).summary
    known_limit(not summary['entered_anti_target'], f'{name}: rho_min {summary["rho_min"]:.3f} m')


@pytest.mark.parametrize('name', ['harm_crossing_sideswipe', 'harm_crossing_slow',
                                  'harm_zigzag_late_turn', 'harm_zigzag_close_start',
                                  'harm_rear_spiral', 'harm_overtaking_rear',
                                  'harm_overtaking_rejoin', 'harm_random_rear_fast',
                                  'harm_crossing_rear', 'harm_zigzag_flip_overshoot'])
def test_without_avoidance_the_harm_encounters_stay_out_of_t(name):
    summary = run(name, avoidance=False).summary
    assert not summary['entered_anti_target'], summary


def heading_off_obstacle_course(columns):
    """|wrap(robot heading - obstacle heading)| [deg] per step."""
    d = columns['robot_yaw'] - columns['obstacle_heading']
    return np.degrees(np.abs(np.arctan2(np.sin(d), np.cos(d))))


def test_sideswipe_hysteresis_runs_along_the_obstacle_and_the_threat_controller_does_not():
    # The traced mechanism: an obstacle faster than V_r,max crossing from the side; the
    # hysteresis controller turns away from the LOS -- along the obstacle's course (4.7 s of
    # its 5.9 s engaged within 30 deg of it) -- and is side-swiped; the threat controller
    # widens the miss across the obstacle's course instead.
    old = run('harm_crossing_sideswipe', controller=HYSTERESIS)
    assert old.summary['entered_anti_target'] and old.summary['rho_min'] < 0.2
    engaged = old.columns['engaged']
    assert np.count_nonzero(heading_off_obstacle_course(old.columns)[engaged] < 30.0) * 0.02 > 4.0
    new = run('harm_crossing_sideswipe')
    assert not new.summary['entered_anti_target'] and new.summary['rho_min'] > 1.0
    engaged = new.columns['engaged']
    assert np.all(heading_off_obstacle_course(new.columns)[engaged] > 30.0)


def test_slow_crossing_hysteresis_enters_t_and_the_threat_controller_does_not():
    assert run('harm_crossing_slow', controller=HYSTERESIS).summary['entered_anti_target']
    summary = run('harm_crossing_slow').summary
    assert not summary['entered_anti_target'] and summary['rho_min'] > 1.0


REAR = ControllerConfig().replace(rear_angle=0.4)
MAX = ControllerConfig().replace(speed_policy='max')   # the default before speed_policy widen
NO_MEMORY = MAX.replace(side_memory=0.0)


def test_an_obstacle_from_behind_is_left_off_its_course_with_rear_angle():
    # Turned back to the escape heading (rear_angle 0, the default) the robot moves sideways in
    # front of an obstacle coming up from behind and enters T (pinned); with rear_angle 0.4 rad
    # it keeps moving on, off the obstacle's course, and stays out.
    old = run('harm_rear_spiral').summary
    assert old['entered_anti_target'] and old['rho_min'] == pytest.approx(0.447, abs=0.005)
    summary = run('harm_rear_spiral', controller=REAR).summary
    assert not summary['entered_anti_target'] and summary['rho_min'] > 0.6, summary


@pytest.mark.parametrize('name, rho', [('harm_overtaking_rear', 0.248),
                                       ('harm_overtaking_rejoin', 0.280)])
def test_a_re_engagement_after_a_release_keeps_the_side(name, rho):
    # An overtaker: the escape (side chosen from lambda_dot) makes the pass look clear, avoidance
    # releases, the tracking law turns the robot back toward the path and that turn moves
    # lambda_dot to the other sign. Chosen afresh (side_memory 0, the default before) the
    # re-engagement takes the other side and crosses in front of the overtaker (pinned); with
    # side_memory (default 5 s) it keeps the side and stays out of T. (Found with
    # speed_policy max; with widen, the default now, side_memory 0 stays out as well.)
    old = run(name, controller=NO_MEMORY).summary
    assert old['entered_anti_target'] and old['rho_min'] == pytest.approx(rho, abs=0.005)
    summary = run(name).summary
    assert not summary['entered_anti_target'] and summary['rho_min'] > 1.0, summary
    assert run(name, controller=REAR).summary['rho_min'] > 1.0
    assert run(name, controller=MAX.replace(side_memory=5.0)).summary['rho_min'] > 1.0


@pytest.mark.xfail(strict=True, raises=KnownLimitError, reason=(
                   'known harm of the default threat controller: an obstacle from behind that no '
                   'avoidance passes outside T (rho_min 0.83 m); turned back to the escape '
                   'heading the robot enters T (0.447 m). rear_angle 0.4 rad fixes it and the '
                   'ideal-camera campaign harm (seed 7: overtaking 0.21 -> 0 %), but through the '
                   'noisy camera it makes overtaking harm 0 -> 4.0 % (seed 11, n 300), so it is '
                   'not the default'))
def test_the_default_leaves_an_obstacle_from_behind_off_its_course():
    known_limit_stays_out('harm_rear_spiral')


REAR_FAST = 'harm_random_rear_fast'


def test_a_faster_obstacle_from_behind_is_as_measured():
    # the known failure, pinned (update together with the xfail below when it changes)
    summary = run(REAR_FAST).summary
    assert summary['entered_anti_target']
    assert summary['rho_min'] == pytest.approx(0.328, abs=0.005)
    assert run(REAR_FAST, controller=MAX).summary['rho_min'] == pytest.approx(0.202, abs=0.005)
    rear = run(REAR_FAST, controller=ControllerConfig().replace(rear_angle=0.8)).summary
    assert not rear['entered_anti_target']
    assert rear['rho_min'] == pytest.approx(0.569, abs=0.005)


@pytest.mark.xfail(strict=True, raises=KnownLimitError, reason=(
                   'known harm of the default threat controller: an obstacle catching up from '
                   'behind (accelerating to 1.37 m/s) that no avoidance passes outside T '
                   '(rho_min 1.96 m); the robot keeps turning back to the escape heading, '
                   '107-115 deg off the LOS, its beam to the obstacle, and enters T (0.328 m; '
                   '0.202 m with speed_policy max). rear_angle 0.8 keeps it out (0.569 m) but '
                   'raised random harm and pair T entry on seed 11, so it is not the default'))
def test_a_faster_obstacle_from_behind_stays_out_of_t():
    known_limit_stays_out(REAR_FAST)


def test_an_obstacle_from_the_rear_quarter_is_let_pass_with_speed_policy_widen():
    # 0.65 m/s from the right quarter: fleeing at V_r,max across its course (speed_policy max,
    # the default before) enters T (pinned); widen slows while the robot still moves across
    # the LOS toward the obstacle's side, lets it pass, and stays out.
    old = run('harm_crossing_rear', controller=MAX).summary
    assert old['entered_anti_target'] and old['rho_min'] == pytest.approx(0.444, abs=0.005)
    summary = run('harm_crossing_rear').summary
    assert not summary['entered_anti_target'] and summary['rho_min'] > 1.0, summary


ZIGZAG_HARM = [('harm_zigzag_close_start', 0.440)]
FLIP = 'harm_zigzag_flip_overshoot'


def test_zigzag_flip_overshoot_is_as_measured():
    # the known failure, pinned (update together with the xfail below when it changes): the
    # side flips when the zig-zag swings (t ~ 3 s) and the turn overshoots toward the LOS
    result = run(FLIP)
    assert result.summary['entered_anti_target']
    assert result.summary['rho_min'] == pytest.approx(0.268, abs=0.005)   # max: 0.118 m
    assert run(FLIP, controller=MAX).summary['rho_min'] == pytest.approx(0.118, abs=0.005)
    c = result.columns
    rel = np.degrees(np.abs(np.angle(np.exp(1j * (c['robot_yaw'] - c['meas_los'])))))
    late = (c['t'] > 4.6) & (c['t'] < 5.0)
    assert np.all(c['engaged'][late]) and rel[late].min() < 80.0   # past 107 deg, toward it


@pytest.mark.xfail(strict=True, raises=KnownLimitError, reason=(
                   'known harm of the threat controller: a zig-zagging obstacle at 1.89 m/s '
                   'that no avoidance passes outside T (rho_min 1.49 m) swings at its half '
                   'period; the side flips (lambda_dot past side_flip_rate against it) and the '
                   '146 deg turn overshoots the new escape heading by 40 deg toward the LOS under '
                   'the 4 rad/s^2 turn acceleration (rho_min 0.268 m; 0.118 m with '
                   'speed_policy max). Not fixed by rear_angle '
                   '(0.105 m); a braking turn sqrt(2 alpha |error|) reduced T entry but raised '
                   'zig-zag harm (seed 21, n 3000: 16 -> 27), never flipping raised it '
                   '(seed 1: 3 -> 18 of 1200)'))
def test_zigzag_flip_overshoot_stays_out_of_t():
    known_limit_stays_out(FLIP)


@pytest.mark.parametrize('name, rho', ZIGZAG_HARM)
def test_zigzag_harm_is_as_measured(name, rho):
    # the known failure, pinned (update together with the xfail below when it changes)
    summary = run(name).summary
    assert summary['entered_anti_target']
    assert summary['rho_min'] == pytest.approx(rho, abs=0.005)
    assert not run(name, controller=HYSTERESIS).summary['entered_anti_target']


@pytest.mark.parametrize('name', [n for n, _ in ZIGZAG_HARM])
@pytest.mark.xfail(strict=True, raises=KnownLimitError, reason=(
                   'known harm of the threat controller: a zig-zagging obstacle that no '
                   'avoidance passes outside T (rho_min 0.88 m) swings toward the side the '
                   'robot dodged to; the threat controller enters T (rho_min 0.440 m, TTC '
                   '0.70 s), also with rear_angle 0.4 or 0.8 (0.412 m); the hysteresis '
                   'controller stays out (2.12 m)'))
def test_zigzag_harm_encounters_stay_out_of_t(name):
    known_limit_stays_out(name)


def test_a_near_miss_needs_no_big_manoeuvre():
    summary = run('near_miss_crossing').summary
    assert not summary['entered_anti_target']
    assert summary['max_tracking_error'] < 1.0
    old = run('near_miss_crossing', controller=HYSTERESIS).summary
    assert old['max_tracking_error'] > 4.0      # the hysteresis controller swerved 5 m


def test_parked_exactly_on_the_path_passes_to_starboard():
    result = run('parked_exactly_on_path')
    c = result.columns
    i = int(np.argmin(c['rho']))
    assert not result.summary['entered_anti_target']
    assert c['robot_y'][i] < 0.0                 # turned right: obstacle on the robot's left
    # the hysteresis controller's side at this exact tie is the raw sign of psi - lambda = 0
    old = run('parked_exactly_on_path', controller=HYSTERESIS).columns
    assert old['robot_y'][int(np.argmin(old['rho']))] > 0.0


def test_a_late_zigzag_turn_is_let_pass_with_speed_policy_widen():
    # harm of the threat controller with speed_policy max (pinned); widen stays out
    old = run('harm_zigzag_late_turn', controller=MAX).summary
    assert old['entered_anti_target'] and old['rho_min'] == pytest.approx(0.475, abs=0.005)
    summary = run('harm_zigzag_late_turn').summary
    assert not summary['entered_anti_target'] and summary['rho_min'] > 0.55, summary
