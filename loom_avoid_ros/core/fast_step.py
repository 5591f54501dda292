"""Scalar fast path of one robot's control step, bit for bit the array path's.

:func:`~.controller.controller_step` and :func:`~.tracking.tracking_command` in plain float
arithmetic.

The array functions are written for many robots at once; on the 0-d arrays of one robot (the
avoidance node, ``simulate`` and ``bag evaluate``) numpy's per-call overhead dominates: about
200 us per step. This module repeats the same operations, in the same order, on Python floats
(:class:`ScalarState` mirrors :class:`~.controller.ControllerState`). Where Python's ``math``
and numpy's SIMD loops round differently (atan2, hypot, expm1 on this machine's numpy) the
numpy ufunc is called on the float; sin, cos and sqrt agree and come from ``math``. The tests
hold it equal to the array path on random states (hypothesis) and on the sample bags.

Not covered, and then run on the array path for that step (:func:`scalar_step` does this
itself, so the result is the array path's): a configuration with a rule this module does not
know (:func:`covers`), and any step whose plain-float arithmetic raises (a division by zero, a
non-finite angle in ``math.sin``, an overflow) -- numpy returns inf/nan there, which the array
path then turns into its stop modes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .controller import (ControlInputs, ControllerConfig, ControllerState, Engagement, Mode,
                         SideRule, SpeedPolicy, _TIMER_SLACK, controller_step)
from .params import AvoidanceParams
from .tracking import TrackingGains, tracking_command

__all__ = ['ScalarState', 'ScalarOutput', 'covers', 'scalar_initial_state', 'scalar_step',
           'scalar_tracking', 'to_arrays', 'from_arrays']

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_INV_TWO_PI = 1.0 / _TWO_PI
_INF = math.inf
_HALF_PI = np.pi / 2

_KNOWN = ({Engagement.ALWAYS, Engagement.APPROACHING, Engagement.CONFLICT,
           Engagement.HYSTERESIS, Engagement.THREAT},
          {SideRule.RAW, SideRule.HOLD, SideRule.ESCAPE},
          {SpeedPolicy.TRACKING, SpeedPolicy.MAX, SpeedPolicy.ADAPTIVE,
           SpeedPolicy.WIDEN})


@dataclass(frozen=True)
class ScalarState:
    """One robot's controller memory as floats (fields of :class:`~.controller.ControllerState`).

    Attributes:
        engaged: Avoidance engaged.
        side: Held alpha_0 (+1 or -1).
        release_since: Since when the release condition has held [s] (inf: it does not).
        has_measurement: A measurement has been received at least once.
        stamp: Time of the latest measurement [s].
        loom: Latest loom [1/s].
        los: Latest LOS angle [rad].
        los_rate: Latest LOS rate [rad/s].
        smooth_loom: Threat rule: low-passed loom [1/s].
        smooth_los_rate: Threat rule: low-passed LOS rate [rad/s].
        threat_since: Threat rule: since when the engage condition has held [s].
        released_at: When avoidance was last released [s] (-inf: never).
    """

    engaged: bool = False
    side: float = 1.0
    release_since: float = _INF
    has_measurement: bool = False
    stamp: float = -_INF
    loom: float = 0.0
    los: float = 0.0
    los_rate: float = 0.0
    smooth_loom: float = 0.0
    smooth_los_rate: float = 0.0
    threat_since: float = _INF
    released_at: float = -_INF


@dataclass(frozen=True)
class ScalarOutput:
    """One step's command as floats (fields of :class:`~.controller.ControlOutput`)."""

    v: float
    omega: float
    u_ca: float
    u_tr: float
    engaged: bool
    saturated: bool
    mode: int


def scalar_initial_state() -> ScalarState:
    """:func:`~.controller.initial_state` for one robot."""
    return ScalarState()


def covers(config: ControllerConfig) -> bool:
    """Whether every rule of ``config`` is one this module implements."""
    rules, sides, speeds = _KNOWN
    return (config.engagement in rules and config.side_rule in sides
            and config.speed_policy in speeds)


def to_arrays(state: ScalarState) -> ControllerState:
    """The 0-d :class:`~.controller.ControllerState` of a :class:`ScalarState`."""
    return ControllerState(
        engaged=np.asarray(state.engaged, dtype=bool), side=np.asarray(state.side, dtype=float),
        release_since=np.asarray(state.release_since, dtype=float),
        has_measurement=np.asarray(state.has_measurement, dtype=bool),
        stamp=np.asarray(state.stamp, dtype=float), loom=np.asarray(state.loom, dtype=float),
        los=np.asarray(state.los, dtype=float), los_rate=np.asarray(state.los_rate, dtype=float),
        smooth_loom=np.asarray(state.smooth_loom, dtype=float),
        smooth_los_rate=np.asarray(state.smooth_los_rate, dtype=float),
        threat_since=np.asarray(state.threat_since, dtype=float),
        released_at=np.asarray(state.released_at, dtype=float))


def from_arrays(state: ControllerState) -> ScalarState:
    """A one-robot :class:`~.controller.ControllerState` as a :class:`ScalarState`."""
    def f(value: object, default: float) -> float:
        return default if value is None else float(value)  # type: ignore[arg-type]

    return ScalarState(bool(state.engaged), float(state.side), float(state.release_since),
                       bool(state.has_measurement), float(state.stamp), float(state.loom),
                       float(state.los), float(state.los_rate), f(state.smooth_loom, 0.0),
                       f(state.smooth_los_rate, 0.0),
                       f(getattr(state, 'threat_since', None), _INF),
                       f(getattr(state, 'released_at', None), -_INF))


# numpy's elementwise rules on floats -------------------------------------------------------

def _maximum(a: float, b: float) -> float:
    """np.maximum: nan if either is nan; of equal values (0.0, -0.0) the second."""
    if a != a:
        return a
    return a if a > b else b


def _minimum(a: float, b: float) -> float:
    """np.minimum: nan if either is nan; of equal values (0.0, -0.0) the second."""
    if a != a:
        return a
    return a if a < b else b


def _clip(x: float, low: float, high: float) -> float:
    """:func:`~.arrays.clip`."""
    return _minimum(_maximum(x, low), high)


def _wrap(a: float) -> float:
    """:func:`~.angles.wrap_angle` on a float (np.rint is round-half-even keeping the sign)."""
    if a - a != 0.0:  # inf or nan: numpy gives nan
        return math.nan
    x = a * _INV_TWO_PI
    wrapped = a - _TWO_PI * math.copysign(float(round(x)), x)
    return wrapped + _TWO_PI if wrapped <= -_PI else wrapped


_atan2 = np.arctan2  # numpy's own rounding (see the module docstring)
_hypot = np.hypot
_expm1 = np.expm1


def scalar_tracking(gains: TrackingGains, params: AvoidanceParams, *, x: float, y: float,
                    heading: float, target_x: float, target_y: float, v_prev: float,
                    dt: float) -> tuple[float, float]:
    """:func:`~.tracking.tracking_command` (eq. ``tracking_controller``) for one robot.

    Returns:
        (u_tr [rad/s], V_r [m/s]).
    """
    if not (math.isfinite(dt) and dt > 0):
        return tuple(float(v) for v in tracking_command(  # type: ignore[return-value]
            gains, params, x=x, y=y, heading=heading, target=(target_x, target_y),
            v_prev=v_prev, dt=dt))  # raises the array path's ParameterError
    ex = target_x - x
    ey = target_y - y
    distance = float(_hypot(ex, ey))
    psi_e = _wrap(heading - float(_atan2(ey, ex)))
    u_tr = _clip(-gains.k_heading * math.sin(psi_e), -params.u_tr_max, params.u_tr_max)
    v_des = _clip(gains.k_speed * distance * math.cos(psi_e), params.v_r_min, params.v_r_max)
    step = params.a_r_max * dt
    v_r = v_prev + _clip(v_des - v_prev, -step, step)
    return u_tr, _clip(v_r, params.v_r_min, params.v_r_max)


def scalar_step(config: ControllerConfig, params: AvoidanceParams, state: ScalarState,
                inputs: ControlInputs) -> tuple[ScalarState, ScalarOutput]:
    """:func:`~.controller.controller_step` for one robot, on floats.

    ``inputs`` holds floats and bools. A configuration :func:`covers` does not know, or a step
    whose float arithmetic raises, runs on the array path (same result by construction).
    """
    if covers(config):
        try:
            return _step(config, params, state, inputs)
        except (ZeroDivisionError, ValueError, OverflowError):
            pass
    new_state, out = controller_step(config, params, to_arrays(state), inputs)
    return from_arrays(new_state), ScalarOutput(
        float(out.v), float(out.omega), float(out.u_ca), float(out.u_tr), bool(out.engaged),
        bool(out.saturated), int(out.mode))


def _magnitude(params: AvoidanceParams, rel: float, x1: float, x3: float, x6: float,
               a_r: float) -> float:
    """gamma^2/beta (x1^2 + alpha_1) + alpha_2 of eq. ``ca_control`` (law._magnitude)."""
    delta_t = (_PI - abs(rel)) / params.beta                              # Delta_t(x)
    buffer = params.r + (x6 + params.v_o_max) * delta_t                   # r + (x6+V_o)Dt
    alpha_1 = (params.k * x1 * x1
               + x6 * _maximum(0.0, -x3 * math.sin(rel))
               - _minimum(0.0, -a_r * math.cos(rel))) / buffer
    alpha_2 = -2.0 * params.beta * params.omega * x1 / (x6 + params.v_o_max)
    g = params.gamma
    return g * g / params.beta * (x1 * x1 + alpha_1) + alpha_2


def _step(config: ControllerConfig, params: AvoidanceParams, s: ScalarState,
          inputs: ControlInputs) -> tuple[ScalarState, ScalarOutput]:
    new = bool(inputs.new_measurement)
    has = s.has_measurement or new
    if new:
        stamp, loom = float(inputs.stamp), float(inputs.loom)  # type: ignore[arg-type]
        los, los_rate = float(inputs.los), float(inputs.los_rate)  # type: ignore[arg-type]
    else:
        stamp, loom, los, los_rate = s.stamp, s.loom, s.los, s.los_rate
    t = float(inputs.t)  # type: ignore[arg-type]
    fresh = has and (t - stamp <= config.perception_timeout)
    heading = float(inputs.heading)  # type: ignore[arg-type]
    speed = float(inputs.speed)  # type: ignore[arg-type]
    rel = _wrap(heading - los)                                           # x5 - x2
    raw = 1.0 if rel >= 0.0 else -1.0                                    # alpha_0 as printed
    enabled = bool(inputs.enabled)
    rule = config.engagement
    escape = config.side_rule is SideRule.ESCAPE

    smooth_loom, smooth_rate = s.smooth_loom, s.smooth_los_rate
    threat_since = s.threat_since
    if rule is Engagement.THREAT:
        gap = stamp - s.stamp if s.has_measurement else _INF
        if new:
            gain = (-float(_expm1(-_maximum(gap, 0.0) / config.threat_filter))
                    if config.threat_filter > 0.0 else 1.0)
        else:
            gain = 0.0
        if new and not s.has_measurement:
            gain = 1.0
        smooth_loom = _minimum(smooth_loom + gain * (loom - smooth_loom), 0.0)
        smooth_rate = smooth_rate + gain * (los_rate - smooth_rate)
        # core.threat.threat_geometry
        x1, lr = smooth_loom, smooth_rate
        w2 = x1 * x1 + lr * lr
        ok = w2 > 0.0
        safe = w2 if ok else 1.0
        ratio = abs(lr) / math.sqrt(w2) if ok else 0.0
        tcpa = -x1 / safe if ok else _INF
        miss_time = abs(lr) / safe if ok else _INF
        rho_slow = _maximum(0.0, -speed * (x1 * math.cos(rel) + lr * math.sin(rel))) / safe
        slow_miss = rho_slow * ratio if (ok and rho_slow > 0.0) else _INF
        # controller._threat (on the raw loom)
        approaching = loom < 0.0
        near = (slow_miss < config.threat_miss) or (2.0 * miss_time < config.threat_ttc)
        on = approaching and (tcpa <= config.engage_ttc) and near
        k = config.release_margin
        clear = ((slow_miss >= k * config.threat_miss)
                 and (2.0 * miss_time >= k * config.threat_ttc))
        off = (not approaching) or clear or (tcpa > config.release_ttc)
        threat_since = _minimum(s.threat_since, t) if (on and not s.engaged) else _INF
        on = on and (t - threat_since >= config.engage_hold - _TIMER_SLACK)
    elif rule is Engagement.APPROACHING:
        on = loom < 0.0
        off = not on
    elif rule is Engagement.CONFLICT:
        on = loom <= -params.beta / params.gamma
        off = not on
    elif rule is Engagement.HYSTERESIS:
        on = loom <= -1.0 / config.engage_ttc
        off = loom > -1.0 / config.release_ttc
    if rule is Engagement.ALWAYS:
        decided, since = True, s.release_since
    else:
        since = _minimum(s.release_since, t) if (s.engaged and off) else _INF
        slack = _TIMER_SLACK if rule is Engagement.THREAT else 0.0
        release = off and (t - since >= config.release_hold - slack)
        decided = (not release) if s.engaged else on
        since = since if decided else _INF
    if not fresh:
        threat_since = s.threat_since
    engaged = (decided if fresh else s.engaged) and has and enabled
    release_since = since if (fresh and engaged) else (s.release_since if engaged else _INF)
    starting = engaged and not s.engaged
    if escape:
        rate = smooth_rate
        across = math.sin(rel)
        a, r = config.side_angle, config.side_rate
        behind = -1.0 if across > a else (1.0 if across < -a else -1.0)
        chosen = -1.0 if rate > r else (1.0 if rate < -r else behind)
        against = (rate * s.side) > config.side_flip_rate
        since = t - s.released_at
        recent = starting and 0.0 <= since <= config.side_memory and not against
        side = chosen if ((starting and not recent) or (engaged and against)) else s.side
        alpha_0 = side
    elif config.side_rule is SideRule.HOLD:
        side = (raw if (starting or (engaged and raw != s.side and abs(rel) >= _HALF_PI))
                else s.side)
        alpha_0 = side
        if config.side_fade > 0.0:
            alpha_0 = side * _clip((_PI - abs(rel)) / config.side_fade, 0.0, 1.0)
    else:
        side = raw
        alpha_0 = raw
    u_tr = float(inputs.u_tr)  # type: ignore[arg-type]
    v_tr = float(inputs.v_tr)  # type: ignore[arg-type]
    if not engaged:
        u_ca = 0.0
    elif escape:
        # controller_step's escape steering, escape_cone included
        hi = 0.5 * _PI + config.escape_angle
        top = max(hi, np.pi - config.rear_angle) if config.rear_angle > 0.0 else hi
        a = side * rel
        band = config.escape_cone > 0.0 or config.rear_angle > 0.0
        inside = band and hi - config.escape_cone <= a <= top
        target = _clip(a, hi - config.escape_cone, top)
        u_ca = 0.0 if inside else config.escape_gain * _wrap(los + side * target - heading) - u_tr
    else:
        magnitude = _magnitude(params, rel, loom, los_rate, speed,
                               float(inputs.accel))  # type: ignore[arg-type]
        u_ca = alpha_0 * magnitude + los_rate
    u_sum = u_tr + u_ca
    limit = config.turn_rate_limit
    omega = _clip(u_sum, -limit, limit) if engaged else u_tr
    saturated = engaged and abs(u_sum) > limit
    v = v_tr
    if config.speed_policy is not SpeedPolicy.TRACKING and engaged:
        goal = params.v_r_max
        if config.speed_policy is SpeedPolicy.ADAPTIVE:
            goal = params.v_r_min if math.cos(rel) > 0.0 else params.v_r_max
        elif config.speed_policy is SpeedPolicy.WIDEN:
            goal = params.v_r_min if side * math.sin(rel) < 0.0 else params.v_r_max
        v_prev = float(inputs.v_prev)  # type: ignore[arg-type]
        step = params.a_r_max * inputs.dt
        v = _clip(v_prev + _clip(goal - v_prev, -step, step), params.v_r_min, params.v_r_max)

    mode = int(Mode.AVOIDING) if engaged else int(Mode.TRACKING)
    if not enabled:
        mode = int(Mode.TRACKING_AVOIDANCE_DISABLED)
    stale_perception = engaged and not fresh
    stale_odometry = float(inputs.odometry_age) > config.odometry_timeout  # type: ignore
    estop = bool(inputs.estop)
    if stale_perception:
        mode = int(Mode.STOP_STALE_PERCEPTION)
    if stale_odometry:
        mode = int(Mode.STOP_STALE_ODOMETRY)
    if estop:
        mode = int(Mode.STOP_ESTOP)
    stop = stale_perception or stale_odometry or estop
    bad = not (math.isfinite(v) and math.isfinite(omega))
    if bad and not estop:
        mode = int(Mode.STOP_INVALID_INPUT)
    if stop or bad:
        v = omega = 0.0
    if not math.isfinite(u_ca):
        u_ca = 0.0
    released_at = t if (s.engaged and not engaged) else s.released_at
    new_state = ScalarState(engaged, side, release_since, has, stamp, loom, los, los_rate,
                            smooth_loom, smooth_rate, threat_since, released_at)
    return new_state, ScalarOutput(v, omega, u_ca, u_tr, engaged, saturated, mode)
