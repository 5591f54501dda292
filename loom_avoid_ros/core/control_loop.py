"""One control period of tracking + controller, and the small pieces a session is built from.

:class:`ControlLoop` runs the paper's tracking law and the controller layer for one robot and
one period (the scalar fast path of :mod:`.fast_step` where it covers the tuning, the array
path of :func:`.controller.controller_step` elsewhere); :class:`Command` is what it returns.
:class:`OdometryDifferentiator` estimates the acceleration from odometry speeds and
:class:`HeadingHistory` gives the heading at a past stamp (body-frame bearings). With several
obstacles :meth:`ControlLoop.step` takes a step's measurements (``measurements=``, each with
its ``obstacle_id``) and :mod:`.multi_threat` picks the one the controller acts on.
:class:`~.session.AvoidanceSession` drives all of them.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .angles import wrap_angle
from .controller import ControlInputs, ControllerConfig, ControllerState, Mode, SideRule, \
    controller_step, initial_state
from .errors import ParameterError
from .fast_step import ScalarState, covers, from_arrays, scalar_step, scalar_tracking, to_arrays
from .multi_escape import combines, other_threats
from .multi_threat import SelectionConfig, ThreatSelector, reset_for_switch, switch_side
from .perception import Measurement
from .tracking import tracking_command

__all__ = ['Hold', 'Command', 'WAITING', 'DISARMED_WAITING', 'STOP_MODES',
           'OdometryDifferentiator', 'HeadingHistory', 'ControlLoop']


class Hold(enum.Enum):
    """Why the session holds the robot still on top of the controller's own modes.

    ``NONE``: the controller's command goes out. ``DISARMED``: not armed (``~/arm``), zero
    command. ``MISSION_COMPLETE``: the target reached the end of the mission and the robot is
    within ``goal_tolerance`` of it, zero command until a new mission. ``NO_PERCEPTION``:
    ``perception_required`` and no perception for ``perception_timeout``, engaged or not.
    """

    NONE = 'none'
    DISARMED = 'disarmed'
    MISSION_COMPLETE = 'mission_complete'
    NO_PERCEPTION = 'no_perception'


@dataclass(frozen=True)
class Command:
    """One control period's output.

    Attributes:
        v: Speed command V_r [m/s] (0 when suppressed).
        omega: Turn-rate command u = u_tr + u_ca [rad/s] (0 when suppressed).
        u_ca: Avoidance term [rad/s].
        u_tr: Tracking term [rad/s].
        v_tr: Tracking speed [m/s].
        engaged: Avoidance engaged.
        saturated: |u| on the turn-rate limit.
        mode: What produced the command.
        suppressed: The controller's command was not finite and was replaced by zeros.
        target: The mission's virtual target [m], None while waiting.
        hold: A session-level hold (zero command) on top of ``mode``, see :class:`Hold`.
    """

    v: float = 0.0
    omega: float = 0.0
    u_ca: float = 0.0
    u_tr: float = 0.0
    v_tr: float = 0.0
    engaged: bool = False
    saturated: bool = False
    mode: Mode = Mode.WAITING
    suppressed: bool = False
    target: tuple[float, float] | None = None
    hold: Hold = Hold.NONE

    @property
    def stopped(self) -> bool:
        """A stop (e-stop, stale input, suppressed command or a hold): the mission clock waits."""
        return self.mode in STOP_MODES or self.hold is not Hold.NONE


WAITING = Command()
"""The zero command while there is no odometry or no mission."""


DISARMED_WAITING = Command(hold=Hold.DISARMED)
"""The zero command while there is no odometry or no mission and the session is disarmed."""


STOP_MODES = frozenset({Mode.STOP_STALE_PERCEPTION, Mode.STOP_STALE_ODOMETRY, Mode.STOP_ESTOP,
                        Mode.STOP_INVALID_INPUT})
"""The controller modes that command a stop."""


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


class HeadingHistory:
    """Recent (stamp, heading) pairs: the heading at a past stamp, interpolated through the wrap.

    Args:
        maxlen: Samples kept (256 at 50 Hz odometry: about 5 s).
    """

    def __init__(self, maxlen: int = 256) -> None:
        self._samples: deque[tuple[float, float]] = deque(maxlen=maxlen)

    def __len__(self) -> int:
        return len(self._samples)

    def add(self, stamp: float, yaw: float) -> None:
        """Append the heading ``yaw`` [rad] at ``stamp`` [s] (stamps non-decreasing)."""
        self._samples.append((stamp, yaw))

    def at(self, t: float) -> float:
        """Heading [rad] at ``t`` [s], interpolated along the shorter turn.

        After the newest sample: the newest heading; before the oldest: the oldest.

        Raises:
            ParameterError: No sample yet.
        """
        if not self._samples:
            raise ParameterError('heading', 'no odometry heading known yet')
        newest_stamp, newest = self._samples[-1]
        if t >= newest_stamp:
            return newest
        later = self._samples[-1]
        for earlier in reversed(self._samples):
            if earlier[0] <= t:
                span = later[0] - earlier[0]
                if span <= 0.0:
                    return earlier[1]
                turn = float(wrap_angle(later[1] - earlier[1]))
                return float(wrap_angle(earlier[1] + turn * (t - earlier[0]) / span))
            later = earlier
        return self._samples[0][1]


class ControlLoop:
    """One control period of tracking + controller, without ROS.

    Holds the controller memory and the previous speed command. :class:`AvoidanceSession`
    drives it; a caller with its own odometry handling may call :meth:`step` directly.

    Several obstacles: pass each step's measurements as ``measurements`` (each with its
    ``obstacle_id``); :attr:`selector` (:class:`~.multi_threat.ThreatSelector`) decides which
    obstacle's measurement the one controller gets (:mod:`.multi_threat`). With a single
    obstacle id that is exactly its new measurement, so the result equals passing it as
    ``measurement``.
    """

    def __init__(self, scenario_or_parts: Any = None, *, params: Any = None,
                 controller: ControllerConfig | None = None, tracking: Any = None,
                 trajectory: Any = None, dt: float | None = None, v_prev: float = 0.0,
                 selection: SelectionConfig | None = None) -> None:
        if scenario_or_parts is not None:
            params = params or scenario_or_parts.params
            controller = controller or scenario_or_parts.controller
            tracking = tracking or scenario_or_parts.tracking
            trajectory = trajectory or scenario_or_parts.trajectory
            dt = dt or scenario_or_parts.dt
            selection = selection or getattr(scenario_or_parts, 'selection', None)
        self.params = params
        self.controller = controller
        self.tracking = tracking
        self.trajectory = trajectory
        self.dt = float(dt)
        self.state: ControllerState | ScalarState = initial_state()
        self.v_prev = float(v_prev)
        self.fast = True  # the scalar fast path (core.fast_step), bit-identical; False: arrays
        self.selector = ThreatSelector(selection or SelectionConfig(), controller)
        self.switches = 0  # times the obstacle acted on changed
        self.engaged_switches = 0  # of which while avoidance was engaged

    def select(self, t: float, measurements: Sequence[Measurement], heading: float,
               speed: float) -> Measurement | None:
        """Apply the multi-obstacle rule to this step's measurements; what the controller gets.

        On a switch of obstacle the controller memory keeps its engagement; its threat filter
        restarts on the new obstacle and the escape side is re-chosen where
        :func:`~.multi_threat.switch_side` says so.
        """
        self.selector.controller = self.controller  # the node may retune it at run time
        sel = self.selector.update(t, measurements, heading, speed)
        if sel.switched and sel.measurement is not None:
            self.switches += 1
            self.engaged_switches += int(bool(self.state.engaged))
            side = None
            m = sel.measurement
            if (self.selector.config.reselect_side and bool(self.state.engaged)
                    and self.controller.side_rule is SideRule.ESCAPE):
                rel = float(wrap_angle(float(heading) - float(m.los)))
                side = switch_side(self.controller, float(self.state.side), float(m.los_rate),
                                   rel)
            self.state = reset_for_switch(self.state, side)
        return sel.measurement

    def _others(self, t: float, heading: float, speed: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The other threats (:func:`~.multi_escape.other_threats`), None when none weighs.

        Only the escape side rule uses them; with none the fast path runs (the same numbers:
        :func:`~.multi_escape.combined_goal` keeps the escape heading bit for bit).
        """
        sel = self.selector
        if len(sel.ids) < 2 or not combines(sel.config, self.controller):
            return None
        loom, los, rate, valid = sel.threats(t)
        acted = np.array([k == sel.current for k in sel.ids])
        o_los, o_side, o_weight = other_threats(self.controller, loom=loom, los=los,
                                                los_rate=rate, valid=valid, acted=acted,
                                                heading=np.asarray(float(heading)),
                                                speed=np.asarray(float(speed)))
        if not np.any(o_weight > 0.0):
            return None
        return o_los, o_side, o_weight

    @property
    def acting_on(self) -> str | None:
        """The obstacle id the controller acts on (None before any ``measurements``)."""
        return self.selector.current

    def step(self, t: float, *, measurement: Measurement | None = None, x: float, y: float,
             heading: float, speed: float, accel: float, odometry_stamp: float,
             target: np.ndarray | None = None, estop: bool = False,
             enabled: bool = True, measurements: Sequence[Measurement] | None = None) -> Command:
        """One control period at time ``t`` [s].

        Args:
            t: Current time [s].
            measurement: A world-frame measurement new since the last step, or None.
            x: Robot x from odometry [m].
            y: Robot y [m].
            heading: Robot heading [rad].
            speed: Robot speed [m/s].
            accel: Robot acceleration [m/s^2] (from successive odometry speeds).
            odometry_stamp: Stamp of that odometry [s].
            target: Virtual target [m]; default: the trajectory at ``t``.
            estop: Emergency stop asserted.
            enabled: Avoidance enabled.
            measurements: Instead of ``measurement``: this step's world-frame measurements of
                any number of obstacles (each with its ``obstacle_id``), see :meth:`select`.

        Returns:
            The command as the controller computed it (no non-finite guard here).
        """
        others = None
        if measurements is not None:
            if measurement is not None:
                raise ParameterError('measurements', 'give measurement or measurements, '
                                                     'not both')
            measurement = self.select(t, measurements, heading, speed)
            others = self._others(t, heading, speed)
        if target is None:
            target = self.trajectory.position(t)
        if self.fast and covers(self.controller) and others is None:
            return self._fast_step(t, measurement, x, y, heading, speed, accel,
                                   odometry_stamp, target, estop, enabled)
        if isinstance(self.state, ScalarState):
            self.state = to_arrays(self.state)
        u_tr, v_tr = tracking_command(self.tracking, self.params, x=x, y=y, heading=heading,
                                      target=target, v_prev=self.v_prev, dt=self.dt)
        new = measurement is not None
        m = measurement
        stamp, loom, los, los_rate = ((float(m.stamp), float(m.loom), float(m.los),
                                       float(m.los_rate)) if m is not None
                                      else (0.0, 0.0, 0.0, 0.0))
        self.state, out = controller_step(self.controller, self.params, self.state, ControlInputs(
            t=t, new_measurement=new, stamp=stamp, loom=loom, los=los, los_rate=los_rate,
            heading=heading, speed=speed, accel=accel, odometry_age=t - odometry_stamp,
            u_tr=u_tr, v_tr=v_tr, v_prev=self.v_prev, dt=self.dt, estop=estop,
            enabled=enabled, **({} if others is None else dict(
                others_los=others[0], others_side=others[1], others_weight=others[2]))))
        self.v_prev = float(out.v)
        return Command(float(out.v), float(out.omega), float(out.u_ca), float(out.u_tr),
                       float(v_tr), bool(out.engaged), bool(out.saturated), Mode(int(out.mode)),
                       False, (float(target[0]), float(target[1])))


    def _fast_step(self, t: float, m: Measurement | None, x: float, y: float, heading: float,
                   speed: float, accel: float, odometry_stamp: float, target: Any,
                   estop: bool, enabled: bool) -> Command:
        """:meth:`step` on the scalar fast path (the same numbers as the array path)."""
        tx, ty = float(target[0]), float(target[1])
        u_tr, v_tr = scalar_tracking(self.tracking, self.params, x=float(x), y=float(y),
                                     heading=float(heading), target_x=tx, target_y=ty,
                                     v_prev=self.v_prev, dt=self.dt)
        state = self.state if isinstance(self.state, ScalarState) else from_arrays(self.state)
        stamp, loom, los, los_rate = ((float(m.stamp), float(m.loom), float(m.los),
                                       float(m.los_rate)) if m is not None
                                      else (0.0, 0.0, 0.0, 0.0))
        self.state, out = scalar_step(self.controller, self.params, state, ControlInputs(
            t=float(t), new_measurement=m is not None, stamp=stamp, loom=loom, los=los,
            los_rate=los_rate, heading=float(heading), speed=float(speed), accel=float(accel),
            odometry_age=float(t) - float(odometry_stamp), u_tr=u_tr, v_tr=v_tr,
            v_prev=self.v_prev, dt=self.dt, estop=bool(estop), enabled=bool(enabled)))
        self.v_prev = out.v
        return Command(out.v, out.omega, out.u_ca, out.u_tr, v_tr, out.engaged,
                       out.saturated, Mode(out.mode), False, (tx, ty))
