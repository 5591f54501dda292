"""Several obstacles' tracker streams paired with the robot's (core.multi_pairing), and the
emulator's obstacle list parameters (core.node_params)."""

import pytest

from loom_avoid_ros.core.errors import ParameterError
from loom_avoid_ros.core.multi_pairing import MultiPosePairer
from loom_avoid_ros.core.node_params import (obstacle_pose_topics, obstacle_trackers,
                                             perception_output)
from loom_avoid_ros.core.pairing import PoseSample


def sample(t, x=0.0, y=0.0, frame='map'):
    return PoseSample(t, frame, x, y, 0.0, 0.1, 0.0)


def test_exact_pairing_emits_a_frame_once_every_obstacle_is_in():
    pairer = MultiPosePairer(('a', 'b', 'c'), 'exact')
    assert pairer.add_obstacle('a', sample(0.0, 1.0)) == ([], [])
    assert pairer.add_robot(sample(0.0)) == ([], [])
    assert pairer.add_obstacle('c', sample(0.0, 3.0)) == ([], [])
    frames, rejections = pairer.add_obstacle('b', sample(0.0, 2.0))
    assert not rejections and len(frames) == 1
    (frame,) = frames
    assert frame.robot.stamp == 0.0 and list(frame.obstacles) == ['a', 'b', 'c']
    assert [o.x for o in frame.obstacles.values()] == [1.0, 2.0, 3.0]


def test_exact_pairing_drops_a_frame_that_can_no_longer_complete():
    pairer = MultiPosePairer(('a', 'b'), 'exact')
    pairer.add_robot(sample(0.0))
    pairer.add_obstacle('a', sample(0.0))  # b's pose of t = 0 never comes
    for obstacle in ('a', 'b'):
        pairer.add_obstacle(obstacle, sample(0.02))
    frames, _ = pairer.add_robot(sample(0.02))
    assert [f.robot.stamp for f in frames] == [0.02] and pairer.dropped == 1
    # a late pose of the dropped instant makes no frame (its stamp goes backwards)
    frames, rejections = pairer.add_obstacle('b', sample(0.0))
    assert frames == [] and [r.reason for r in rejections] == ['obstacle_stamp_not_increasing']


def test_latest_pairing_leaves_out_an_obstacle_whose_pose_is_too_old():
    pairer = MultiPosePairer(('a', 'b'), 'latest', max_pair_age=0.1)
    pairer.add_obstacle('a', sample(0.95, 1.0))
    pairer.add_obstacle('b', sample(0.5, 2.0))
    frames, rejections = pairer.add_robot(sample(1.0))
    assert [r.reason for r in rejections] == ['pair_too_old']
    (frame,) = frames
    assert list(frame.obstacles) == ['a']
    assert frame.obstacles['a'].stamp == 1.0  # extrapolated to the robot's stamp
    assert frame.obstacles['a'].x == pytest.approx(1.0 + 0.1 * 0.05)


def test_repeated_or_missing_ids_are_refused():
    with pytest.raises(ParameterError, match='distinct'):
        MultiPosePairer(('a', 'a'))
    with pytest.raises(ParameterError):
        MultiPosePairer(())


def test_obstacle_list_parameters():
    assert obstacle_trackers(['obstacle'], ['obstacle/pose']) == (('obstacle', 'obstacle/pose'),)
    assert obstacle_trackers(['a', 'b'], ['x/pose', 'y/pose']) == (('a', 'x/pose'),
                                                                    ('b', 'y/pose'))
    with pytest.raises(ParameterError, match='2 topic.*3 obstacle id'):
        obstacle_trackers(['a', 'b', 'c'], ['x', 'y'])
    with pytest.raises(ParameterError, match='a appears more than once'):
        obstacle_trackers(['a', 'a'], ['x', 'y'])
    with pytest.raises(ParameterError, match='x appears more than once'):
        obstacle_trackers(['a', 'b'], ['x', 'x'])
    with pytest.raises(ParameterError, match='empty entry'):
        obstacle_trackers(['a', ''], ['x', 'y'])
    with pytest.raises(ParameterError, match='at least one'):
        obstacle_trackers([], [])
    assert perception_output('auto', 1) == 'single' and perception_output('auto', 3) == 'multi'
    assert perception_output('multi', 1) == 'multi'
    with pytest.raises(ParameterError, match='carries one obstacle, 2'):
        perception_output('single', 2)
    assert obstacle_pose_topics(['obstacle']) == ('obstacle/pose',)
    assert obstacle_pose_topics(['a', 'b']) == ('obstacles/a/pose', 'obstacles/b/pose')


def test_the_avoidance_table_carries_every_field_of_the_selection_rule():
    import dataclasses

    from loom_avoid_ros.core.multi_threat import SelectionConfig
    from loom_avoid_ros.core.node_params import (AVOIDANCE, selection_from_parameters,
                                                 selection_parameters)

    names = {s.name for s in AVOIDANCE}
    fields = {f.name for f in dataclasses.fields(SelectionConfig)}
    assert {f'selection.{f}' for f in fields} <= names
    rule = SelectionConfig(rule='greedy', switch_margin=1.25, switch_dwell=0.0,
                           reselect_side=False)
    flat = {f'selection.{k}': v for k, v in selection_parameters(rule).items()}
    assert selection_from_parameters(flat) == rule
    assert selection_from_parameters({}) == SelectionConfig()
    with pytest.raises(ParameterError, match='selection.switch_dwell'):
        selection_from_parameters({'selection.switch_dwell': -1.0})
