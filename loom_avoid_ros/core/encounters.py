"""Parametric encounter families: one robot on a straight mission, one obstacle.

The robot follows a straight line along +x from the origin at ``mission_speed``; the obstacle
is placed so that, moving as its family says, it reaches the robot's nominal position at the
conflict time ``t_conflict`` (offset sideways by ``miss`` [m]). Each encounter is an ordinary
scenario mapping, so it can be simulated, written out as YAML and replayed by the demo.

Approach angle theta [rad]: the direction, relative to the robot's path, *from which* the
obstacle comes: pi is head-on, pi/2 from the left, 0 from behind.

Two families are harmless by construction: a constant-velocity obstacle whose straight
relative path (robot on its mission, no avoidance) passes ``miss`` from the robot. With
closest approach d = |miss| and relative speed w the uncontrolled encounter stays out of the
anti-target set T = {rho <= r} U {loom <= -1/tau_safe} when d > r and w / (2 d) < 1/tau_safe
(the largest loom along a straight passage, at rho = sqrt(2) d) -- so any T entry is caused by
the avoidance. ``near-miss``: any approach angle, aimed ``miss`` off; ``passing``: a parallel
lane ``miss`` to the side, the same way as the robot (theta = 0) or the opposite way (pi).
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ['FAMILIES', 'HARMLESS_FAMILIES', 'aim_offset', 'encounter_mapping']

FAMILIES = ('head-on', 'crossing', 'overtaking', 'zig-zag', 'pursuit', 'random', 'near-miss',
            'passing')
"""Encounter families (new ones go at the end: campaign seeds derive from the index)."""

HARMLESS_FAMILIES = ('near-miss', 'passing')
"""Families in which no avoidance at all stays outside T (see the module docstring)."""


def aim_offset(family: str, *, speed: float, angle: float, miss: float,
               mission_speed: float) -> tuple[float, float]:
    """Where the obstacle is at the conflict time, relative to the robot's nominal position [m].

    Most families aim ``miss`` to the right of the obstacle's course; the harmless ones offset
    it perpendicular to the relative velocity (obstacle minus mission), so ``miss`` is the
    closest approach of the uncontrolled encounter (along the obstacle's course when the
    relative velocity vanishes).

    Args:
        family: One of :data:`FAMILIES`.
        speed: Obstacle speed [m/s].
        angle: Approach angle theta [rad].
        miss: Offset [m] (signed).
        mission_speed: Speed of the robot's mission along +x [m/s].
    """
    ux, uy = -math.cos(angle), math.sin(angle)   # toward where the obstacle comes from
    if family in HARMLESS_FAMILIES:
        wx, wy = -speed * ux - mission_speed, -speed * uy   # relative velocity
        norm = math.hypot(wx, wy)
        if norm > 1e-9:
            return (-miss * wy / norm, miss * wx / norm)
    return (-miss * uy, miss * ux)


def encounter_mapping(family: str, *, speed: float, angle: float = math.pi, miss: float = 0.0,
                      seed: int = 0, duration: float = 24.0, t_conflict: float = 8.0,
                      mission_speed: float = 0.4, control_rate: float = 50.0,
                      perception: dict[str, float] | None = None,
                      params: dict[str, float] | None = None,
                      controller: dict[str, Any] | None = None,
                      turn_rate: float = 0.5, tracking: dict[str, float] | None = None,
                      robot_limits: dict[str, float] | None = None) -> dict[str, Any]:
    """A scenario mapping for one encounter of a family.

    Args:
        family: One of :data:`FAMILIES`.
        speed: Obstacle speed [m/s].
        angle: Approach angle theta [rad] (ignored by head-on: pi; overtaking: 0; passing:
            0 if |angle| < pi/2, else pi).
        miss: Lateral offset of the obstacle's aim from the robot's nominal position [m]
            (near-miss and passing: the closest approach without avoidance, see
            :func:`aim_offset`).
        seed: Seed of the run (and of the random family's draws).
        duration: Simulated time [s].
        t_conflict: Time the obstacle would reach the robot's nominal position [s].
        mission_speed: Speed of the virtual target along the path [m/s].
        control_rate: Control rate [Hz].
        perception: Camera realism overrides.
        params: Law parameter overrides.
        controller: Controller overrides.
        turn_rate: Turn-rate bound of zig-zag, pursuit and random obstacles [rad/s].
        tracking: Tracking-gain overrides (``k_heading``, ``k_speed``).
        robot_limits: Robot limit overrides (``v_max`` [m/s], ``w_max`` [rad/s], ``a_max``
            [m/s^2], ``alpha_max`` [rad/s^2]); default: the Jackal's.

    Returns:
        A mapping accepted by :func:`~.scenario.scenario_from_mapping`.
    """
    if family not in FAMILIES:
        raise ValueError(f'unknown family {family!r} (known: {", ".join(FAMILIES)})')
    if family == 'head-on':
        angle = math.pi
    elif family == 'overtaking':
        angle = 0.0
    elif family == 'passing':  # a parallel lane: the robot's way or the opposite way
        angle = 0.0 if abs(angle) < math.pi / 2 else math.pi
    meet_x = mission_speed * t_conflict
    # (ux, uy): unit vector from the meeting point toward where the obstacle comes from, in the
    # world frame of a robot heading +x: theta = pi is ahead (+x), pi/2 the left (+y), 0 behind.
    ux, uy = -math.cos(angle), math.sin(angle)
    # The aim point: `miss` to the right of the obstacle's course (head-on: +y), or off the
    # relative path for the harmless families (aim_offset).
    off_x, off_y = aim_offset(family, speed=speed, angle=angle, miss=miss,
                              mission_speed=mission_speed)
    aim_x, aim_y = meet_x + off_x, off_y
    run = speed * t_conflict
    start_x, start_y = aim_x + run * ux, aim_y + run * uy
    heading = math.atan2(-uy, -ux)
    obstacle: dict[str, Any]
    if family in ('head-on', 'crossing', 'overtaking') + HARMLESS_FAMILIES:
        obstacle = {'model': 'constant_velocity', 'speed': speed}
    elif family == 'zig-zag':
        obstacle = {'model': 'zigzag', 'speed': speed, 'base_heading': heading,
                    'amplitude': 0.5, 'half_period': 3.0, 'turn_rate': turn_rate}
    elif family == 'pursuit':
        obstacle = {'model': 'pursuit', 'speed': speed, 'turn_rate': turn_rate}
    else:
        obstacle = {'model': 'random', 'speed_min': 0.5 * speed, 'speed_max': speed,
                    'turn_rate': turn_rate, 'accel': 0.5, 'segment': 2.0, 'seed': seed}
    obstacle['start'] = {'x': start_x, 'y': start_y, 'heading': heading,
                         'speed': speed if family != 'random' else 0.5 * speed}
    path_end = mission_speed * duration + 5.0
    mapping: dict[str, Any] = {
        'name': f'{family}_v{speed:.2f}_a{math.degrees(angle):.0f}_m{miss:+.2f}_s{seed}',
        'description': f'{family} encounter: obstacle at {speed:.2f} m/s from '
                       f'{math.degrees(angle):.0f} deg, aimed {miss:+.2f} m off the robot.',
        'duration': duration, 'control_rate': control_rate, 'seed': seed,
        'robot': {'start': {'x': 0.0, 'y': 0.0, 'yaw': 0.0, 'speed': mission_speed}},
        'trajectory': {'type': 'line', 'start': [0.0, 0.0], 'end': [path_end, 0.0],
                       'speed': mission_speed},
        'obstacle': obstacle,
    }
    if robot_limits:
        mapping['robot']['limits'] = dict(robot_limits)
    for key, value in (('perception', perception), ('params', params),
                       ('controller', controller), ('tracking', tracking)):
        if value:
            mapping[key] = dict(value)
    return mapping
