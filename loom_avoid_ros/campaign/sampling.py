"""Each encounter's seed, swept parameters and scenario (what a counterexample YAML holds)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.batch import BatchSpec
from ..core.controller import ControllerConfig
from ..core.encounters import encounter_mapping
from ..core.scenario import scenario_from_mapping
from . import FAMILIES
from .settings import CampaignSettings, Law, controller_dict

__all__ = ['ANGLE_RANGES', 'OVERTAKE_MARGIN', 'Swept', 'encounter_seed', 'sample_encounter',
           'encounter_mapping_for', 'build_spec']

ANGLE_RANGES = {
    'head-on': (180.0, 180.0), 'crossing': (15.0, 165.0), 'overtaking': (0.0, 0.0),
    'zig-zag': (90.0, 180.0), 'pursuit': (0.0, 180.0), 'random': (0.0, 180.0),
}
"""Swept |approach angle| per family [deg] (180: head-on, 90: from the side, 0: from behind);
the side (left or right) is drawn too."""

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


def encounter_seed(seed: int, family: str, index: int) -> int:
    """The seed of encounter ``index`` of ``family`` in the campaign ``seed`` (a uint32)."""
    sequence = np.random.SeedSequence(seed, spawn_key=(FAMILIES.index(family), index))
    return int(sequence.generate_state(1, np.uint32)[0])


def sample_encounter(family: str, seed: int, settings: CampaignSettings,
                     v_o_max: float) -> Swept:
    """The swept parameters of one encounter, drawn from its own ``seed``.

    Speed in [speed_min, V_o,max] [m/s], |angle| in the family's range, miss in
    [-miss_max, miss_max] [m], conflict time in the settings' range [s] -- later where needed
    to start ``start_range_min`` away (at most 3/4 of the run).
    """
    u = np.random.default_rng(seed).random(5)
    lo, hi = ANGLE_RANGES[family]
    side = 1.0 if u[1] < 0.5 else -1.0
    t_lo, t_hi = settings.t_conflict
    v_lo = settings.speed_min
    if family == 'overtaking':  # an overtaking obstacle is faster than the mission
        v_lo = max(v_lo, settings.mission_speed + OVERTAKE_MARGIN)
    speed = v_lo + u[0] * (max(v_o_max, v_lo) - v_lo)
    angle = side * math.radians(lo + u[2] * (hi - lo))
    miss = settings.miss_max * (2.0 * u[3] - 1.0)
    t_conflict = t_lo + u[4] * (t_hi - t_lo)
    # The obstacle starts at t_c (mission + V_o u) + miss (-u_y, u_x), with u the unit vector
    # toward where it comes from (see core.encounters): solve |start| = start_range_min.
    ux, uy = -math.cos(angle), math.sin(angle)
    ax, ay = settings.mission_speed + speed * ux, speed * uy
    bx, by = -miss * uy, miss * ux
    qa, qb = ax * ax + ay * ay, ax * bx + ay * by
    qc = bx * bx + by * by - settings.start_range_min ** 2
    disc = qb * qb - qa * qc
    if qa > 0.0 and disc > 0.0:
        t_conflict = max(t_conflict, (-qb + math.sqrt(disc)) / qa)
    return Swept(float(speed), float(angle), float(miss),
                 float(min(t_conflict, 0.75 * settings.duration)))


def encounter_mapping_for(family: str, seed: int, settings: CampaignSettings, law: Law,
                          controller: ControllerConfig | None = None, *,
                          control_rate: float | None = None,
                          robot_limits: Mapping[str, float] | None = None) -> dict[str, Any]:
    """The scenario mapping of a campaign encounter (what a counterexample YAML holds)."""
    swept = sample_encounter(family, seed, settings, law.params.v_o_max)
    return encounter_mapping(
        family, speed=swept.speed, angle=swept.angle, miss=swept.miss, seed=seed,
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
