"""Pure-core closed-loop simulation of a scenario: the reference the ROS loop must match.

One step n at t_n = n dt: the camera model observes the true states, the tracking controller
and the avoidance controller compute the command from what a robot would have (measurements and
its own odometry), and the robot and the obstacle advance by dt with the command held.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .controller import (ControlInputs, ControllerConfig, ControllerState, controller_step,
                         initial_state)
from .errors import ParameterError
from .geometry import los_geometry
from .metrics import summarize, theorem_assumptions
from .obstacles import ObstacleState
from .perception import PerceptionModel
from .scenario import Scenario
from .tracking import tracking_command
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


class OdometryDifferentiator:
    """Robot acceleration from successive odometry speeds, as the avoidance node computes it.

    The law weighs a_r by up to gamma^2/(beta r) ~ 12.6 (rad/s) per (m/s^2), so a raw
    difference of noisy speeds is dangerous: samples closer than ``min_dt`` are skipped (two
    odometry messages 1 ms apart would otherwise give a spike) and ``time_constant`` adds a
    first-order low-pass. The defaults (no low-pass) are exact for the simulator's noise-free
    odometry; a robot's wheel odometry wants a time constant (config/jackal.yaml: 0.1 s).

    Args:
        time_constant: Low-pass time constant [s]; 0 is the raw difference.
        min_dt: Smallest time between the two speeds of a difference [s].
    """

    def __init__(self, time_constant: float = 0.0, min_dt: float = 0.005) -> None:
        for name, value in (('time_constant', time_constant), ('min_dt', min_dt)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ParameterError(name, f'must be finite and >= 0 s, got {value!r}')
        self.time_constant = time_constant
        self.min_dt = min_dt
        self._last: tuple[float, float] | None = None
        self.accel = 0.0

    def update(self, t: float, speed: float) -> float:
        """Acceleration [m/s^2] at ``t`` [s].

        0 for the first sample; unchanged for a sample less than ``min_dt`` after the last
        one used (a repeated or bunched odometry message).
        """
        if self._last is None:
            self._last = (t, speed)
        elif t - self._last[0] >= max(self.min_dt, 1e-12):
            dt = t - self._last[0]
            raw = (speed - self._last[1]) / dt
            if self.time_constant > 0.0:
                gain = 1.0 - math.exp(-dt / self.time_constant)
                self.accel += gain * (raw - self.accel)
            else:
                self.accel = raw
            self._last = (t, speed)
        return self.accel


class ControlLoop:
    """What the avoidance node does each control period, without ROS.

    Holds the controller memory and the previous speed command; the node and the simulators
    call :meth:`step` with the same inputs (the caller differentiates odometry speeds with an
    :class:`OdometryDifferentiator` as odometry arrives).
    """

    def __init__(self, scenario_or_parts: Scenario | None = None, *, params: Any = None,
                 controller: ControllerConfig | None = None, tracking: Any = None,
                 trajectory: Any = None, dt: float | None = None, v_prev: float = 0.0) -> None:
        if scenario_or_parts is not None:
            params = params or scenario_or_parts.params
            controller = controller or scenario_or_parts.controller
            tracking = tracking or scenario_or_parts.tracking
            trajectory = trajectory or scenario_or_parts.trajectory
            dt = dt or scenario_or_parts.dt
        self.params = params
        self.controller = controller
        self.tracking = tracking
        self.trajectory = trajectory
        self.dt = float(dt)
        self.state: ControllerState = initial_state()
        self.v_prev = float(v_prev)

    def step(self, t: float, *, measurement: tuple[float, float, float, float] | None,
             x: float, y: float, heading: float, speed: float, accel: float,
             odometry_stamp: float, target: np.ndarray | None = None, estop: bool = False,
             enabled: bool = True) -> dict[str, float]:
        """One control period at time ``t`` [s].

        Args:
            t: Current time [s].
            measurement: (stamp, loom, los, los_rate) of a measurement new since the last step.
            x: Robot x from odometry [m].
            y: Robot y [m].
            heading: Robot heading [rad].
            speed: Robot speed [m/s].
            accel: Robot acceleration [m/s^2] (from successive odometry speeds).
            odometry_stamp: Stamp of that odometry [s].
            target: Virtual target [m]; default: the trajectory at ``t``.
            estop: Emergency stop asserted.
            enabled: Avoidance enabled.

        Returns:
            v, omega, u_ca, u_tr, v_tr, engaged, saturated, mode (floats/ints).
        """
        if target is None:
            target = self.trajectory.position(t)
        u_tr, v_tr = tracking_command(self.tracking, self.params, x=x, y=y, heading=heading,
                                      target=target, v_prev=self.v_prev, dt=self.dt)
        new = measurement is not None
        stamp, loom, los, los_rate = measurement if new else (0.0, 0.0, 0.0, 0.0)
        self.state, out = controller_step(self.controller, self.params, self.state, ControlInputs(
            t=t, new_measurement=new, stamp=stamp, loom=loom, los=los, los_rate=los_rate,
            heading=heading, speed=speed, accel=accel, odometry_age=t - odometry_stamp,
            u_tr=u_tr, v_tr=v_tr, v_prev=self.v_prev, dt=self.dt, estop=estop,
            enabled=enabled))
        self.v_prev = float(out.v)
        return {'v': float(out.v), 'omega': float(out.omega), 'u_ca': float(out.u_ca),
                'u_tr': float(out.u_tr), 'v_tr': float(v_tr), 'engaged': bool(out.engaged),
                'saturated': bool(out.saturated), 'mode': int(out.mode)}


def simulate(scenario: Scenario, *, avoidance: bool = True,
             controller: ControllerConfig | None = None) -> SimResult:
    """Run a scenario in closed loop with the pure core.

    Args:
        scenario: The scenario (its seed fixes every random stream).
        avoidance: False runs the tracking controller alone (the "no avoidance" baseline).
        controller: Override of the scenario's controller tuning.

    Returns:
        The per-step record and its summary (see :func:`~.metrics.summarize`).
    """
    dt, n = scenario.dt, scenario.steps
    camera = PerceptionModel(scenario.perception, seed=scenario.seed)
    loop = ControlLoop(scenario, controller=controller, v_prev=float(scenario.robot_start.v))
    odometry = OdometryDifferentiator()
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
                measurement = (m.stamp, float(m.loom), float(m.los), float(m.los_rate))
        target = scenario.trajectory.position(t)
        accel = odometry.update(t, float(robot.v))
        cmd = loop.step(t, measurement=measurement, x=float(robot.x), y=float(robot.y),
                        heading=float(robot.yaw), speed=float(robot.v), accel=accel,
                        odometry_stamp=t, target=target, enabled=avoidance)
        truth = los_geometry(robot_xy, robot_vxy, obstacle_xy, obstacle.velocity_xy())
        row = (t, robot.x, robot.y, robot.yaw, robot.v, robot.w, obstacle.x, obstacle.y,
               obstacle.heading, obstacle.speed, truth.rho, truth.rho_dot, target[0], target[1],
               measurement is not None,
               *((measurement[2], measurement[3], measurement[1]) if measurement else
                 (np.nan, np.nan, np.nan)),
               cmd['u_tr'], cmd['v_tr'], cmd['u_ca'], cmd['v'], cmd['omega'], cmd['engaged'],
               cmd['saturated'], cmd['mode'])
        for name, value in zip(names, row):
            cols[name][i] = value
        next_obstacle = scenario.obstacle.step(obstacle, t, dt, robot_xy)
        robot = robot_step(robot, cmd['v'], cmd['omega'], dt, scenario.limits)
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
