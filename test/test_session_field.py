"""AvoidanceSession field rules without ROS: arming, mission end, liveness, clock, frames."""

import math

import pytest

from loom_avoid_ros.core import PAPER_PARAMS, ControllerConfig, TrackingGains, WaypointTrajectory
from loom_avoid_ros.core.controller import Mode
from loom_avoid_ros.core.perception import Measurement
from loom_avoid_ros.core.session import (AvoidanceSession, Hold, OdometrySample, PathMission,
                                         mission_end)

DT = 0.02
LINE = WaypointTrajectory(((0.0, 0.0), (1.0, 0.0)), 0.5)   # ends at mission time 2 s


def session(mission=LINE, **kwargs):
    return AvoidanceSession(params=PAPER_PARAMS, controller=ControllerConfig(),
                            tracking=TrackingGains(), mission=mission, dt=DT, **kwargs)


def drive(s, steps, *, start=0, estop=lambda k: False, measure=lambda k: None):
    """A unicycle driven by the session's commands; returns the commands."""
    out = []
    x = y = yaw = 0.0
    v = 0.0
    if s.odometry is not None:
        x, y, yaw, v = s.odometry.x, s.odometry.y, s.odometry.yaw, s.odometry.speed
    for k in range(start, start + steps):
        t = round(k * DT, 9)
        s.add_odometry(OdometrySample(t, x, y, yaw, v), ('odom', 'base_link'))
        m = measure(k)
        if m is not None:
            assert s.check_measurement(m, None) is None
            m = s.resolve(m)
        cmd = s.step(t, m, estop=estop(k))
        out.append(cmd)
        v = cmd.v
        yaw += cmd.omega * DT
        x += v * math.cos(yaw) * DT
        y += v * math.sin(yaw) * DT
    return out


def test_without_stops_the_freeze_changes_nothing_bit_for_bit():
    frozen, running = session(), session(freeze_mission_clock=False)
    a, b = drive(frozen, 300), drive(running, 300)
    assert a == b and frozen.paused == 0.0
    assert frozen.mission_time(3.0) == 3.0 - frozen.origin


def test_the_mission_clock_waits_during_an_estop():
    stopped = range(50, 150)                                     # 2 s of e-stop
    frozen = drive(session(), 200, estop=lambda k: k in stopped)
    running = drive(session(freeze_mission_clock=False), 200, estop=lambda k: k in stopped)
    assert all(c.mode is Mode.STOP_ESTOP and c.v == 0.0 for c in frozen[50:150])
    # frozen: the target waits where it was when the robot stopped
    # frozen: on release the target is where it was when the robot stopped, and moves on
    assert frozen[150].target == frozen[149].target == frozen[50].target
    assert frozen[151].target[0] == pytest.approx(frozen[50].target[0] + 0.5 * DT)
    assert frozen[150].target[0] == pytest.approx(0.5 * 50 * DT)
    # running (the old behaviour): the target ran on to the end of the path meanwhile
    assert running[150].target[0] == pytest.approx(1.0)


def test_disarmed_holds_still_and_freezes_the_clock_until_armed():
    s = session(armed=False)
    held = drive(s, 100)
    assert all(c.hold is Hold.DISARMED and c.v == 0.0 and c.omega == 0.0 for c in held)
    assert all(c.target == (0.0, 0.0) for c in held)           # the target did not move
    s.armed = True
    moving = drive(s, 20, start=100)
    assert moving[0].hold is Hold.NONE and moving[-1].v > 0.0
    assert s.paused == pytest.approx(100 * DT)


def test_disarmed_before_odometry_or_mission_is_a_held_wait():
    s = session(mission=PathMission(), armed=False)
    cmd = s.step(0.0)
    assert cmd.hold is Hold.DISARMED and cmd.mode is Mode.WAITING and cmd.target is None


def test_end_of_path_orbits_without_stop_at_goal_and_stops_with_it():
    orbit = drive(session(), 1500)                              # 30 s
    late = orbit[500:]
    assert all(c.v >= PAPER_PARAMS.v_r_min for c in late)       # never stops: it orbits
    s = session(stop_at_goal=True, goal_tolerance=0.3)
    done = drive(s, 1500)
    first = next(k for k, c in enumerate(done) if c.hold is Hold.MISSION_COMPLETE)
    assert first * DT >= mission_end(LINE) == pytest.approx(2.0)
    assert all(c.hold is Hold.MISSION_COMPLETE and c.v == 0.0 for c in done[first:])
    assert s.complete
    assert math.hypot(s.odometry.x - 1.0, s.odometry.y) <= 0.3 + PAPER_PARAMS.v_r_max * DT
    # a new mission clears it
    assert s.set_path(((1.0, 0.0), (2.0, 0.0)), 30.0, 'odom') is None
    assert not s.complete and drive(s, 5, start=1500)[-1].v > 0.0


def test_perception_required_stops_without_any_perception_engaged_or_not():
    s = session(perception_required=True)
    cmds = drive(s, 10)
    assert all(c.hold is Hold.NO_PERCEPTION and c.mode is Mode.STOP_STALE_PERCEPTION
               and c.v == 0.0 for c in cmds)
    far = drive(s, 30, start=10, measure=lambda k: Measurement.detected(
        round(k * DT, 9), math.pi / 2, 0.0, 0.0, 'base_link'))     # no threat: not engaged
    assert far[-1].hold is Hold.NONE and far[-1].v > 0.0 and not far[-1].engaged
    gone = drive(s, 30, start=40)
    timeout = ControllerConfig().perception_timeout
    stops = [k for k, c in enumerate(gone) if c.hold is Hold.NO_PERCEPTION]
    # the last measurement is 1 period before gone[0]: it is (k + 1) DT old at gone[k]
    first = round(timeout / DT) - 1
    assert stops == list(range(first, 30)) and all(gone[k].v == 0.0 for k in stops)
    assert gone[first - 1].v > 0.0 and not any(c.engaged for c in gone)
    # not required (the default): the same silence drives on
    quiet = drive(session(), 30)
    assert quiet[-1].hold is Hold.NONE and quiet[-1].v > 0.0


def test_a_path_must_be_in_the_odometry_frame():
    # before odometry a path waits for the first one, and is checked then
    early = session(mission=PathMission())
    assert early.set_path(((0.0, 0.0), (1.0, 0.0)), 0.0, 'odom') is None
    assert early.trajectory is None
    early.add_odometry(OdometrySample(5.0, 0.0, 0.0, 0.0, 0.0), ('odom', 'base_link'))
    assert early.trajectory is not None and early.step(5.0).target == (0.0, 0.0)
    late = session(mission=PathMission())
    late.set_path(((0.0, 0.0), (1.0, 0.0)), 0.0, 'map')
    late.add_odometry(OdometrySample(5.0, 0.0, 0.0, 0.0, 0.0), ('odom', 'base_link'))
    assert late.trajectory is None and 'path_frame' in late.notices[0]
    s = session(mission=PathMission())
    s.add_odometry(OdometrySample(0.0, 0.0, 0.0, 0.0, 0.0), ('odom', 'base_link'))
    wrong = s.set_path(((0.0, 0.0), (1.0, 0.0)), 0.0, 'map')
    assert wrong.reason == 'path_frame' and "'map'" in wrong.detail and s.trajectory is None
    assert s.set_path(((0.0, 0.0), (1.0, 0.0)), 0.0, 'odom') is None
    assert s.trajectory is not None


def test_a_perception_frame_that_matches_only_by_name_is_refused():
    m = Measurement.detected(0.0, 0.1, 0.0, -0.5, 'odom')
    accident = session(tracker_child_frame='tracker_link')
    accident.add_odometry(OdometrySample(0.0, 0.0, 0.0, 0.0, 0.0), ('odom', 'base_link'))
    got = accident.resolve(m)
    assert got.reason == 'perception_frame_name_accident' and 'tracker_link' in got.detail
    shared = session(tracker_child_frame='tracker_link', shared_frame=True)
    shared.add_odometry(OdometrySample(0.0, 0.0, 0.0, 0.0, 0.0), ('odom', 'base_link'))
    assert shared.resolve(m) is m
    unknown = session()                                        # accepted, with a remark once
    unknown.add_odometry(OdometrySample(0.0, 0.0, 0.0, 0.0, 0.0), ('odom', 'base_link'))
    assert unknown.resolve(m) is m and unknown.resolve(m) is m
    assert len(unknown.notices) == 1 and 'REP-105' in unknown.notices[0]
    body = unknown.resolve(Measurement.detected(0.0, 0.1, 0.0, -0.5, 'base_link'))
    assert body.frame_id == 'odom'
