"""Scenarios with several obstacles: the obstacles: list, names, round trip, errors."""

import copy

import pytest
import yaml

from loom_avoid_ros.core import ScenarioError, dump_scenario, load_scenario, scenario_from_mapping
from loom_avoid_ros.core.multi_threat import SelectionConfig, SelectionRule
from loom_avoid_ros.core.scenario import SINGLE_OBSTACLE_NAME, NamedObstacle, builtin_scenarios

SHIPPED = builtin_scenarios()
MULTI = ('crowd_crossing', 'two_converging', 'parked_plus_oncoming')


def single():
    return yaml.safe_load(SHIPPED['crossing_left'].read_text())


def listed(n=3, names=None):
    data = single()
    obstacle = data.pop('obstacle')
    entries = []
    for i in range(n):
        entry = copy.deepcopy(obstacle)
        entry['start']['x'] += i
        if names is not None and names[i] is not None:
            entry['name'] = names[i]
        entries.append(entry)
    data['obstacles'] = entries
    return data


def test_a_single_obstacle_is_named_obstacle_and_has_no_more():
    s = scenario_from_mapping(single())
    assert s.obstacle_names == (SINGLE_OBSTACLE_NAME,) == ('obstacle',)
    assert s.more_obstacles == ()
    assert s.obstacles == (NamedObstacle('obstacle', s.obstacle_start, s.obstacle),)
    assert s.selection == SelectionConfig()


def test_obstacles_list_default_names_and_first_obstacle_fields():
    s = scenario_from_mapping(listed(3))
    assert s.obstacle_names == ('obstacle_1', 'obstacle_2', 'obstacle_3')
    assert [o.start.x for o in s.obstacles] == [3.2, 4.2, 5.2]
    # the existing fields are the first obstacle, so single-obstacle code keeps working
    assert s.obstacle_start == s.obstacles[0].start and s.obstacle == s.obstacles[0].model
    assert len(s.more_obstacles) == 2


def test_names_given_and_mixed_with_defaults():
    s = scenario_from_mapping(listed(3, ['ped_a', None, 'cart']))
    assert s.obstacle_names == ('ped_a', 'obstacle_2', 'cart')


@pytest.mark.parametrize('names, message', [
    (['a', 'a'], 'duplicate'),
    (['a', '1b'], 'ROS name token'),
    (['a', 'b c'], 'ROS name token'),
    (['a', 'b__c'], 'ROS name token'),
    (['a', '/b'], 'ROS name token'),
    (['obstacle_2', None], 'duplicate'),
])
def test_bad_names_are_scenario_errors(names, message):
    with pytest.raises(ScenarioError, match=message) as info:
        scenario_from_mapping(listed(2, names), 'multi.yaml')
    assert 'obstacles[1].name' in str(info.value)


def test_obstacle_and_obstacles_together_or_empty_or_named_single():
    data = listed(2)
    data['obstacle'] = single()['obstacle']
    with pytest.raises(ScenarioError, match='not both'):
        scenario_from_mapping(data)
    data = listed(2)
    data['obstacles'] = []
    with pytest.raises(ScenarioError, match='non-empty'):
        scenario_from_mapping(data)
    data = single()
    data['obstacle']['name'] = 'x'
    with pytest.raises(ScenarioError, match='obstacle.name'):
        scenario_from_mapping(data)
    data = listed(2)
    data['obstacles'][1]['speed'] = 'fast'
    with pytest.raises(ScenarioError, match=r'obstacles\[1\]\.speed'):
        scenario_from_mapping(data)


def test_random_obstacles_get_their_own_default_seed():
    data = listed(2)
    for entry in data['obstacles']:
        entry.clear()
        entry.update(model='random', start={'x': 3.0, 'y': 4.0, 'heading': 0.0},
                     speed_min=0.1, speed_max=0.5, turn_rate=0.5, accel=0.5, segment=2.0)
    s = scenario_from_mapping(data)
    assert s.obstacles[0].model.seed == s.seed
    assert s.obstacles[1].model.seed != s.seed


def test_selection_section():
    data = listed(2)
    data['selection'] = {'rule': 'greedy', 'switch_dwell': 0.5, 'reselect_side': False}
    s = scenario_from_mapping(data)
    assert s.selection == SelectionConfig(SelectionRule.GREEDY, 0.5, 0.5, False)
    data['selection'] = {'rule': 'vote'}
    with pytest.raises(ScenarioError, match='selection'):
        scenario_from_mapping(data)
    data['selection'] = {'switch_dwell': -1.0}
    with pytest.raises(ScenarioError, match='selection.switch_dwell'):
        scenario_from_mapping(data)


@pytest.mark.parametrize('name', MULTI)
def test_shipped_multi_obstacle_scenarios_round_trip(name, tmp_path):
    s = load_scenario(SHIPPED[name])
    assert 2 <= len(s.obstacles) <= 4
    copy_ = load_scenario(dump_scenario(s, tmp_path / f'{name}.yaml'))
    assert copy_ == s and copy_.obstacles == s.obstacles


def test_with_changes_keeps_the_list(tmp_path):
    s = scenario_from_mapping(listed(3))
    changed = s.with_changes(duration=5.0)
    assert changed.obstacles == s.obstacles and changed.duration == 5.0
