"""The closed loop on the camera path (pure core): rendered images, detection, estimation."""

import json
import math

import numpy as np
import pytest

from conftest import KnownLimitError, known_limit

from loom_avoid_ros.cli import main as cli
from loom_avoid_ros.core import load_scenario, simulate
from loom_avoid_ros.core.camera import CameraConfig
from loom_avoid_ros.core.camera_estimation import CameraPerception, perception_source
from loom_avoid_ros.core.scenario import builtin_scenarios

SHIPPED = builtin_scenarios()


def run(name, **camera):
    scenario = load_scenario(SHIPPED[name])
    return simulate(scenario, perception=CameraPerception(CameraConfig(**camera),
                                                          seed=scenario.seed))


@pytest.mark.parametrize('name', ['paper_scenario_1', 'paper_scenario_2'])
def test_a_single_120_deg_camera_avoids_the_paper_scenarios(name):
    result = run(name)                              # the default camera: 120 deg, 640x480
    s = result.summary
    assert not s['collided'] and not s['entered_anti_target'], s
    assert s['rho_min'] > 1.0, s
    # the out-of-view policy replaced the stop: no stale-perception stop while engaged
    assert not np.any(result.columns['mode'] == 2)


@pytest.mark.parametrize('name', ['paper_scenario_1', 'paper_scenario_2'])
def test_an_all_round_ring_is_close_to_the_tracker_emulator(name):
    ring = run(name, count=4, hfov=math.radians(100.0)).summary
    tracker = simulate(load_scenario(SHIPPED[name])).summary
    assert not ring['collided'] and not ring['entered_anti_target']
    # measured (speed_policy widen): Scenario 1 ring 1.637 vs tracker 1.653 m, Scenario 2
    # 1.990 vs 1.810 m (the ring's pixel LOS moves the slow-down phases; it passes further)
    assert ring['rho_min'] >= tracker['rho_min'] - 0.15
    assert ring['rho_min'] == pytest.approx(tracker['rho_min'], abs=0.25)


@pytest.mark.xfail(strict=True, raises=KnownLimitError, reason=(
    'the stale-perception stop alone (coast_time 0) with a 120 deg camera stops the robot in '
    'front of the obstacle in Scenario 1: rho_min 0.037 m; the default out-of-view policy '
    '(predict 2 s, release 2 s) gives 1.35 m'))
def test_stopping_when_the_obstacle_leaves_the_view_collides():
    s = run('paper_scenario_1', coast_time=0.0, release_time=0.0).summary
    assert s['rho_min'] < 0.1 and s['engaged_time'] > 0.0, s   # the limit, pinned
    known_limit(not s['collided'], s)


def test_stopping_alone_scrapes_by_in_scenario_2():
    # with the mission clock frozen while stopped, the stop alone stays just outside r = 0.5 m
    # in Scenario 2 (rho_min 0.585 m; it was 0.107 m before the freeze); the policy: 1.35 m
    s = run('paper_scenario_2', coast_time=0.0, release_time=0.0).summary
    policy = run('paper_scenario_2').summary
    assert not s['collided'] and s['rho_min'] < 0.7, s
    assert policy['rho_min'] > s['rho_min'] + 0.5, (policy['rho_min'], s['rho_min'])


def test_camera_runs_are_deterministic():
    a = run('paper_scenario_2', noise_std=3.0, width=320, height=240).columns
    b = run('paper_scenario_2', noise_std=3.0, width=320, height=240).columns
    np.testing.assert_array_equal(a['w_cmd'], b['w_cmd'])
    np.testing.assert_array_equal(a['meas_loom'], b['meas_loom'])


def test_perception_source_choice():
    scenario = load_scenario(SHIPPED['paper_scenario_1'])
    assert perception_source(scenario) == ('tracker', None)
    kind, cam = perception_source(scenario.with_changes(camera={'hfov_deg': 90}))
    assert kind == 'camera' and cam.config.hfov == pytest.approx(math.radians(90.0))
    kind, cam = perception_source(scenario, 'camera')
    assert cam.config == CameraConfig()


def test_cli_simulate_with_the_camera(tmp_path, capsys):
    assert cli(['simulate', '--scenario', 'paper_scenario_1', '--perception', 'camera',
                '--out', str(tmp_path)]) == 0
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['perception_source'] == 'camera' and not summary['collided']
    assert cli(['simulate', '--out', str(tmp_path)]) == 0
    assert json.loads((tmp_path / 'summary.json').read_text())['perception_source'] == 'tracker'
