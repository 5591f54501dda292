"""PosePairer: the frames the perception emulator (and evaluate) form from two streams."""

import pytest

from loom_avoid_ros.core import ParameterError
from loom_avoid_ros.core.pairing import PosePairer, PoseSample, Rejection


def s(t, x=0.0, vx=0.0, frame='map'):
    return PoseSample(t, frame, x, 0.0, 0.0, vx, 0.0)


def test_exact_pairing_survives_interleaved_instants():
    p = PosePairer('exact')
    assert p.add('robot', s(1.0)) is None
    assert p.add('robot', s(2.0)) is None          # instant 2 before instant 1 is complete
    robot, obstacle = p.add('obstacle', s(1.0, x=3.0))
    assert (robot.stamp, obstacle.x) == (1.0, 3.0)
    robot, obstacle = p.add('obstacle', s(2.0, x=2.5))
    assert (robot.stamp, obstacle.x) == (2.0, 2.5)


def test_exact_pairing_drops_instants_that_can_no_longer_pair():
    p = PosePairer('exact')
    p.add('robot', s(1.0))
    p.add('robot', s(2.0))
    assert p.add('obstacle', s(2.0)) is not None    # instant 1 lost its obstacle sample
    assert p.add('obstacle', s(3.0)) is None
    assert p.add('robot', s(3.0)) is not None


def test_latest_pairing_extrapolates_and_rejects_old_pairs():
    p = PosePairer('latest', max_pair_age=0.1)
    assert p.add('obstacle', s(0.95, x=3.0, vx=-1.0)) is None
    robot, obstacle = p.add('robot', s(1.0))
    assert obstacle.stamp == 1.0 and obstacle.x == pytest.approx(2.95)
    result = p.add('robot', s(1.2))
    assert isinstance(result, Rejection) and result.reason == 'pair_too_old'


def test_stamps_must_increase_and_frames_must_match():
    p = PosePairer('exact')
    p.add('robot', s(1.0))
    result = p.add('robot', s(1.0))
    assert isinstance(result, Rejection) and result.reason == 'robot_stamp_not_increasing'
    result = p.add('obstacle', s(1.0, frame='odom'))
    assert isinstance(result, Rejection) and result.reason == 'frame_mismatch'


def test_pose_only_streams_get_estimated_velocities():
    p = PosePairer('exact', velocity_time_constant=0.0)
    for which in ('robot', 'obstacle'):
        assert p.add(which, PoseSample(0.0, 'map', 0.0 if which == 'robot' else 4.0, 0.0,
                                       0.0)) is None
    p.add('obstacle', PoseSample(0.1, 'map', 3.9, 0.0, 0.0))
    robot, obstacle = p.add('robot', PoseSample(0.1, 'map', 0.05, 0.0, 0.0))
    assert robot.vx == pytest.approx(0.5) and obstacle.vx == pytest.approx(-1.0)


def test_bad_configuration():
    with pytest.raises(ParameterError, match='pairing'):
        PosePairer('closest')
    with pytest.raises(ParameterError, match='max_pair_age'):
        PosePairer('latest', max_pair_age=-1.0)
