"""Pure-core closed-loop simulation of a scenario: the reference the ROS loop must match.

One step n at t_n = n dt: the camera model observes the true states, the tracking controller
and the avoidance controller compute the command from what a robot would have (measurements and
its own odometry), and the robot and the obstacle advance by dt with the command held.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .controller import ControllerConfig
from .geometry import los_geometry
from .metrics import summarize, theorem_assumptions
from .obstacles import ObstacleState
from .perception import PerceptionModel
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
    w_cmd, engaged, saturated, mode.
    """

    scenario: Scenario
    columns: dict[str, np.ndarray]
    summary: dict[str, Any] = field(default_factory=dict)


def simulate(scenario: Scenario, *, avoidance: bool = True,
             controller: ControllerConfig | None = None, perception: Any = None) -> SimResult:
    """Run a scenario in closed loop with the pure core.

    Args:
        scenario: The scenario (its seed fixes every random stream).
        avoidance: False runs the tracking controller alone (the "no avoidance" baseline).
        controller: Override of the scenario's controller tuning.
        perception: Perception source with PerceptionModel's ``observe`` (e.g. a
            :class:`~.camera_estimation.CameraPerception`); default: the scenario's emulator.

    Returns:
        The per-step record and its summary (see :func:`~.metrics.summarize`).
    """
    dt, n = scenario.dt, scenario.steps
    camera = perception if perception is not None else PerceptionModel(scenario.perception,
                                                                       seed=scenario.seed)
    session = AvoidanceSession(params=scenario.params,
                               controller=controller or scenario.controller,
                               tracking=scenario.tracking, mission=scenario.trajectory, dt=dt)
    robot: UnicycleState = scenario.robot_start
    obstacle: ObstacleState = scenario.obstacle_start
    names = ('t', 'robot_x', 'robot_y', 'robot_yaw', 'robot_v', 'robot_w', 'obstacle_x',
             'obstacle_y', 'obstacle_heading', 'obstacle_speed', 'rho', 'rho_dot', 'target_x',
             'target_y', 'meas_valid', 'meas_los', 'meas_los_rate', 'meas_loom', 'u_tr', 'v_tr',
             'u_ca', 'v_cmd', 'w_cmd', 'engaged', 'saturated', 'mode')
    cols = {k: np.zeros(n) for k in names}
    for i in range(n):
        t = i * dt
        robot_xy, robot_vxy = robot.position_xy(), robot.velocity_xy()
        obstacle_xy = obstacle.position_xy()
        released = camera.observe(t, robot_xy, robot_vxy, robot.yaw, obstacle_xy,
                                  obstacle.velocity_xy())
        measurement = None
        for m in released:
            if bool(m.valid):
                measurement = m.scalar()
        # noise-free odometry at the step's instant (mission time 0 = the first step)
        session.add_odometry(OdometrySample(t, float(robot.x), float(robot.y),
                                            float(robot.yaw), float(robot.v)))
        cmd = session.step(t, measurement, enabled=avoidance)
        target = cmd.target
        truth = los_geometry(robot_xy, robot_vxy, obstacle_xy, obstacle.velocity_xy())
        row = (t, robot.x, robot.y, robot.yaw, robot.v, robot.w, obstacle.x, obstacle.y,
               obstacle.heading, obstacle.speed, truth.rho, truth.rho_dot, target[0], target[1],
               measurement is not None,
               *((measurement.los, measurement.los_rate, measurement.loom) if measurement
                 else (np.nan, np.nan, np.nan)),
               cmd.u_tr, cmd.v_tr, cmd.u_ca, cmd.v, cmd.omega, cmd.engaged, cmd.saturated,
               int(cmd.mode))
        for name, value in zip(names, row):
            cols[name][i] = value
        next_obstacle = scenario.obstacle.step(obstacle, t, dt, robot_xy)
        robot = robot_step(robot, cmd.v, cmd.omega, dt, scenario.limits)
        obstacle = next_obstacle
    for key in ('meas_valid', 'engaged', 'saturated'):
        cols[key] = cols[key].astype(bool)
    cols['mode'] = cols['mode'].astype(np.int8)
    error = np.hypot(cols['target_x'] - cols['robot_x'], cols['target_y'] - cols['robot_y'])
    summary = summarize(scenario.params, t=cols['t'], rho=cols['rho'], rho_dot=cols['rho_dot'],
                        u_ca=cols['u_ca'], engaged=cols['engaged'], saturated=cols['saturated'],
                        tracking_error=error, dt=dt)
    summary.update(theorem_assumptions(scenario.params, cols, dt))
    return SimResult(scenario, cols, summary)
