"""Several obstacles over DDS: the lockstep loop equals the pure core step for step, and its bag
re-evaluates to the recorded commands and plots every obstacle.

crowd_crossing (multi-core's shipped 3-obstacle scenario): 1200 steps, the selection rule
switches obstacle several times, so a step the DDS loop gets wrong (a message of one obstacle
lost, ids swapped, the rule's clock not run on a frame without measurements) shows up.
The bag test records its first 12 s.
"""

import numpy as np
import pytest

from loom_avoid_ros.bag.data import RunData, run_parameters
from loom_avoid_ros.bag.evaluate import compare_summaries, evaluate_run
from loom_avoid_ros.bag.plot import build_figures
from loom_avoid_ros.bag.read import open_bag
from loom_avoid_ros.core import load_scenario, simulate
from loom_avoid_ros.core.scenario import builtin_scenarios, dump_scenario
from loom_avoid_ros.demo import run_loop
from test_loop import assert_same_run, processes_mentioning

pytestmark = [pytest.mark.ros, pytest.mark.slow]
SCENARIO = builtin_scenarios()['crowd_crossing']


def assert_same_obstacles(actual, expected):
    assert [o['name'] for o in actual] == [o['name'] for o in expected]
    for a, e in zip(actual, expected):
        assert a['rho_min'] == pytest.approx(e['rho_min'], abs=1e-6)
        assert a['tau_min'] == pytest.approx(e['tau_min'], abs=1e-6)
        assert a['entered_anti_target'] == e['entered_anti_target']


def test_three_obstacles_over_dds_equal_the_pure_core_step_for_step(tmp_path,
                                                                     record_property):
    out = tmp_path / 'crowd'
    summary = run_loop(str(SCENARIO), out, trace=True)
    assert not processes_mentioning(str(out)), 'a node outlived the run'
    trace = np.load(out / 'trace.npz')
    core = simulate(load_scenario(SCENARIO))
    names = core.obstacle_names
    assert len(names) == 3 and core.summary['switches'] > 0  # the rule did switch obstacles
    for key in ('rho_min', 'tau_min', 'engaged_time', 'real_time_factor'):
        record_property(key, summary[key])
    # same commands and engagement at every step, every obstacle where the core has it
    assert_same_run(summary, trace, core)
    c = core.columns
    for k in range(len(names)):
        for q in ('x', 'y', 'rho'):
            np.testing.assert_allclose(trace[f'obs_{k}_{q}'], c[f'obstacles_{q}'][:, k],
                                       rtol=0, atol=1e-9)
    assert summary['obstacles'] == list(names)
    assert_same_obstacles(summary['per_obstacle'], core.summary['per_obstacle'])
    for key in ('tau_min', 'entered_anti_target', 'collided'):
        assert summary[key] == pytest.approx(core.summary[key], abs=1e-6), key
    assert not summary['collided']


def test_a_three_obstacle_bag_re_evaluates_to_its_commands_and_plots_every_obstacle(tmp_path):
    # the first 12 s (both crossings and all 8 switches of the rule): a loaded machine's
    # recorder can fall more than the publishers' 100-message history behind on a long run
    short = load_scenario(SCENARIO).with_changes(duration=12.0)
    path = dump_scenario(short, tmp_path / 'crowd_12s.yaml')
    out = tmp_path / 'crowd'
    summary = run_loop(str(path), out, record=True)
    core = simulate(load_scenario(path))
    c, names = core.columns, core.obstacle_names
    assert summary['steps'] == 600 and core.summary['switches'] > 0
    bag = open_bag(out / 'bag')
    assert bag.closed_cleanly and bag.topics['/cmd_vel'].count == 600
    for name in names:
        assert bag.has(f'/obstacles/{name}/pose')
    assert bag.has('/perception/multi') and not bag.has('/perception')
    assert bag.has('/ground_truth/ranges')
    run, params = RunData(bag), run_parameters(bag)
    assert params.multi and params.obstacle_ids == names
    result = evaluate_run(run, params)
    a = result.agreement
    assert a['compared_steps'] == a['recorded_steps'] == len(c['t'])
    assert a['omega']['max'] == 0.0 and a['v']['max'] == 0.0 and a['u_ca']['max'] == 0.0
    assert a['engaged_mismatches'] == 0
    assert compare_summaries(result.summary, core.summary, atol=1e-9) == []
    assert compare_summaries(result.recorded_summary, result.summary, atol=1e-9) == []
    assert_same_obstacles(result.summary['per_obstacle'], core.summary['per_obstacle'])
    # the re-run does use the recorded rule: another one gives other commands
    other = evaluate_run(run, run_parameters(bag, overrides={'selection.rule': 'loom'}))
    assert other.agreement['omega']['max'] > 0.1

    # the figures draw every obstacle's path and perception
    figures, skipped = build_figures(run, params, figures=['trajectories', 'perception'])
    gids = {ln.get_gid() for ln in figures['trajectories'].axes[0].get_lines()}
    assert {'obstacle', *(f'obstacle_{n}' for n in names[1:])} <= gids, gids
    loom = {ln.get_gid() for ln in figures['perception'].axes[0].get_lines()}
    assert {'loom', *(f'loom_{n}' for n in names[1:])} <= loom, loom


def test_a_noisy_delayed_camera_on_two_obstacles_matches_the_core(tmp_path):
    # each obstacle's own seeded noise and dropout streams and delay line go through DDS
    noisy = load_scenario(builtin_scenarios()['two_converging']).with_changes(
        duration=14.0, perception={'los_noise_std': 0.01, 'los_rate_noise_std': 0.02,
                                   'loom_noise_std': 0.05, 'delay': 0.06, 'dropout': 0.1})
    path = dump_scenario(noisy, tmp_path / 'two_converging_noisy.yaml')
    summary = run_loop(str(path), tmp_path / 'run', trace=True)
    trace = np.load(tmp_path / 'run' / 'trace.npz')
    core = simulate(load_scenario(path))
    assert core.summary['engaged_time'] > 0.0
    valid = core.columns['obstacles_meas_valid']
    assert 0 < valid.sum() < valid.size  # dropouts (and the delay's first frames) happen
    assert_same_run(summary, trace, core)
    assert_same_obstacles(summary['per_obstacle'], core.summary['per_obstacle'])


def test_several_obstacles_in_real_time_with_the_live_view(tmp_path):
    # not deterministic (the nodes on their timers): every obstacle moves, is summarised
    # and drawn, and the avoidance node's commands arrive
    short = load_scenario(builtin_scenarios()['two_converging']).with_changes(duration=4.0)
    path = dump_scenario(short, tmp_path / 'two_4s.yaml')
    summary = run_loop(str(path), tmp_path / 'run', record=True, rate_factor=4.0)
    core = simulate(load_scenario(path))
    assert summary['mode'] == 'realtime' and summary['steps'] == 200
    assert [o['name'] for o in summary['per_obstacle']] == list(core.obstacle_names)
    assert summary['steps_without_command'] < summary['steps']
    bag = open_bag(tmp_path / 'run' / 'bag')
    for name in core.obstacle_names:
        assert bag.topics[f'/obstacles/{name}/pose'].count == 200
    assert bag.has('/perception/multi')
    drawn = {(m.ns, m.id) for msg in bag.decode('/sim/markers') for m in msg.markers}
    assert {('obstacle', 0), ('obstacle', 1), ('safety_radius', 1)} <= drawn, drawn
