"""Several obstacles in the scalar core: every obstacle moves and is measured, summaries."""

import json

import numpy as np
import pytest

from loom_avoid_ros.cli import main
from loom_avoid_ros.core import load_scenario, simulate
from loom_avoid_ros.core.errors import ParameterError
from loom_avoid_ros.core.metrics import OBSTACLE_KEYS, json_safe
from loom_avoid_ros.core.perception import MultiPerception, PerceptionConfig, PerceptionModel
from loom_avoid_ros.core.scenario import builtin_scenarios

SHIPPED = builtin_scenarios()


def check_summary(result):
    s, names = result.summary, result.scenario.obstacle_names
    per = s['per_obstacle']
    assert [p['name'] for p in per] == list(names)
    assert all(tuple(p) == OBSTACLE_KEYS for p in per)
    assert s['rho_min'] == min(p['rho_min'] for p in per)
    assert s['tau_min'] == min(p['tau_min'] for p in per)
    assert s['entered_anti_target'] == any(p['entered_anti_target'] for p in per)
    rho = result.columns['obstacles_rho']
    assert rho.shape == (result.scenario.steps, len(names))
    np.testing.assert_array_equal(rho[:, 0], result.columns['rho'])
    assert [p['rho_min'] for p in per] == [float(v) for v in rho.min(axis=0)]
    assert not s['theorem_applies']


@pytest.mark.parametrize('name', ['two_converging', 'parked_plus_oncoming'])
def test_shipped_multi_obstacle_scenarios_stay_out_of_t(name):
    scenario = load_scenario(SHIPPED[name])
    result = simulate(scenario)
    check_summary(result)
    per = {p['name']: round(p['rho_min'], 3) for p in result.summary['per_obstacle']}
    assert not result.summary['entered_anti_target'], per
    # every obstacle was measured and each one is a threat: without avoidance the robot
    # enters T (so the run above is a test of the rule, not of harmless geometry)
    assert result.columns['obstacles_meas_valid'].all(axis=0).all()
    baseline = simulate(scenario, avoidance=False).summary
    assert baseline['entered_anti_target'] and baseline['collided']


def test_simulate_command_prints_and_writes_per_obstacle(tmp_path, capsys):
    assert main(['simulate', '--scenario', str(SHIPPED['crowd_crossing']),
                 '--out', str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert 'per_obstacle' in text
    for name in ('from_left', 'from_right', 'oncoming'):
        assert f'    {name}  rho_min' in text
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert [p['name'] for p in summary['per_obstacle']] == ['from_left', 'from_right',
                                                            'oncoming']
    assert summary['entered_anti_target'] is False and summary['collided'] is False
    assert summary['rho_min'] == min(p['rho_min'] for p in summary['per_obstacle'])


def test_multi_perception_streams():
    cfg = PerceptionConfig(los_noise_std=0.1, los_rate_noise_std=0.1, loom_noise_std=0.1,
                           dropout=0.2, delay=0.04)
    multi = MultiPerception(cfg, ('a', 'b'), seed=5)
    single = PerceptionModel(cfg, seed=5)
    robot = ((0.0, 0.0), (0.4, 0.0), 0.0)
    obstacle = ((3.0, 1.0), (-0.5, 0.0))
    pairs = 0
    for i in range(30):
        t = 0.02 * i
        out = multi.observe(t, *robot, [obstacle, obstacle])
        ref = single.observe(t, *robot, *obstacle)
        a = [m for m in out if m.obstacle_id == 'a']
        assert len(a) == len(ref)
        for m, r in zip(a, ref):   # the first obstacle: exactly a single-obstacle run
            assert m.stamp == r.stamp and int(m.reason) == int(r.reason)
            np.testing.assert_array_equal([m.los, m.los_rate, m.loom],
                                          [r.los, r.los_rate, r.loom])
        b = {m.stamp: m for m in out if m.obstacle_id == 'b' and bool(m.valid)}
        for m in a:  # the second obstacle, at the same place, has its own noise
            if bool(m.valid) and m.stamp in b:
                assert float(b[m.stamp].los) != float(m.los)
                pairs += 1
    assert pairs > 10
    with pytest.raises(ParameterError):
        MultiPerception(cfg, ('a', 'a'))
    with pytest.raises(ParameterError):
        multi.observe(1.0, *robot, [obstacle])


def test_custom_perception_refuses_several_obstacles():
    scenario = load_scenario(SHIPPED['two_converging'])
    with pytest.raises(ParameterError, match='one obstacle'):
        simulate(scenario, perception=PerceptionModel(scenario.perception))


def test_json_safe_reaches_per_obstacle():
    s = json_safe({'tau_min': float('inf'),
                   'per_obstacle': [{'name': 'a', 'tau_min': float('inf')}]})
    assert s == {'tau_min': None, 'per_obstacle': [{'name': 'a', 'tau_min': None}]}
