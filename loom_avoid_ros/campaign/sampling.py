"""Each encounter's seed, swept parameters and scenario (what a counterexample YAML holds)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.batch import BatchSpec
from ..core.controller import ControllerConfig
from ..core.encounters import aim_offset, encounter_mapping
from ..core.params import AvoidanceParams
from ..core.scenario import scenario_from_mapping
from . import ALL_FAMILIES, HARMLESS_FAMILIES, MULTI_FAMILIES
from .settings import CampaignSettings, Law, controller_dict

__all__ = ['ANGLE_RANGES', 'MISS_RANGES', 'OVERTAKE_MARGIN', 'HARMLESS_MARGIN', 'TRACKING_LAG',
           'start_far_enough',
           'Swept',
           'encounter_seed', 'sample_encounter', 'harmless_miss', 'encounter_mapping_for',
           'swept_mapping', 'build_spec']

ANGLE_RANGES = {
    'head-on': (180.0, 180.0), 'crossing': (15.0, 165.0), 'overtaking': (0.0, 0.0),
    'zig-zag': (90.0, 180.0), 'pursuit': (0.0, 180.0), 'random': (0.0, 180.0),
    'near-miss': (0.0, 180.0), 'passing': (0.0, 180.0),
    'crowd': (0.0, 180.0), 'pair': (30.0, 150.0),
}
"""Swept |approach angle| per family [deg] (180: head-on, 90: from the side, 0: from behind);
the side (left or right) is drawn too. Passing draws one of the two ends: 0 (the robot's way)
or 180 (the opposite way). Crowd and pair: the first obstacle's (see ``multi_families``)."""

MISS_RANGES = {'near-miss': (1.0, 3.0), 'passing': (0.8, 2.5)}
"""|Closest approach without avoidance| [m] of the harmless families, drawn on either side
(the other families sweep the aim offset in [-miss_max, miss_max])."""

HARMLESS_MARGIN = 1.25
"""A harmless encounter's closest approach is at least this times the smallest that keeps the
uncontrolled robot out of T (:func:`harmless_miss`)."""

TRACKING_LAG = 0.3
"""How far the uncontrolled robot may fall behind its nominal position on the mission [m].

The tracking law first slows a robot that starts on its virtual target, which then settles
0.27 m behind it with the paper's tracking gains (a test checks the bound); the encounters
are aimed at the nominal position, so this shifts the closest approach of the harmless
families by up to that much along the path."""


def encounter_seed(seed: int, family: str, index: int) -> int:
    """The seed of encounter ``index`` of ``family`` in the campaign ``seed`` (a uint32)."""
    sequence = np.random.SeedSequence(seed, spawn_key=(ALL_FAMILIES.index(family), index))
    return int(sequence.generate_state(1, np.uint32)[0])


OVERTAKE_MARGIN = 0.2
"""Overtaking obstacles are at least this much faster than the mission [m/s]."""


@dataclass(frozen=True)
class Swept:
    """The swept parameters of one encounter.

    Attributes:
        speed: Obstacle speed [m/s].
        angle: Approach angle [rad], signed (+: from the left).
        miss: Aim offset [m].
        t_conflict: Conflict time [s].
    """

    speed: float
    angle: float
    miss: float
    t_conflict: float


def harmless_miss(params: AvoidanceParams, wx: float, wy: float) -> float:
    """Smallest aim offset [m] of a straight passage that keeps the uncontrolled robot out of T.

    Along a straight relative path with closest approach d at relative speed w the loom peaks
    at -w / (2 d) (at rho = sqrt(2) d), so the robot stays out of
    T = {rho <= r} U {loom <= -1/tau_safe} iff d > r and d > w tau_safe / 2. This returns
    :data:`HARMLESS_MARGIN` times the larger bound plus what :data:`TRACKING_LAG` can take off
    the closest approach (its component across the relative velocity (wx, wy) [m/s]).
    """
    w = math.hypot(wx, wy)
    lag = TRACKING_LAG * abs(wy) / w if w > 0.0 else TRACKING_LAG
    return HARMLESS_MARGIN * max(params.r, 0.5 * w * params.tau_safe) + lag


def sample_encounter(family: str, seed: int, settings: CampaignSettings,
                     params: AvoidanceParams) -> Swept:
    """The swept parameters of one encounter, drawn from its own ``seed``.

    Speed in [speed_min, V_o,max] [m/s], |angle| in the family's range, miss in
    [-miss_max, miss_max] [m] (harmless families: |miss| in :data:`MISS_RANGES`, raised to
    :func:`harmless_miss` where needed), conflict time in the settings' range [s] -- later
    where needed to start ``start_range_min`` away (at most 3/4 of the run).
    """
    if family in MULTI_FAMILIES:   # the first obstacle's (all of them: multi_families)
        from .multi_families import sample_obstacles
        return sample_obstacles(family, seed, settings, params)[0]
    harmless = family in HARMLESS_FAMILIES
    u = np.random.default_rng(seed).random(6 if harmless else 5)
    lo, hi = ANGLE_RANGES[family]
    side = 1.0 if u[1] < 0.5 else -1.0
    t_lo, t_hi = settings.t_conflict
    v_lo = settings.speed_min
    if family == 'overtaking':  # an overtaking obstacle is faster than the mission
        v_lo = max(v_lo, settings.mission_speed + OVERTAKE_MARGIN)
    speed = v_lo + u[0] * (max(params.v_o_max, v_lo) - v_lo)
    if family == 'passing':
        angle = 0.0 if u[2] < 0.5 else math.pi
    else:
        angle = side * math.radians(lo + u[2] * (hi - lo))
    if harmless:
        m_lo, m_hi = MISS_RANGES[family]
        ux, uy = -math.cos(angle), math.sin(angle)
        w = (-speed * ux - settings.mission_speed, -speed * uy)  # relative velocity [m/s]
        miss = max(m_lo + u[3] * (m_hi - m_lo), harmless_miss(params, *w))
        miss = miss if u[5] < 0.5 else -miss
    else:
        miss = settings.miss_max * (2.0 * u[3] - 1.0)
    t_conflict = t_lo + u[4] * (t_hi - t_lo)
    return Swept(float(speed), float(angle), float(miss),
                 start_far_enough(family, speed, angle, miss, t_conflict, settings))


def start_far_enough(family: str, speed: float, angle: float, miss: float, t_conflict: float,
                     settings: CampaignSettings) -> float:
    """The conflict time [s], raised where needed to start ``start_range_min`` away.

    At most 3/4 of the run.
    """
    # The obstacle starts at t_c (mission + V_o u) + b, with u the unit vector toward where it
    # comes from and b the aim offset (see core.encounters): solve |start| = start_range_min.
    ux, uy = -math.cos(angle), math.sin(angle)
    ax, ay = settings.mission_speed + speed * ux, speed * uy
    bx, by = aim_offset(family, speed=speed, angle=angle, miss=miss,
                        mission_speed=settings.mission_speed)
    qa, qb = ax * ax + ay * ay, ax * bx + ay * by
    qc = bx * bx + by * by - settings.start_range_min ** 2
    disc = qb * qb - qa * qc
    if qa > 0.0 and disc > 0.0:
        t_conflict = max(t_conflict, (-qb + math.sqrt(disc)) / qa)
    return float(min(t_conflict, 0.75 * settings.duration))


def encounter_mapping_for(family: str, seed: int, settings: CampaignSettings, law: Law,
                          controller: ControllerConfig | None = None, *,
                          control_rate: float | None = None,
                          robot_limits: Mapping[str, float] | None = None) -> dict[str, Any]:
    """The scenario mapping of a campaign encounter (what a counterexample YAML holds)."""
    if family in MULTI_FAMILIES:
        from .multi_families import multi_mapping
        return multi_mapping(family, seed, settings, law, controller, control_rate=control_rate,
                             robot_limits=robot_limits)
    swept = sample_encounter(family, seed, settings, law.params)
    return swept_mapping(family, swept, seed, settings, law, controller,
                         control_rate=control_rate, robot_limits=robot_limits)


def swept_mapping(geometry: str, swept: Swept, seed: int, settings: CampaignSettings, law: Law,
                  controller: ControllerConfig | None = None, *,
                  control_rate: float | None = None,
                  robot_limits: Mapping[str, float] | None = None) -> dict[str, Any]:
    """The scenario mapping of one obstacle's swept parameters with the campaign's settings.

    Args:
        geometry: The encounter geometry (a family's, as ``encounter_mapping`` takes it).
        swept: The obstacle's speed, angle, aim offset and conflict time.
        seed: The encounter's seed.
        settings: The campaign settings (duration, mission speed, rate, perception).
        law: The law (parameters, controller and tracking gains).
        controller: The controller, if not the law's.
        control_rate: The control rate [Hz], if not the settings'.
        robot_limits: The robot's limits, if any.

    Returns:
        The mapping :func:`~loom_avoid_ros.core.encounters.encounter_mapping` builds.
    """
    return encounter_mapping(
        geometry, speed=swept.speed, angle=swept.angle, miss=swept.miss, seed=seed,
        duration=settings.duration, t_conflict=swept.t_conflict,
        mission_speed=settings.mission_speed,
        control_rate=control_rate or settings.control_rate,
        perception=dict(settings.perception) or None, params=law.params.as_dict(),
        controller=controller_dict(controller or law.controller),
        turn_rate=law.params.psi_dot_o_max,
        tracking={'k_heading': law.tracking.k_heading, 'k_speed': law.tracking.k_speed},
        robot_limits=dict(robot_limits) if robot_limits else None)


def build_spec(family: str, seeds: Sequence[int], settings: CampaignSettings, law: Law,
               **kw: Any) -> BatchSpec:
    """The batch of a family's encounters (``kw`` as :func:`encounter_mapping_for`)."""
    return BatchSpec.from_scenarios([
        scenario_from_mapping(encounter_mapping_for(family, s, settings, law, **kw),
                              f'{family} seed {s}') for s in seeds])
