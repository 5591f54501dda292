"""The controller a robot actually runs, built on the raw law of eq. ``ca_control``.

The paper leaves open *when* u_ca is applied and says nothing about the discontinuity of
alpha_0. This layer adds, as a pure step function over arrays (one element per robot, so the
nodes, the scalar simulator and the batch simulator share it):

* engagement: when avoidance is switched on and off, from the loom alone
  (:class:`Engagement`);
* the side rule: how alpha_0 is kept from chattering (:class:`SideRule`);
* saturation of u = u_tr + u_ca to the robot's turn-rate limit;
* fail-safes: stale perception while engaged, stale odometry, e-stop -> zero velocity.

When avoidance is not engaged the command is exactly the tracking command (u_tr, V_r).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .angles import wrap_angle
from .arrays import clip, fit
from .errors import ParameterError
from .law import magnitude as _magnitude
from .multi_escape import combined_goal, urgency
from .params import AvoidanceParams
from .threat import ThreatGeometry, escape_side, threat_geometry

__all__ = ['Engagement', 'SideRule', 'SpeedPolicy', 'Mode', 'ControllerConfig', 'PRESETS',
           'check_limits',
           'ControllerState', 'ControlInputs', 'ControlOutput', 'initial_state',
           'controller_step']


class Engagement(str, enum.Enum):
    """Rule that switches u_ca on and off, from the measured loom l [1/s]."""

    ALWAYS = 'always'            # paper as printed: on whenever the obstacle is perceived
    APPROACHING = 'approaching'  # on while l < 0
    CONFLICT = 'conflict'        # on while l <= -beta/gamma (the conflict region's threshold)
    HYSTERESIS = 'hysteresis'    # on at l <= -1/engage_ttc, off at l > -1/release_ttc
    THREAT = 'threat'            # on for a predicted near pass (core.threat), off once it misses


class SideRule(str, enum.Enum):
    """How alpha_0 (the turn side) is chosen."""

    RAW = 'raw'    # as printed: sign of wrap(psi - lambda), every step
    HOLD = 'hold'  # chosen at engagement, kept through psi = lambda, faded near |psi-lambda|=pi
    ESCAPE = 'escape'  # widen the miss / pass behind / starboard; steer to an escape heading


class SpeedPolicy(str, enum.Enum):
    """What the speed command does while avoidance is engaged."""

    TRACKING = 'tracking'  # the tracking law's V_r (the paper)
    MAX = 'max'            # V_r,max: flee at full speed
    ADAPTIVE = 'adaptive'  # V_r,min while heading toward the obstacle's side, else V_r,max
    WIDEN = 'widen'        # escape: V_r,min while moving across the LOS to the other side


class Mode(enum.IntEnum):
    """What produced the command (published on the state topic)."""

    WAITING = -1  # no odometry or no mission yet: zero command (recorded as -1 in bags)
    TRACKING = 0
    AVOIDING = 1
    STOP_STALE_PERCEPTION = 2
    STOP_STALE_ODOMETRY = 3
    STOP_ESTOP = 4
    TRACKING_AVOIDANCE_DISABLED = 5
    STOP_INVALID_INPUT = 6


@dataclass(frozen=True)
class ControllerConfig:
    """Tuning of the controller layer (not part of the paper's law).

    The defaults are the ``threat`` controller (:data:`PRESETS` ``'threat'``): engage only for
    a predicted near pass (:mod:`.threat`, distance-free), steer to an escape heading that
    widens the miss or passes behind the obstacle (starboard where psi = lambda exactly), and
    choose the speed (``widen``: V_r,min while still moving across the LOS to the other
    side, V_r,max once moving to the escape side). With several obstacles the escape heading
    also respects every other threat (``ControlInputs.others_*``, :mod:`.multi_escape`).
    The controller the nodes ran before it is :data:`PRESETS` ``'hysteresis'`` (loom
    hysteresis 8 s / 16 s, held side, the law's u_ca, flee at V_r,max);
    ``ControllerConfig.preset('hysteresis')`` or those field values in a params file select
    it. The law as printed is ``engagement='always'``, ``side_rule='raw'``, ``side_fade=0``,
    ``speed_policy='tracking'``, ``release_hold=0``.

    Attributes:
        engagement: Engagement rule.
        engage_ttc: Hysteresis: engage when the time-to-collision drops to this [s]. Threat:
            engage only when the closest approach is at most this far ahead [s].
        release_ttc: Hysteresis: release when it rises above this [s]; inf releases only once
            the obstacle stops approaching (l = 0). Threat: release when the closest approach
            is further ahead than this [s].
        release_hold: The release condition must hold this long before avoidance is released
            [s], so the robot's own change of speed and heading at release cannot toggle it.
        side_rule: Side rule for alpha_0 (``escape`` also replaces the law's u_ca by a turn to
            the escape heading lambda + alpha_0 (pi/2 + escape_angle)).
        side_fade: HOLD: width [rad] of the band below |psi - lambda| = pi over which alpha_0
            fades linearly to 0, so the robot holds "straight away" without chattering.
            0 disables the fade.
        speed_policy: Speed command while engaged.
        turn_rate_limit: |u| saturation [rad/s] (the robot's turn-rate limit).
        perception_timeout: While engaged, perception older than this stops the robot [s].
        odometry_timeout: Odometry older than this stops the robot [s].
        threat_miss: Threat: engage when the pessimistic miss distance (slowest obstacle
            consistent with the measurement, :func:`.threat.threat_geometry`) is below this [m].
        threat_ttc: Threat: engage when the pass's smallest time-to-collision (twice the miss
            time) is below this [s].
        release_margin: Threat: release only when both quantities exceed their engage
            threshold times this (>= 1), or the obstacle recedes.
        side_rate: Escape: |lambda_dot| [rad/s] from which the LOS counts as turning (the
            side then widens that miss).
        side_angle: Escape: |sin(psi - lambda)| from which a constant-bearing obstacle is
            passed behind; below it and below side_rate: starboard.
        side_flip_rate: Escape: while engaged, the side is re-chosen when lambda_dot turns
            against it faster than this [rad/s] (the obstacle changed course); inf: never.
        escape_angle: Escape: the escape heading is this much beyond perpendicular to the
            LOS, away from the obstacle [rad].
        escape_gain: Escape: turn rate per heading error toward the escape heading [1/s].
        threat_filter: Threat: time constant [s] of the low-pass of loom and LOS rate the
            threat rule and the escape side use (0: the raw measurement).
        escape_cone: Escape: width [rad] of the band of headings short of the escape heading
            (toward the LOS normal) in which the robot keeps tracking its mission; 0: it
            always turns to the escape heading.
        engage_hold: Threat: the engage condition must hold this long before avoidance is
            engaged [s] (noise dips of the miss time); 0: at once.
        rear_angle: Escape: an obstacle behind (the robot heading further from the LOS than
            the escape heading) is left at this angle off straight away [rad], and headings
            between the escape heading and that one keep tracking the mission; 0: the robot
            turns back to the escape heading (an overtaker then pushes it sideways, and a
            faster obstacle from behind closes at the robot's beam).
        side_memory: Escape: a re-engagement this soon after a release [s] keeps the side
            held before it (unless the LOS turns against it faster than side_flip_rate): the
            robot's own rejoin turn after a release moves lambda_dot and must not pick the
            other side of the same obstacle; 0: the side is chosen afresh at every engagement.
    """

    engagement: Engagement = Engagement.THREAT
    engage_ttc: float = 5.0
    release_ttc: float = 10.0
    release_hold: float = 0.5
    side_rule: SideRule = SideRule.ESCAPE
    side_fade: float = 0.3
    speed_policy: SpeedPolicy = SpeedPolicy.WIDEN
    turn_rate_limit: float = 4.0
    perception_timeout: float = 0.3
    odometry_timeout: float = 0.3
    threat_miss: float = 0.5
    threat_ttc: float = 2.5
    release_margin: float = 1.3
    side_rate: float = 0.01
    side_angle: float = 0.1
    side_flip_rate: float = 0.1
    escape_angle: float = 0.3
    escape_gain: float = 4.0
    threat_filter: float = 0.0
    engage_hold: float = 0.0
    escape_cone: float = 0.0
    rear_angle: float = 0.0
    side_memory: float = 5.0

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, 'engagement', Engagement(self.engagement))
            object.__setattr__(self, 'side_rule', SideRule(self.side_rule))
            object.__setattr__(self, 'speed_policy', SpeedPolicy(self.speed_policy))
        except ValueError as exc:
            raise ParameterError('controller', str(exc)) from None
        positive = ('engage_ttc', 'release_ttc', 'turn_rate_limit', 'perception_timeout',
                    'odometry_timeout', 'threat_miss', 'threat_ttc', 'side_rate',
                    'side_flip_rate', 'escape_gain')
        for name in positive:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise ParameterError(name, f'must be a positive number, got {value!r}')
            object.__setattr__(self, name, float(value))
        hold = self.release_hold
        if isinstance(hold, bool) or not isinstance(hold, (int, float)) or not (
                0.0 <= hold < math.inf):
            raise ParameterError('release_hold', f'must be finite and >= 0 s, got {hold!r}')
        object.__setattr__(self, 'release_hold', float(hold))
        fade = self.side_fade
        if isinstance(fade, bool) or not isinstance(fade, (int, float)) or not (
                0.0 <= fade <= math.pi / 2):
            raise ParameterError('side_fade', f'must be in [0, pi/2] rad, got {fade!r}')
        object.__setattr__(self, 'side_fade', float(fade))
        margin = self.release_margin
        if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not (
                1.0 <= margin < math.inf):
            raise ParameterError('release_margin', f'must be finite and >= 1, got {margin!r}')
        object.__setattr__(self, 'release_margin', float(margin))
        for name, high in (('side_angle', 1.0), ('escape_angle', math.pi / 2),
                           ('threat_filter', 10.0), ('engage_hold', 10.0),
                           ('escape_cone', math.pi), ('rear_angle', math.pi / 2),
                           ('side_memory', 60.0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    0.0 <= value <= high):
                raise ParameterError(name, f'must be in [0, {high:g}], got {value!r}')
            object.__setattr__(self, name, float(value))
        if not self.release_ttc > self.engage_ttc:
            raise ParameterError('release_ttc', f'must exceed engage_ttc '
                                                f'({self.release_ttc:g} <= {self.engage_ttc:g} s)')

    def replace(self, **changes: object) -> ControllerConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def preset(cls, name: str, **changes: object) -> ControllerConfig:
        """A named tuning of :data:`PRESETS` (``threat``, ``hysteresis``, ``paper``), changed.

        Raises:
            ParameterError: Unknown name.
        """
        if name not in _PRESET_FIELDS:
            raise ParameterError('preset', f'unknown controller {name!r} (known: '
                                           f'{", ".join(_PRESET_FIELDS)})')
        return cls(**{**_PRESET_FIELDS[name], **changes})


_PRESET_FIELDS: dict[str, dict[str, object]] = {
    'threat': {},
    # The nodes' default before the threat controller, field for field.
    'hysteresis': dict(engagement='hysteresis', engage_ttc=8.0, release_ttc=16.0,
                       release_hold=1.0, side_rule='hold', side_fade=0.3, speed_policy='max'),
    # Eq. ca_control as printed; only the turn-rate saturation is added.
    'paper': dict(engagement='always', engage_ttc=8.0, release_ttc=16.0, release_hold=0.0,
                  side_rule='raw', side_fade=0.0, speed_policy='tracking'),
}

PRESETS: dict[str, ControllerConfig] = {name: ControllerConfig(**fields)
                                        for name, fields in _PRESET_FIELDS.items()}
"""Named controller tunings: ``threat`` (the default), ``hysteresis`` (the nodes' controller
before it), ``paper`` (the law as printed)."""


def check_limits(params: AvoidanceParams, config: ControllerConfig) -> None:
    """Cross-check the law's assumptions against the robot's turn-rate limit.

    Raises:
        ParameterError: u_tr,max exceeds the turn-rate limit: the tracking command alone
            could not be followed, and "the command is exactly the tracking command" would
            then command more than the robot does.
    """
    if params.u_tr_max > config.turn_rate_limit:
        raise ParameterError('u_tr_max', f'{params.u_tr_max:g} rad/s exceeds turn_rate_limit '
                                         f'{config.turn_rate_limit:g} rad/s')


@dataclass(frozen=True)
class ControllerState:
    """Per-robot memory of the controller (arrays of one shape, or 0-d for one robot).

    Attributes:
        engaged: Avoidance engaged.
        side: Held alpha_0 (+1 or -1); meaningful while engaged.
        release_since: Since when the release condition has held [s] (inf: it does not).
        has_measurement: A measurement has been received at least once.
        stamp: Time of the latest measurement [s].
        loom: Latest loom [1/s].
        los: Latest LOS angle [rad].
        los_rate: Latest LOS rate [rad/s].
        smooth_loom: Threat rule: loom low-passed over threat_filter [1/s] (None: not kept).
        smooth_los_rate: Threat rule: LOS rate low-passed over threat_filter [rad/s].
        threat_since: Threat rule: since when the engage condition has held [s] (inf: not).
        released_at: When avoidance was last released [s] (-inf: never; None: not kept).
    """

    engaged: np.ndarray
    side: np.ndarray
    release_since: np.ndarray
    has_measurement: np.ndarray
    stamp: np.ndarray
    loom: np.ndarray
    los: np.ndarray
    los_rate: np.ndarray
    smooth_loom: np.ndarray | None = None
    smooth_los_rate: np.ndarray | None = None
    threat_since: np.ndarray | None = None
    released_at: np.ndarray | None = None


def initial_state(shape: tuple[int, ...] = ()) -> ControllerState:
    """Controller memory before any measurement: not engaged, nothing seen."""
    return ControllerState(
        engaged=np.zeros(shape, dtype=bool), side=np.ones(shape),
        release_since=np.full(shape, np.inf),
        has_measurement=np.zeros(shape, dtype=bool), stamp=np.full(shape, -np.inf),
        loom=np.zeros(shape), los=np.zeros(shape), los_rate=np.zeros(shape),
        smooth_loom=np.zeros(shape), smooth_los_rate=np.zeros(shape),
        threat_since=np.full(shape, np.inf), released_at=np.full(shape, -np.inf))


@dataclass(frozen=True)
class ControlInputs:
    """Everything one control step may use (arrays broadcastable to the state's shape).

    Attributes:
        t: Current time [s] (node clock; sim time in simulation).
        new_measurement: Whether (loom, los, los_rate, stamp) below are a new measurement.
        stamp: Stamp of the new measurement [s] (time of the poses it came from).
        loom: Loom l [1/s].
        los: LOS angle [rad].
        los_rate: LOS rate [rad/s].
        heading: Robot heading [rad].
        speed: Robot speed [m/s].
        accel: Robot acceleration [m/s^2].
        odometry_age: t minus the stamp of the latest odometry [s].
        u_tr: Tracking turn rate [rad/s].
        v_tr: Tracking speed [m/s] (already limited by a_r,max from ``v_prev``).
        v_prev: Previous speed command [m/s] (SpeedPolicy.MAX slews from it).
        dt: Control period [s].
        estop: Emergency stop asserted.
        enabled: Avoidance enabled (False: tracking only).
        others_los: Several obstacles, escape side rule: LOS angle [rad] of every other
            obstacle, shape (..., M) (None: one obstacle). See :mod:`.multi_escape`.
        others_side: Their escape sides (+1 / -1), shape (..., M).
        others_weight: Their urgency [1/s] (0: not a threat), shape (..., M).
    """

    t: ArrayLike
    new_measurement: ArrayLike
    stamp: ArrayLike
    loom: ArrayLike
    los: ArrayLike
    los_rate: ArrayLike
    heading: ArrayLike
    speed: ArrayLike
    accel: ArrayLike
    odometry_age: ArrayLike
    u_tr: ArrayLike
    v_tr: ArrayLike
    v_prev: ArrayLike = 0.0
    dt: float = 0.02
    estop: ArrayLike = False
    enabled: ArrayLike = True
    others_los: ArrayLike | None = None
    others_side: ArrayLike | None = None
    others_weight: ArrayLike | None = None


@dataclass(frozen=True)
class ControlOutput:
    """Result of one control step (arrays of the state's shape).

    Attributes:
        v: Speed command [m/s].
        omega: Turn-rate command u [rad/s], saturated.
        u_ca: Avoidance turn rate applied before saturation [rad/s] (0 when not engaged).
        u_tr: Tracking turn rate [rad/s].
        engaged: Avoidance engaged after this step.
        saturated: |u_tr + u_ca| exceeded the turn-rate limit.
        mode: :class:`Mode` value per element.
    """

    v: np.ndarray
    omega: np.ndarray
    u_ca: np.ndarray
    u_tr: np.ndarray
    engaged: np.ndarray
    saturated: np.ndarray
    mode: np.ndarray


_TIMER_SLACK = 1e-6
"""Slack [s] of the threat rule's hold timers (far below a control period)."""


def _threat(config: ControllerConfig, loom: np.ndarray, geo: ThreatGeometry, rel: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """(on, off) of the threat rule: a predicted near pass ahead / a miss or a receding one."""
    approaching = loom < 0.0
    near = (geo.slow_miss < config.threat_miss) | (2.0 * geo.miss_time < config.threat_ttc)
    on = approaching & (geo.time_to_cpa <= config.engage_ttc) & near
    k = config.release_margin
    clear = ((geo.slow_miss >= k * config.threat_miss)
             & (2.0 * geo.miss_time >= k * config.threat_ttc))
    off = ~approaching | clear | (geo.time_to_cpa > config.release_ttc)
    return on, off


def _engagement(config: ControllerConfig, params: AvoidanceParams, state: ControllerState,
                loom: np.ndarray, t: np.ndarray, geo: ThreatGeometry | None = None,
                rel: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(engaged, release_since, threat_since) from the measurement, before freshness/enable."""
    rule = config.engagement
    threat_since = state.threat_since
    if rule is Engagement.ALWAYS:
        return np.ones_like(state.engaged), state.release_since, threat_since
    if rule is Engagement.THREAT:
        on, off = _threat(config, loom, geo, rel)
        # Engage only once the condition has held engage_hold seconds (noise dips).
        held = state.threat_since if state.threat_since is not None else np.full_like(t, np.inf)
        threat_since = np.where(on & ~state.engaged, np.minimum(held, t), np.inf)
        on = on & (t - threat_since >= config.engage_hold - _TIMER_SLACK)
    elif rule is Engagement.APPROACHING:
        on = loom < 0.0
        off = ~on
    elif rule is Engagement.CONFLICT:
        on = loom <= -params.beta / params.gamma
        off = ~on
    else:
        on = loom <= -1.0 / config.engage_ttc
        off = loom > -1.0 / config.release_ttc
    # Release is debounced: the release condition must hold for release_hold seconds. The
    # threat rule's timers allow _TIMER_SLACK, so that the rounding of times (the nodes' stamps
    # in nanoseconds, the simulators' k dt) cannot move a release by one step.
    slack = _TIMER_SLACK if rule is Engagement.THREAT else 0.0
    since = np.where(state.engaged & off, np.minimum(state.release_since, t), np.inf)
    release = off & (t - since >= config.release_hold - slack)
    engaged = np.where(state.engaged, ~release, on)
    return engaged, np.where(engaged, since, np.inf), threat_since


def controller_step(config: ControllerConfig, params: AvoidanceParams, state: ControllerState,
                    inputs: ControlInputs) -> tuple[ControllerState, ControlOutput]:
    """Advance the controller one step: ingest a measurement, decide, command.

    Args:
        config: Controller tuning.
        params: Law parameters of eq. ``ca_control``.
        state: Memory from the previous step (see :func:`initial_state`).
        inputs: This step's inputs.

    Returns:
        The new memory and the command.
    """
    new = np.asarray(inputs.new_measurement, dtype=bool)
    has = state.has_measurement | new
    stamp = np.where(new, inputs.stamp, state.stamp)
    loom = np.where(new, inputs.loom, state.loom)
    los = np.where(new, inputs.los, state.los)
    los_rate = np.where(new, inputs.los_rate, state.los_rate)
    t = np.asarray(inputs.t, dtype=float)
    fresh = has & (t - stamp <= config.perception_timeout)
    heading = np.asarray(inputs.heading, dtype=float)
    rel = np.asarray(wrap_angle(heading - los), dtype=float)         # x5 - x2
    raw = np.where(rel >= 0.0, 1.0, -1.0)                            # alpha_0 as printed
    enabled = np.asarray(inputs.enabled, dtype=bool)

    escape = config.side_rule is SideRule.ESCAPE
    released = state.released_at if state.released_at is not None else np.full_like(t, -np.inf)
    geo = None
    smooth_loom, smooth_rate = state.smooth_loom, state.smooth_los_rate
    if config.engagement is Engagement.THREAT:
        # First-order low-pass of loom and LOS rate over the measurement stamps (the first
        # measurement initialises it): the threat quantities divide by w^2 and amplify noise.
        if smooth_loom is None or smooth_rate is None:
            smooth_loom, smooth_rate = np.zeros_like(loom), np.zeros_like(los_rate)
        with np.errstate(invalid='ignore', over='ignore'):
            gap = np.where(state.has_measurement, stamp - state.stamp, np.inf)
            gain = np.where(new, -np.expm1(-np.maximum(gap, 0.0) / config.threat_filter)
                            if config.threat_filter > 0.0 else 1.0, 0.0)
        gain = np.where(new & ~state.has_measurement, 1.0, gain)
        smooth_loom = np.minimum(smooth_loom + gain * (loom - smooth_loom), 0.0)
        smooth_rate = smooth_rate + gain * (los_rate - smooth_rate)
        geo = threat_geometry(smooth_loom, smooth_rate, rel, inputs.speed)
    # Engagement is decided on measurements only; without fresh perception it is kept, so the
    # stale-perception stop below can act while engaged.
    decided, since, threat_since = _engagement(config, params, state, loom, t, geo, rel)
    if threat_since is not None and state.threat_since is not None:
        threat_since = np.where(fresh, threat_since, state.threat_since)
    engaged = np.where(fresh, decided, state.engaged) & has & enabled
    release_since = np.where(fresh & engaged, since, np.where(engaged, state.release_since,
                                                              np.inf))
    starting = engaged & ~state.engaged
    if escape:
        # Chosen at engagement (core.threat.escape_side) and held; re-chosen only when the LOS
        # turns against it faster than side_flip_rate (the obstacle changed course). An
        # engagement within side_memory of a release keeps the side held before it.
        rate = los_rate if smooth_rate is None else smooth_rate
        chosen = escape_side(rate, rel, rate_threshold=config.side_rate,
                             angle_threshold=config.side_angle)
        against = (rate * state.side) > config.side_flip_rate
        since = t - released   # a clock that went back (a bag replayed in a loop): not recent
        recent = starting & (since >= 0.0) & (since <= config.side_memory) & ~against
        side = np.where((starting & ~recent) | (engaged & against), chosen, state.side)
        alpha_0 = side
    elif config.side_rule is SideRule.HOLD:
        # The side is kept through psi = lambda (|rel| small), where the raw sign chatters;
        # it follows the raw sign through |rel| = pi, where alpha_0 has faded to 0 anyway.
        side = np.where(starting | (engaged & (raw != state.side) & (np.abs(rel) >= np.pi / 2)),
                        raw, state.side)
        alpha_0 = side
        if config.side_fade > 0.0:
            alpha_0 = side * clip((np.pi - np.abs(rel)) / config.side_fade, 0.0, 1.0)
    else:
        side = raw
        alpha_0 = raw
    u_tr = np.asarray(inputs.u_tr, dtype=float)
    v_tr = np.asarray(inputs.v_tr, dtype=float)
    if escape:
        # Turn to the escape heading lambda + alpha_0 (pi/2 + phi); u_ca is what that adds to
        # the tracking command, so u_tr + u_ca is the turn toward it.
        # With escape_cone > 0 any heading up to escape_cone short of it (toward the LOS
        # normal) is accepted, and inside that band the robot keeps tracking its mission.
        # With rear_angle > 0 headings from the escape heading up to rear_angle short of
        # straight away are accepted too (an obstacle behind: keep moving on, off its course).
        hi = 0.5 * np.pi + config.escape_angle
        top = max(hi, np.pi - config.rear_angle) if config.rear_angle > 0.0 else hi
        a = side * rel                                    # heading off the LOS, escape side
        target = clip(a, hi - config.escape_cone, top)
        goal = los + side * target
        band = (config.escape_cone > 0.0) | (config.rear_angle > 0.0)
        inside = (a >= hi - config.escape_cone) & (a <= top) & band
        if inputs.others_weight is not None:
            # Other threats: the heading that respects every threat's arc (core.multi_escape).
            own = (urgency(geo.time_to_cpa) if geo is not None else np.ones_like(los))
            own = np.where(loom < 0.0, own, 0.0)
            goal, moved = combined_goal(
                goal, np.concatenate([np.asarray(los, dtype=float)[..., None],
                                      np.asarray(inputs.others_los, dtype=float)], axis=-1),
                np.concatenate([np.asarray(side, dtype=float)[..., None],
                                np.asarray(inputs.others_side, dtype=float)], axis=-1),
                np.concatenate([np.asarray(own, dtype=float)[..., None],
                                np.asarray(inputs.others_weight, dtype=float)], axis=-1), hi)
            inside = inside & ~moved
        turn = config.escape_gain * np.asarray(wrap_angle(goal - heading), dtype=float)
        u_ca = np.where(engaged, np.where(inside, 0.0, turn - u_tr), 0.0)
    else:
        magnitude = _magnitude(params, rel, loom, los_rate, inputs.speed, inputs.accel)
        u_ca = np.where(engaged, alpha_0 * magnitude + los_rate, 0.0)
    u_sum = u_tr + u_ca
    limit = config.turn_rate_limit
    omega = np.where(engaged, clip(u_sum, -limit, limit), u_tr)
    saturated = engaged & (np.abs(u_sum) > limit)
    v = v_tr
    if config.speed_policy is not SpeedPolicy.TRACKING:
        # MAX: flee at V_r,max; ADAPTIVE: V_r,min while the robot heads toward the obstacle's
        # side of the LOS normal (let it pass, turn tight), V_r,max otherwise. Either is
        # reached within the acceleration bound the theorem assumes.
        # WIDEN: the robot's velocity across the LOS, V sin(psi - lambda), moves lambda_dot by
        # -V sin(psi - lambda) / rho: faster widens the miss toward the escape side while it
        # moves to that side, slower while it still moves to the other (the turn through the
        # LOS to pass behind a crossing obstacle: let it pass ahead).
        goal = params.v_r_max
        if config.speed_policy is SpeedPolicy.ADAPTIVE:
            goal = np.where(np.cos(rel) > 0.0, params.v_r_min, params.v_r_max)
        elif config.speed_policy is SpeedPolicy.WIDEN:
            goal = np.where(side * np.sin(rel) < 0.0, params.v_r_min, params.v_r_max)
        v_prev = np.asarray(inputs.v_prev, dtype=float)
        step = params.a_r_max * inputs.dt
        v_flee = clip(v_prev + clip(goal - v_prev, -step, step),
                       params.v_r_min, params.v_r_max)
        v = np.where(engaged, v_flee, v_tr)

    mode = np.where(engaged, int(Mode.AVOIDING), int(Mode.TRACKING))
    mode = np.where(~enabled, int(Mode.TRACKING_AVOIDANCE_DISABLED), mode)
    stale_perception = engaged & ~fresh
    stale_odometry = np.asarray(inputs.odometry_age, dtype=float) > config.odometry_timeout
    estop = np.asarray(inputs.estop, dtype=bool)
    mode = np.where(stale_perception, int(Mode.STOP_STALE_PERCEPTION), mode)
    mode = np.where(stale_odometry, int(Mode.STOP_STALE_ODOMETRY), mode)
    mode = np.where(estop, int(Mode.STOP_ESTOP), mode)
    stop = stale_perception | stale_odometry | estop
    # A non-finite command never leaves this function: it becomes a stop.
    bad = ~(np.isfinite(v) & np.isfinite(omega))
    mode = np.where(bad & ~estop, int(Mode.STOP_INVALID_INPUT), mode)
    stop = stop | bad
    v = np.where(stop, 0.0, v)
    omega = np.where(stop, 0.0, omega)
    u_ca = np.where(np.isfinite(u_ca), u_ca, 0.0)

    new_state = ControllerState(engaged=engaged, side=side, release_since=release_since,
                                has_measurement=has, stamp=stamp,
                                loom=loom, los=los, los_rate=los_rate,
                                smooth_loom=smooth_loom, smooth_los_rate=smooth_rate,
                                threat_since=threat_since,
                                released_at=np.where(state.engaged & ~engaged, t, released))
    shape = np.broadcast_shapes(np.shape(v), np.shape(omega), np.shape(u_ca), np.shape(u_tr),
                                np.shape(engaged), np.shape(saturated), np.shape(mode))
    output = ControlOutput(
        v=fit(v, shape, float), omega=fit(omega, shape, float), u_ca=fit(u_ca, shape, float),
        u_tr=fit(u_tr, shape, float), engaged=fit(engaged, shape, bool),
        saturated=fit(saturated, shape, bool), mode=fit(mode, shape, np.int8))
    return new_state, output
