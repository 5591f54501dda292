"""One avoidance session: what the node, the scalar simulator and the offline evaluate share.

:class:`AvoidanceSession` owns everything between "an odometry sample / a measurement arrived"
and "this is the command": the mission and its origin (mission time 0 is the first odometry
stamp), the acceleration differentiated from odometry speeds (honouring
``accel_time_constant``), the heading history that turns body-frame bearings into world-frame
LOS angles, the start-up speed slew (the first speed command starts from the robot's speed),
the controller memory and the non-finite guard. The avoidance node only converts messages and
runs timers; ``simulate`` and ``bag evaluate`` drive the same object, so the three cannot drift.

Several obstacles: :meth:`AvoidanceSession.step` takes ``measurements=`` (a list of world-frame
measurements, each with its ``obstacle_id``, possibly empty) instead of ``measurement=``; the
selection rule of :mod:`.multi_threat` (``selection=``) chooses the obstacle the one controller
acts on (``session.loop.acting_on``). One obstacle id gives exactly the commands of
``measurement=``.

Built from :mod:`.control_loop`: :class:`ControlLoop` (one control period of tracking +
controller, no session state beyond the controller memory), :class:`OdometryDifferentiator`,
:class:`HeadingHistory` and :class:`Command` (re-exported here).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from .angles import wrap_angle
from .control_loop import (DISARMED_WAITING, STOP_MODES, WAITING, Command, ControlLoop,
                           HeadingHistory, Hold, OdometryDifferentiator)
from .controller import ControllerConfig, Mode
from .errors import ParameterError
from .pairing import Rejection
from .perception import Measurement
from .frames import FramePairing, check_frame_pairing
from .multi_threat import SelectionConfig
from .tracking import PolynomialTrajectory, Trajectory, WaypointTrajectory

__all__ = ['Command', 'ControlLoop', 'OdometrySample', 'OdometryDifferentiator',
           'HeadingHistory', 'PathMission', 'AvoidanceSession', 'Hold', 'WAITING',
           'DISARMED_WAITING',
           'STOP_MODES', 'mission_end']


@dataclass(frozen=True)
class PathMission:
    """A mission that arrives as a path on a topic (nav_msgs/Path); none until one arrives.

    Attributes:
        speed: Target speed along the path [m/s].
    """

    speed: float = 0.3


def mission_end(trajectory: Trajectory) -> float | None:
    """Mission time [s] at which the target reaches the end of ``trajectory``; None: no end."""
    if isinstance(trajectory, WaypointTrajectory):
        length = sum(math.dist(a, b) for a, b in zip(trajectory.points, trajectory.points[1:]))
        return trajectory.start_time + length / trajectory.speed
    if isinstance(trajectory, PolynomialTrajectory):
        return float(trajectory.t_end)
    return None


@dataclass(frozen=True)
class OdometrySample:
    """The robot's own odometry, converted at the edge (SI units).

    Attributes:
        stamp: Time of the pose [s].
        x: Position x [m], world (odometry) frame.
        y: Position y [m].
        yaw: Heading [rad].
        speed: Forward speed [m/s].
    """

    stamp: float
    x: float
    y: float
    yaw: float
    speed: float


class AvoidanceSession:
    """The avoidance node's state and rules, without ROS.

    Feed odometry with :meth:`add_odometry`, relate measurements to the world frame with
    :meth:`resolve`, and call :meth:`step` every control period (timer) or per instant
    (lockstep). A new path replaces a :class:`PathMission` with :meth:`set_path`.

    On top of the controller the session holds the robot still (:class:`Hold`) while it is not
    armed, once the mission is complete (``stop_at_goal``) and, with ``perception_required``,
    while there is no perception at all. The mission clock (mission time, which moves the
    virtual target) is frozen during every stop and hold (``freeze_mission_clock``): after a
    stop the target is where it was when the robot stopped, not further along the path. A run
    without stops is unchanged by the freeze.

    Args:
        params: Law parameters (:class:`~.params.AvoidanceParams`).
        controller: Controller-layer tuning.
        tracking: Tracking gains.
        mission: A trajectory, a :class:`PathMission` (waits for :meth:`set_path`) or None
            (hold position: zero command).
        dt: Control period [s].
        accel_time_constant: Low-pass of the differentiated acceleration [s] (0: raw).
        accel_min_dt: Odometry samples closer than this are not differentiated [s].
        max_future_stamp: Inputs stamped more than this ahead of ``now`` are refused by
            :meth:`check_odometry` and :meth:`check_measurement` [s].
        armed: Start armed (motion allowed); see :attr:`armed`.
        perception_required: No perception for the controller's ``perception_timeout`` stops
            the robot, engaged or not (a continuous perception stream, e.g. trackers).
        stop_at_goal: Stop for good (until a new mission) once the target is at the end of the
            mission and the robot within ``goal_tolerance`` of it.
        goal_tolerance: [m] see ``stop_at_goal``.
        freeze_mission_clock: Mission time stands still while the robot is stopped.
        tracker_child_frame: The robot tracker's child frame when perception is in the
            trackers' world frame (refuses name-accident pairings, see
            :func:`~.frames.check_frame_pairing`); '' unknown.
        shared_frame: The trackers' world frame and the odometry frame are declared one frame.
        selection: Several obstacles: the rule choosing the one the controller acts on
            (:mod:`.multi_threat`; default :class:`~.multi_threat.SelectionConfig`).

    Several obstacles: each measurement carries its ``obstacle_id`` ('' for a stream without
    ids); :meth:`check_measurement` keeps stamps in order per obstacle, and :meth:`step` takes
    a step's measurements as ``measurements`` (the list may hold several obstacles, or none).
    With one obstacle id the commands are exactly those of ``measurement=``.
    """

    def __init__(self, *, params: Any, controller: ControllerConfig, tracking: Any,
                 mission: Trajectory | PathMission | None, dt: float,
                 accel_time_constant: float = 0.0, accel_min_dt: float = 0.005,
                 max_future_stamp: float = math.inf, armed: bool = True,
                 perception_required: bool = False, stop_at_goal: bool = False,
                 goal_tolerance: float = 0.3, freeze_mission_clock: bool = True,
                 tracker_child_frame: str = '', shared_frame: bool = False,
                 selection: SelectionConfig | None = None) -> None:
        if not (math.isfinite(goal_tolerance) and goal_tolerance > 0.0):
            raise ParameterError('goal_tolerance', f'must be > 0 m, got {goal_tolerance!r}')
        self.mission = mission
        self.max_future_stamp = max_future_stamp
        self.last_measurement_stamp = -math.inf  # newest accepted stamp of any obstacle
        self._obstacle_stamps: dict[str, float] = {}  # newest accepted stamp per obstacle id
        trajectory = None if isinstance(mission, PathMission) else mission
        self.loop = ControlLoop(params=params, controller=controller, tracking=tracking,
                                trajectory=trajectory, dt=dt, selection=selection)
        self.differentiator = OdometryDifferentiator(accel_time_constant, accel_min_dt)
        self.headings = HeadingHistory()
        self.odometry: OdometrySample | None = None
        self.origin: float | None = None
        self.frames: tuple[str, str] = ('', '')
        self.started = False
        self.armed = bool(armed)
        self.perception_required = bool(perception_required)
        self.stop_at_goal = bool(stop_at_goal)
        self.goal_tolerance = float(goal_tolerance)
        self.freeze_mission_clock = bool(freeze_mission_clock)
        self.tracker_child_frame = tracker_child_frame
        self.shared_frame = bool(shared_frame)
        self.complete = False
        self.paused = 0.0  # mission time not run because of stops [s]
        self._last_step: tuple[float, bool] | None = None  # (now, stopped) of the last step
        self._pairings: dict[tuple[str, str, str], FramePairing] = {}
        self.notices: list[str] = []  # one-off remarks for the node's log (frames, paths)
        self._pending_path: tuple[tuple[tuple[float, float], ...], str] | None = None

    @property
    def trajectory(self) -> Trajectory | None:
        """The mission being followed, None while there is none (or no path yet)."""
        return self.loop.trajectory

    @property
    def accel(self) -> float:
        """The newest acceleration estimate [m/s^2]."""
        return self.differentiator.accel

    def _future(self, stamp: float, now: float | None) -> bool:
        """A stamp too far ahead of the clock would never turn stale (None: not checked)."""
        return now is not None and now > 0.0 and stamp > now + self.max_future_stamp

    def check_odometry(self, sample: OdometrySample, now: float | None) -> Rejection | None:
        """Why an odometry sample must not be used, or None.

        Args:
            sample: The sample.
            now: The clock [s]; None skips the future-stamp check (lockstep: time comes from
                the stamps), as does 0 (a sim clock that has not started).
        """
        last = self.odometry
        if last is not None and sample.stamp < last.stamp:
            return Rejection('odometry_stamp_backwards',
                             f'{sample.stamp:.9f} after {last.stamp:.9f}')
        if self._future(sample.stamp, now):
            return Rejection('odometry_stamp_in_future', f'{sample.stamp:.9f} s is more than '
                             f'{self.max_future_stamp:g} s ahead of the node clock')
        return None

    def check_measurement(self, m: Measurement, now: float | None) -> Rejection | None:
        """Why a received measurement must not be used, or None (then it is the newest).

        Refused: non-finite values, a positive loom (loom <= 0 by definition, eq. ``loom``),
        a stamp older than the last accepted one of the same obstacle (``obstacle_id``), a
        stamp too far in the future (``now`` as in :meth:`check_odometry`).
        """
        los, rate, loom = float(m.los), float(m.los_rate), float(m.loom)
        if not (math.isfinite(los) and math.isfinite(rate) and math.isfinite(loom)):
            return Rejection('perception_non_finite', f'({los}, {rate}, {loom})')
        if loom > 0.0:
            return Rejection('perception_positive_loom', f'loom {loom} > 0 (loom <= 0 by '
                                                         'definition)')
        last = self._obstacle_stamps.get(m.obstacle_id, -math.inf)
        if m.stamp < last:
            return Rejection('perception_stamp_backwards',
                             f'{m.stamp:.9f} after {last:.9f}')
        if self._future(m.stamp, now):
            return Rejection('perception_stamp_in_future', f'{m.stamp:.9f} s is more than '
                             f'{self.max_future_stamp:g} s ahead of the node clock')
        self._obstacle_stamps[m.obstacle_id] = m.stamp
        self.last_measurement_stamp = max(self.last_measurement_stamp, m.stamp)
        return None

    def add_odometry(self, sample: OdometrySample,
                     frames: tuple[str, str] | None = None) -> float:
        """Take an odometry sample (stamps non-decreasing); return the acceleration [m/s^2].

        Args:
            sample: The robot's pose and speed.
            frames: (world frame, body frame) of the odometry message.
        """
        accel = self.differentiator.update(sample.stamp, sample.speed)
        self.odometry = sample
        self.headings.add(sample.stamp, sample.yaw)
        if frames is not None:
            self.frames = frames
        if self.origin is None:
            self.origin = sample.stamp  # mission time 0
        if self._pending_path is not None:
            points, frame_id = self._pending_path
            self._pending_path = None
            rejection = self.set_path(points, sample.stamp, frame_id)
            if rejection is not None:
                self.notices.append(f'mission path rejected ({rejection.reason}): '
                                    f'{rejection.detail}')
        return accel

    def mission_time(self, now: float) -> float:
        """Mission time at ``now`` [s]: time since the first odometry stamp, less stopped time.

        The time of a stop counts from the step that stopped to the next step.
        """
        t = now - (self.origin or 0.0)
        if self.paused:  # no stop yet: exactly the time since the first odometry stamp
            t -= self.paused
        return t

    def set_path(self, points: tuple[tuple[float, float], ...], now: float,
                 frame_id: str | None = None) -> Rejection | None:
        """A new path [m] replaces the mission; its target starts at ``now`` [s].

        Args:
            points: The path's points [m], in the odometry frame.
            now: Current time [s].
            frame_id: The path's frame; None: not checked. A path must be in the odometry's
                frame (there is no tf2 here: a map-frame path is not silently taken as odom).
                Before any odometry the path waits for the first one; if its frame is wrong
                then, the rejection goes to :attr:`notices`.

        Returns:
            None when taken (or waiting for odometry), else why not (the mission is unchanged).

        Raises:
            ParameterError: Fewer than two points, or not finite.
        """
        if frame_id is not None:
            world = self.frames[0]
            if self.odometry is None:  # checked (and taken) with the first odometry
                self._pending_path = (tuple(points), frame_id)
                return None
            if frame_id != world:
                return Rejection('path_frame', f'path in frame {frame_id!r}, odometry in '
                                 f'{world!r}: a path must be in the odometry frame (no tf2 here: '
                                 'transform it first)')
        speed = self.mission.speed if isinstance(self.mission, PathMission) else (
            getattr(self.loop.trajectory, 'speed', PathMission().speed))
        start = 0.0 if self.origin is None else max(self.mission_time(now), 0.0)
        self.loop.trajectory = WaypointTrajectory(tuple(points), speed, start)
        self.complete = False
        return None

    def _pairing(self, frame: str) -> FramePairing | None:
        """The frame pairing of a perception frame with the odometry (cached); None: unknown."""
        world, body = self.frames
        key = (frame, world, body)
        if key not in self._pairings:
            if not (frame and world and body):
                return None
            pairing = check_frame_pairing(frame, world, body,
                                          tracker_child_frame=self.tracker_child_frame or None,
                                          shared_frame=self.shared_frame)
            self._pairings[key] = pairing
            if pairing.accepted and pairing.reason:
                self.notices.append(pairing.reason)
        return self._pairings[key]

    def resolve(self, measurement: Measurement) -> Measurement | Rejection:
        """The measurement with a world-frame LOS angle, or why it cannot be used.

        A world-frame LOS angle (``frame_id`` the odometry's frame) passes unless
        :func:`~.frames.check_frame_pairing` finds the match a name accident; a bearing in the
        odometry's child frame is turned with the heading at the measurement's stamp
        (interpolated), so the robot's own turn during the transport delay is not mistaken for
        the obstacle's motion.
        """
        if self.odometry is None:
            return Rejection('perception_before_odometry',
                             'the LOS angle cannot be related to the heading yet')
        world, body = self.frames
        frame = measurement.frame_id
        pairing = self._pairing(frame)
        if pairing is not None and pairing.kind == 'name_accident':
            return Rejection('perception_frame_name_accident', pairing.reason)
        if frame == world:
            return measurement
        if frame == body and body:
            los = float(wrap_angle(float(measurement.los) + self.headings.at(measurement.stamp)))
            return replace(measurement, los=los, frame_id=world)
        return Rejection('perception_frame', f'frame {frame!r} is neither the odometry frame '
                                             f'{world!r} nor {body!r}')

    def perception_lost(self, now: float) -> bool:
        """``perception_required`` and no perception for ``perception_timeout`` at ``now`` [s]."""
        return (self.perception_required and now - self.last_measurement_stamp
                > self.loop.controller.perception_timeout)

    def _hold(self, now: float, odom: OdometrySample, target: tuple[float, float],
              end: float | None) -> Hold:
        if self.stop_at_goal and not self.complete and end is not None \
                and self.mission_time(now) >= end \
                and math.hypot(target[0] - odom.x, target[1] - odom.y) <= self.goal_tolerance:
            self.complete = True
        if self.complete:
            return Hold.MISSION_COMPLETE
        if not self.armed:
            return Hold.DISARMED
        if self.perception_lost(now):
            return Hold.NO_PERCEPTION
        return Hold.NONE

    def step(self, now: float, measurement: Measurement | None = None, *,
             odometry: OdometrySample | None = None, accel: float | None = None,
             estop: bool = False, enabled: bool = True,
             measurements: Sequence[Measurement] | None = None) -> Command:
        """One control period at ``now`` [s].

        Args:
            now: Current time [s].
            measurement: A world-frame measurement new since the last step (see
                :meth:`resolve`), or None.
            measurements: Instead of ``measurement``: every world-frame measurement new since
                the last step, of any obstacles (see :meth:`.ControlLoop.select`).
            odometry: The odometry to use (default: the newest).
            accel: Its acceleration [m/s^2] (default: the newest estimate).
            estop: Emergency stop asserted.
            enabled: Avoidance enabled.

        Returns:
            :data:`WAITING` without odometry or mission (:data:`DISARMED_WAITING` when
            disarmed); a zero command with ``hold`` set while
            holding (the controller still takes the measurement, as under an e-stop); otherwise
            the controller's command, zeros with ``suppressed`` if it was not finite (belt and
            braces: never NaN out).
        """
        odom = self.odometry if odometry is None else odometry
        trajectory = self.loop.trajectory
        if odom is None or trajectory is None:
            return WAITING if self.armed else DISARMED_WAITING
        if not self.started:
            self.started = True
            self.loop.v_prev = odom.speed  # slew the speed command from where the robot is
        if self._last_step is not None and self._last_step[1] and self.freeze_mission_clock:
            self.paused += max(now - self._last_step[0], 0.0)
        mission_t = self.mission_time(now)
        target = trajectory.position(mission_t)
        end = mission_end(trajectory) if self.stop_at_goal else None
        xy = (float(target[0]), float(target[1]))
        hold = self._hold(now, odom, xy, end)
        cmd = self.loop.step(now, measurement=measurement, x=odom.x, y=odom.y,
                             heading=odom.yaw, speed=odom.speed,
                             accel=self.accel if accel is None else accel,
                             odometry_stamp=odom.stamp, target=target,
                             estop=estop or hold is not Hold.NONE, enabled=enabled,
                             measurements=measurements)
        if hold is not Hold.NONE and not estop:
            mode = Mode.STOP_STALE_PERCEPTION if hold is Hold.NO_PERCEPTION else Mode.WAITING
            cmd = replace(cmd, mode=mode, hold=hold)
        if not (math.isfinite(cmd.v) and math.isfinite(cmd.omega)):
            cmd = replace(cmd, v=0.0, omega=0.0, suppressed=True)
        self._last_step = (now, cmd.stopped)
        return cmd
