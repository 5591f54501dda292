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


@pytest.mark.parametrize('name', ['harm_crossing_sideswipe', 'harm_crossing_slow',
                                  'harm_zigzag_late_turn', 'harm_zigzag_close_start',
                                  'harm_rear_spiral', 'harm_overtaking_rear'])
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


@pytest.mark.parametrize('name', ['harm_rear_spiral', 'harm_overtaking_rear'])
def test_an_obstacle_from_behind_is_left_off_its_course(name):
    # Turned back to the escape heading (rear_angle 0, the threat controller before) the robot
    # moved sideways in front of an obstacle coming up from behind and entered T; the default
    # keeps moving on, off the obstacle's course, and stays out.
    old = run(name, controller=ControllerConfig().replace(rear_angle=0.0)).summary
    assert old['entered_anti_target'] and old['rho_min'] < 0.45
    summary = run(name).summary
    assert not summary['entered_anti_target'] and summary['rho_min'] > 0.6, summary


ZIGZAG_HARM = [('harm_zigzag_late_turn', 0.491), ('harm_zigzag_close_start', 0.412)]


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
                   'avoidance passes outside T (rho_min 1.84 m / 0.88 m) swings '
                   'toward the side the robot dodged to; the threat controller enters T '
                   '(rho_min 0.491 m / 0.412 m, TTC 0.56 s / 0.62 s; rear_angle 0.4 rad, the '
                   'default); with speed_policy widen the first stays out (0.638 m) but the '
                   'pooled campaign harm rises on the tuning seeds (seed 11: 0.34 against '
                   '0.13 %; seed 13, rear_angle 0.6: 0.86 against 0.53 %); the hysteresis '
                   'controller stays out (1.71 m / 2.12 m)'))
def test_zigzag_harm_encounters_stay_out_of_t(name):
    summary = run(name).summary
    known_limit(not summary['entered_anti_target'], f'{name}: rho_min {summary["rho_min"]:.3f} m')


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
