"""Pure-core closed-loop simulation of a scenario: the reference the ROS loop must match.

One step n at t_n = n dt: the camera model observes the true states, the tracking controller
and the avoidance controller compute the command from what a robot would have (measurements and
its own odometry), and the robot and the obstacles advance by dt with the command held.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .controller import ControllerConfig
from .geometry import los_geometry
from .errors import ParameterError
from .metrics import (multi_obstacle_assumptions, obstacle_summaries, summarize,
                      theorem_assumptions)
from .multi_threat import SelectionConfig
from .obstacles import ObstacleState
from .perception import MultiPerception
from .scenario import Scenario
from .session import AvoidanceSession, ControlLoop, OdometryDifferentiator, OdometrySample
from .unicycle import UnicycleState, robot_step

__all__ = ['SimResult', 'simulate', 'OdometryDifferentiator', 'ControlLoop']


@dataclass
class SimResult:
    """Per-step record of a run (arrays of length ``steps``) and its summary.

    ``columns`` maps names to arrays: t, robot_x, robot_y, robot_yaw, robot_v, robot_w,
    obstacle_x, obstacle_y, obstacle_heading, obstacle_speed, rho, rho_dot, target_x,
    target_y, meas_valid, meas_los, meas_los_rate, meas_loom, u_tr, v_tr, u_ca, v_cmd,
    w_cmd, engaged, saturated, mode. The ``obstacle_*``, ``rho*`` and ``meas_*`` columns are
    the first obstacle's. With several obstacles there are also arrays of shape
    (steps, N), obstacle axis last, in :attr:`obstacle_names` order: obstacles_x,
    obstacles_y, obstacles_heading, obstacles_speed, obstacles_rho, obstacles_rho_dot,
    obstacles_meas_valid; and acting_on (the index of the obstacle the controller acted on,
    -1 before any measurement).
    """

    scenario: Scenario
    columns: dict[str, np.ndarray]
    summary: dict[str, Any] = field(default_factory=dict)
    obstacle_names: tuple[str, ...] = ('obstacle',)


_NAMES = ('t', 'robot_x', 'robot_y', 'robot_yaw', 'robot_v', 'robot_w', 'obstacle_x',
          'obstacle_y', 'obstacle_heading', 'obstacle_speed', 'rho', 'rho_dot', 'target_x',
          'target_y', 'meas_valid', 'meas_los', 'meas_los_rate', 'meas_loom', 'u_tr', 'v_tr',
          'u_ca', 'v_cmd', 'w_cmd', 'engaged', 'saturated', 'mode')
_MULTI = ('obstacles_x', 'obstacles_y', 'obstacles_heading', 'obstacles_speed', 'obstacles_rho',
          'obstacles_rho_dot', 'obstacles_meas_valid')


def simulate(scenario: Scenario, *, avoidance: bool = True,
             controller: ControllerConfig | None = None, perception: Any = None,
             selection: SelectionConfig | None = None) -> SimResult:
    """Run a scenario in closed loop with the pure core.

    Every obstacle of the scenario moves; the camera model gives one measurement per
    obstacle per frame (:class:`~.perception.MultiPerception`; the first obstacle's noise
    streams are a single-obstacle run's) and the session applies the multi-obstacle rule
    (:mod:`.multi_threat`); with one obstacle that is exactly the single-obstacle run.

    Args:
        scenario: The scenario (its seed fixes every random stream).
        avoidance: False runs the tracking controller alone (the "no avoidance" baseline).
        controller: Override of the scenario's controller tuning.
        perception: Perception source with PerceptionModel's ``observe`` (e.g. a
            :class:`~.camera_estimation.CameraPerception`), one obstacle only; or one with
            MultiPerception's and ``sees_several`` (a
            :class:`~.camera_tracks.MultiCameraPerception`: its ids are track ids, so the
            ``meas_*`` columns hold the first track's and ``obstacles_meas_valid`` is
            False); default: the scenario's emulator.
        selection: Override of the scenario's multi-obstacle rule.

    Returns:
        The per-step record and its summary (see :func:`~.metrics.summarize`; with several
        obstacles the safety metrics are over all of them, plus ``per_obstacle``).

    Raises:
        ParameterError: A custom ``perception`` with several obstacles.
    """
    dt, n = scenario.dt, scenario.steps
    obstacles = scenario.obstacles
    names = scenario.obstacle_names
    k = len(obstacles)
    several = bool(getattr(perception, 'sees_several', False))
    if perception is not None and k > 1 and not several:
        raise ParameterError('perception', f'a custom perception source sees one obstacle; '
                                           f'the scenario has {k}')
    camera = MultiPerception(scenario.perception, names, seed=scenario.seed) \
        if perception is None else (perception if several else None)
    session = AvoidanceSession(params=scenario.params,
                               controller=controller or scenario.controller,
                               tracking=scenario.tracking, mission=scenario.trajectory, dt=dt,
                               selection=selection or scenario.selection)
    robot: UnicycleState = scenario.robot_start
    states: list[ObstacleState] = [o.start for o in obstacles]
    cols = {c: np.zeros(n) for c in _NAMES}
    multi = {c: np.zeros((n, k)) for c in _MULTI} if k > 1 else {}
    acting = np.full(n, -1, dtype=np.int64)
    for i in range(n):
        t = i * dt
        robot_xy, robot_vxy = robot.position_xy(), robot.velocity_xy()
        poses = [(o.position_xy(), o.velocity_xy()) for o in states]
        if camera is not None:
            released = camera.observe(t, robot_xy, robot_vxy, robot.yaw, poses)
        else:
            released = perception.observe(t, robot_xy, robot_vxy, robot.yaw, *poses[0])
        valid = [m.scalar() for m in released if bool(m.valid)]
        measurement = None  # the first obstacle's newest (the record's meas_* columns)
        for m in valid:
            first_track = several and measurement is None
            if m.obstacle_id == names[0] or camera is None or first_track:
                measurement = m
        # noise-free odometry at the step's instant (mission time 0 = the first step)
        session.add_odometry(OdometrySample(t, float(robot.x), float(robot.y),
                                            float(robot.yaw), float(robot.v)))
        if camera is None:
            cmd = session.step(t, measurement, enabled=avoidance)
        else:
            cmd = session.step(t, measurements=valid, enabled=avoidance)
        target = cmd.target
        truths = [los_geometry(robot_xy, robot_vxy, xy, vxy) for xy, vxy in poses]
        first, truth = states[0], truths[0]
        row = (t, robot.x, robot.y, robot.yaw, robot.v, robot.w, first.x, first.y,
               first.heading, first.speed, truth.rho, truth.rho_dot, target[0], target[1],
               measurement is not None,
               *((measurement.los, measurement.los_rate, measurement.loom) if measurement
                 else (np.nan, np.nan, np.nan)),
               cmd.u_tr, cmd.v_tr, cmd.u_ca, cmd.v, cmd.omega, cmd.engaged, cmd.saturated,
               int(cmd.mode))
        for name, value in zip(_NAMES, row):
            cols[name][i] = value
        if multi:
            seen = {m.obstacle_id for m in valid}
            for j, (o, g) in enumerate(zip(states, truths)):
                for name, value in zip(_MULTI, (o.x, o.y, o.heading, o.speed, g.rho, g.rho_dot,
                                                names[j] in seen)):
                    multi[name][i, j] = value
            current = session.loop.acting_on
            acting[i] = names.index(current) if current in names else -1
        states = [o.model.step(s, t, dt, robot_xy) for o, s in zip(obstacles, states)]
        robot = robot_step(robot, cmd.v, cmd.omega, dt, scenario.limits)
    for key in ('meas_valid', 'engaged', 'saturated'):
        cols[key] = cols[key].astype(bool)
    cols['mode'] = cols['mode'].astype(np.int8)
    error = np.hypot(cols['target_x'] - cols['robot_x'], cols['target_y'] - cols['robot_y'])
    rho, rho_dot = cols['rho'], cols['rho_dot']
    if multi:
        multi['obstacles_meas_valid'] = multi['obstacles_meas_valid'].astype(bool)
        cols.update(multi)
        cols['acting_on'] = acting
        rho, rho_dot = multi['obstacles_rho'], multi['obstacles_rho_dot']
    summary = summarize(scenario.params, t=cols['t'], rho=rho, rho_dot=rho_dot,
                        u_ca=cols['u_ca'], engaged=cols['engaged'], saturated=cols['saturated'],
                        tracking_error=error, dt=dt)
    if multi:
        summary['per_obstacle'] = obstacle_summaries(scenario.params, names, rho, rho_dot)
        summary['switches'] = session.loop.switches
        summary['engaged_switches'] = session.loop.engaged_switches
    summary.update(theorem_assumptions(scenario.params, cols, dt))
    if multi:
        summary.update(multi_obstacle_assumptions(scenario.params, cols, dt, names))
    return SimResult(scenario, cols, summary, names)
