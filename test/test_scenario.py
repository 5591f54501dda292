"""Scenario files: every shipped one loads; malformed ones name file, key and expected type."""

from pathlib import Path

import pytest
import yaml

from loom_avoid_ros.core import ScenarioError, dump_scenario, load_scenario, resolve_scenario
from loom_avoid_ros.core.scenario import builtin_scenarios

SHIPPED = builtin_scenarios()


def test_paper_scenarios_are_shipped():
    assert {'paper_scenario_1', 'paper_scenario_2'} <= set(SHIPPED)
    assert len(SHIPPED) >= 5


@pytest.mark.parametrize('name', sorted(SHIPPED))
def test_shipped_scenarios_load_and_round_trip(name, tmp_path):
    scenario = load_scenario(SHIPPED[name])
    assert scenario.name == name
    assert scenario.steps == round(scenario.duration * scenario.control_rate)
    copy = load_scenario(dump_scenario(scenario, tmp_path / f'{name}.yaml'))
    assert copy == scenario


def write(tmp_path, data):
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


def base():
    return yaml.safe_load(SHIPPED['paper_scenario_1'].read_text())


@pytest.mark.parametrize('mutate, key, expected', [
    (lambda d: d.update(duration='long'), 'duration', 'a number'),
    (lambda d: d['robot']['start'].pop('x'), 'robot.start.x', 'missing'),
    (lambda d: d['obstacle'].update(speed=[1]), 'obstacle.speed', 'a number'),
    (lambda d: d['obstacle'].update(model='teleport'), 'obstacle.model', 'one of'),
    (lambda d: d['trajectory'].update(cx=[1, 'a']), 'trajectory.cx[1]', 'a number'),
    (lambda d: d.update(perception={'dropout': 1.5}), 'perception.dropout', 'probability'),
    (lambda d: d.update(params={'tau_safe': -1.0}), 'params.tau_safe', 'outside'),
    (lambda d: d.update(params={'gama': 1.0}), 'params.gama', 'unknown key'),
    (lambda d: d.update(controller={'engagement': 'maybe'}), 'controller', 'not a valid'),
    (lambda d: d['robot'].update(limits={'w_max': True}), 'robot.limits.w_max', 'a number'),
    (lambda d: d.update(seed=1.5), 'seed', 'an integer'),
    (lambda d: d.update(extra=1), 'extra', 'unknown key'),
    (lambda d: d.update(control_rate=0.0), 'control_rate', 'rate'),
])
def test_malformed_scenarios_name_file_key_and_type(tmp_path, mutate, key, expected):
    data = base()
    mutate(data)
    path = write(tmp_path, data)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert str(path) in message and key in message and expected in message, message


def test_unreadable_and_non_yaml_files(tmp_path):
    with pytest.raises(ScenarioError, match='cannot read'):
        load_scenario(tmp_path / 'missing.yaml')
    with pytest.raises(ScenarioError, match='not valid YAML'):
        load_scenario(write(tmp_path, 'a: [1, 2\n'))
    with pytest.raises(ScenarioError, match='expected a mapping'):
        load_scenario(write(tmp_path, '- 1\n- 2\n'))


def test_resolve_by_name_or_path(tmp_path):
    assert resolve_scenario('paper_scenario_1') == SHIPPED['paper_scenario_1']
    assert resolve_scenario(str(SHIPPED['paper_scenario_2'])) == Path(SHIPPED['paper_scenario_2'])
    with pytest.raises(ScenarioError, match='not a shipped scenario'):
        resolve_scenario('no_such_scenario')
