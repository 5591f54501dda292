"""core.session, core.lockstep and core.node_params: shared by the node, simulate, evaluate."""

import dataclasses
import math

import pytest

from loom_avoid_ros.core import PAPER_PARAMS, ControllerConfig, TrackingGains, WaypointTrajectory
from loom_avoid_ros.core.controller import Mode
from loom_avoid_ros.core.errors import ParameterError
from loom_avoid_ros.core.lockstep import LockstepBuffer
from loom_avoid_ros.core.node_params import (AVOIDANCE, LAW_PARAMETERS, PERCEPTION_EMULATOR,
                                             defaults, max_range_from_parameter,
                                             max_range_parameter, mission_from_parameters,
                                             mission_parameters, session_from_parameters)
from loom_avoid_ros.core.pairing import Rejection
from loom_avoid_ros.core.params import AvoidanceParams
from loom_avoid_ros.core.perception import Measurement, PerceptionConfig, PerceptionModel
from loom_avoid_ros.core.session import (WAITING, AvoidanceSession, Command, ControlLoop,
                                         HeadingHistory, OdometrySample, PathMission)
from loom_avoid_ros.core.tracking import PolynomialTrajectory

LINE = WaypointTrajectory(((0.0, 0.0), (20.0, 0.0)), 0.4)


def session(mission=LINE, **kwargs):
    return AvoidanceSession(params=PAPER_PARAMS, controller=ControllerConfig(),
                            tracking=TrackingGains(), mission=mission, dt=0.02, **kwargs)


def odom(t, x=0.0, y=0.0, yaw=0.0, speed=0.3):
    return OdometrySample(t, x, y, yaw, speed)


# session ------------------------------------------------------------------------------------

def test_waits_without_odometry_or_mission():
    s = session()
    assert s.step(0.0) is WAITING and WAITING.mode is Mode.WAITING == -1
    assert (WAITING.v, WAITING.omega, WAITING.engaged) == (0.0, 0.0, False)
    idle = session(mission=None)
    idle.add_odometry(odom(1.0))
    assert idle.step(1.0) is WAITING
    waiting_for_path = session(mission=PathMission(0.5))
    waiting_for_path.add_odometry(odom(1.0))
    assert waiting_for_path.step(1.0) is WAITING


def test_mission_time_starts_at_the_first_odometry_and_the_speed_slews_from_the_robots():
    s = session()
    s.add_odometry(odom(10.0, speed=0.25))
    s.add_odometry(odom(10.02, x=0.01, speed=0.26))
    cmd = s.step(10.04)
    # the same period by hand: target at mission time 0.04 s, v_prev = the robot's speed
    loop = ControlLoop(params=PAPER_PARAMS, controller=ControllerConfig(),
                       tracking=TrackingGains(), trajectory=LINE, dt=0.02, v_prev=0.26)
    want = loop.step(10.04, measurement=None, x=0.01, y=0.0, heading=0.0, speed=0.26,
                     accel=(0.26 - 0.25) / 0.02, odometry_stamp=10.02,
                     target=LINE.position(10.04 - 10.0))
    assert cmd == want
    assert s.origin == 10.0 and cmd.target == tuple(float(c) for c in LINE.position(10.04 - 10.0))


def test_accel_time_constant_is_honoured():
    raw, smooth = session(), session(accel_time_constant=0.1)
    for s in (raw, smooth):
        s.add_odometry(odom(0.0, speed=0.0))
        s.add_odometry(odom(0.02, speed=0.02))
    assert raw.accel == pytest.approx(1.0)
    assert smooth.accel == pytest.approx(1.0 - math.exp(-0.2))


def test_non_finite_command_is_suppressed(monkeypatch):
    s = session()
    s.add_odometry(odom(0.0))
    # the controller turns non-finite inputs into STOP_INVALID_INPUT itself; the session's
    # guard is the last line behind it, so feed it a broken controller output directly
    broken = Command(v=math.nan, omega=0.3, u_ca=0.1, mode=Mode.TRACKING, target=(0.0, 0.0))
    monkeypatch.setattr(s.loop, 'step', lambda *args, **kwargs: broken)
    cmd = s.step(0.0)
    assert cmd.suppressed and (cmd.v, cmd.omega, cmd.u_ca) == (0.0, 0.0, 0.1)


def test_path_replaces_a_path_mission_and_starts_now():
    s = session(mission=PathMission(0.5))
    s.add_odometry(odom(2.0))
    s.set_path(((0.0, 0.0), (5.0, 0.0)), now=3.0)
    assert isinstance(s.trajectory, WaypointTrajectory)
    assert s.trajectory.speed == 0.5 and s.trajectory.start_time == pytest.approx(1.0)
    early = session(mission=PathMission(0.5))
    early.set_path(((0.0, 0.0), (5.0, 0.0)), now=3.0)  # before any odometry: from the start
    assert early.trajectory.start_time == 0.0


def test_body_frame_bearing_is_turned_with_the_heading_at_its_stamp():
    s = session()
    assert s.resolve(Measurement.detected(0.0, 0.1, 0.0, -0.5, 'odom')).reason == \
        'perception_before_odometry'
    for t, yaw in ((1.0, 0.0), (1.02, 0.1), (1.04, 0.2)):
        s.add_odometry(odom(t, yaw=yaw), ('odom', 'base_link'))
    world = s.resolve(Measurement.detected(1.03, 0.2, 0.0, -0.5, 'base_link'))
    assert world.frame_id == 'odom' and world.los == pytest.approx(0.35)
    same = Measurement.detected(1.03, 0.2, 0.0, -0.5, 'odom')
    assert s.resolve(same) is same
    other = s.resolve(Measurement.detected(1.03, 0.2, 0.0, -0.5, 'camera'))
    assert isinstance(other, Rejection) and other.reason == 'perception_frame'


def test_input_checks():
    s = session(max_future_stamp=0.5)
    ok = Measurement.detected(1.0, 0.0, 0.0, -0.1)
    assert s.check_measurement(ok, now=1.0) is None and s.last_measurement_stamp == 1.0
    reasons = [s.check_measurement(m, now=1.0).reason for m in (
        Measurement.detected(1.1, math.nan, 0.0, -0.1),
        Measurement.detected(1.1, 0.0, 0.0, 0.2),
        Measurement.detected(0.9, 0.0, 0.0, -0.1),
        Measurement.detected(2.0, 0.0, 0.0, -0.1))]
    assert reasons == ['perception_non_finite', 'perception_positive_loom',
                       'perception_stamp_backwards', 'perception_stamp_in_future']
    assert s.check_measurement(Measurement.detected(2.0, 0.0, 0.0, -0.1), now=None) is None
    s.add_odometry(odom(1.0))
    assert s.check_odometry(odom(0.5), now=1.0).reason == 'odometry_stamp_backwards'
    assert s.check_odometry(odom(9.0), now=1.0).reason == 'odometry_stamp_in_future'
    assert s.check_odometry(odom(9.0), now=0.0) is None  # sim clock not started


def test_camera_measurement_to_scalar_keeps_the_values():
    model = PerceptionModel(PerceptionConfig(), seed=0)
    (m,) = model.observe(0.5, (0.0, 0.0), (0.5, 0.0), 0.0, (4.0, 1.0), (-0.5, 0.0))
    s = m.scalar()
    assert bool(m.valid) and bool(s.valid) and s.stamp == 0.5
    assert (s.los, s.los_rate, s.loom) == (float(m.los), float(m.los_rate), float(m.loom))
    assert isinstance(s.los, float)


# heading history ----------------------------------------------------------------------------

def test_heading_history_interpolates_through_the_wrap():
    h = HeadingHistory(maxlen=3)
    with pytest.raises(ParameterError):
        h.at(0.0)
    h.add(0.0, 3.0)
    h.add(1.0, -3.0)  # +0.28 rad through pi, not -6 rad
    assert h.at(0.5) == pytest.approx(math.pi)
    assert h.at(5.0) == -3.0 and h.at(-1.0) == 3.0
    h.add(2.0, -2.0)
    h.add(3.0, -1.0)  # the oldest falls out
    assert len(h) == 3 and h.at(0.5) == -3.0 and h.at(2.5) == pytest.approx(-1.5)


# lockstep buffer ----------------------------------------------------------------------------

def test_lockstep_instant_waits_for_odometry_and_the_released_measurement():
    b = LockstepBuffer()
    m0 = Measurement.detected(0.0, 0.1, 0.0, -0.2)
    b.add_frame(0, 0)                 # frame 0 released the measurement stamped 0
    assert b.ready() == []            # no odometry yet
    b.add_odometry(0, odom(0.0), 0.5)
    assert b.ready() == []            # the measurement is still in flight
    b.add_measurement(0, m0)
    (instant,) = b.ready()
    assert instant.odometry == odom(0.0) and instant.accel == 0.5 and instant.measurement is m0
    assert b.waiting == 0


def test_lockstep_frames_in_order_nothing_released_and_a_rejected_measurement():
    b = LockstepBuffer()
    b.add_frame(20, -1)               # released nothing
    b.add_frame(40, 40)               # released one that the node rejected
    b.add_odometry(40, odom(0.04), 0.0)
    b.add_odometry(20, odom(0.02), 0.0)
    b.received(40)
    first, second = b.ready()
    assert (first.frame_ns, first.measurement) == (20, None)
    assert (second.frame_ns, second.measurement) == (40, None)


def test_lockstep_drops_a_frame_whose_odometry_never_comes():
    b = LockstepBuffer()
    b.add_frame(20, -1)
    b.add_frame(40, -1)
    b.add_odometry(40, odom(0.04), 0.0)   # odometry of 20 was rejected
    dropped, kept = b.ready()
    assert dropped.frame_ns == 20 and dropped.odometry is None
    assert kept.frame_ns == 40 and kept.odometry is not None


# parameter tables ---------------------------------------------------------------------------

def test_avoidance_table_covers_the_law_controller_and_tracker_fields():
    fields = {f.name for cls in (AvoidanceParams, ControllerConfig, TrackingGains)
              for f in dataclasses.fields(cls)}
    assert set(LAW_PARAMETERS) == fields
    names = [s.name for s in AVOIDANCE]
    assert len(names) == len(set(names))
    d = defaults(AVOIDANCE)
    assert d['accel_time_constant'] == 0.0 and d['trajectory.type'] == 'none'
    camera = {f.name for f in dataclasses.fields(PerceptionConfig)}
    assert camera <= {s.name for s in PERCEPTION_EMULATOR}
    assert defaults(PERCEPTION_EMULATOR)['max_range'] == 0.0  # unlimited


def test_max_range_zero_means_unlimited():
    assert max_range_from_parameter(0.0) == math.inf and max_range_from_parameter(5) == 5.0
    assert max_range_parameter(math.inf) == 0.0 and max_range_parameter(5.0) == 5.0


@pytest.mark.parametrize('mission', [None, PathMission(0.7), LINE,
                                     PolynomialTrajectory((0.0, 0.1), (1.0,), 30.0)])
def test_mission_parameters_round_trip(mission):
    flat = {f'trajectory.{k}': v for k, v in mission_parameters(mission).items()}
    assert mission_from_parameters(flat) == mission


def test_bad_mission_parameters_name_the_parameter():
    with pytest.raises(ParameterError, match='trajectory.points'):
        mission_from_parameters({'trajectory.type': 'line', 'trajectory.points': [0, 0, 1]})
    with pytest.raises(ParameterError, match='trajectory.type'):
        mission_from_parameters({'trajectory.type': 'spiral'})


def test_session_from_parameters_uses_the_table():
    s = session_from_parameters({'accel_time_constant': 0.1, 'control_rate': 25.0,
                                 'trajectory.type': 'path', 'k': 2.0})
    assert s.differentiator.time_constant == 0.1 and s.loop.dt == 0.04
    assert s.mission == PathMission(0.3) and s.trajectory is None and s.loop.params.k == 2.0


@pytest.mark.parametrize('name', ['paper_scenario_1', 'head_on_fast'])
def test_the_launcher_writes_only_parameters_the_tables_declare(name):
    from loom_avoid_ros.core.scenario import load_scenario, resolve_scenario
    from loom_avoid_ros.launcher import node_parameters

    path = resolve_scenario(name)
    params = node_parameters(load_scenario(path), path)
    process_wide = {'use_sim_time', 'executor'}
    for node, table in (('avoidance', AVOIDANCE), ('perception_emulator', PERCEPTION_EMULATOR)):
        written = {k for k in params[node] if k != 'trajectory'}
        written |= {f'trajectory.{k}' for k in params[node].get('trajectory', {})}
        assert written - process_wide <= {s.name for s in table}, node
    # and the mission read back is the scenario's
    flat = {f'trajectory.{k}': v for k, v in params['avoidance']['trajectory'].items()}
    assert mission_from_parameters(flat) == load_scenario(path).trajectory
