"""Encounter families with several obstacles: ``crowd`` and ``pair``.

Each obstacle is a constant-velocity obstacle placed as a single-obstacle ``crossing``
encounter places its one (``core.encounters.encounter_mapping``: it reaches the robot's nominal
position, offset by its aim offset, at its own conflict time, and starts at least
``start_range_min`` away), so one encounter is the superposition of several single threats:

* ``crowd``: 2 to 5 obstacles, each from a uniformly random direction (any approach angle), at
  a speed in [speed_min, V_o,max], aimed in [-miss_max, miss_max], with its own conflict time
  in the settings' range;
* ``pair``: two simultaneous threats from opposite sides: the first from the left (approach
  angle 30 to 150 deg), the second from the right (-30 to -150 deg), conflict times at most
  0.5 s apart (both moved later by the same amount where one must start farther away).

Harm and T entry are as for one obstacle, over all obstacles (``BatchSummary``): no avoidance
harmless means it stays outside T with respect to every obstacle.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..core.controller import ControllerConfig
from ..core.params import AvoidanceParams
from .sampling import Swept, start_far_enough, swept_mapping
from .settings import CampaignSettings, Law

__all__ = ['CROWD_SIZE', 'PAIR_ANGLES', 'PAIR_SPREAD', 'sample_obstacles', 'multi_mapping']

CROWD_SIZE = (2, 5)
"""Smallest and largest number of obstacles of a crowd encounter."""
PAIR_ANGLES = (30.0, 150.0)
"""|Approach angle| of each obstacle of a pair [deg] (the first +, from the left; the second
-, from the right)."""
PAIR_SPREAD = 0.5
"""Largest difference between the conflict times of a pair [s] (before the start-range raise)."""

_GEOMETRY = 'crossing'   # the single-obstacle family whose placement each obstacle follows


def _speed(u: float, settings: CampaignSettings, params: AvoidanceParams) -> float:
    v_lo = settings.speed_min
    return v_lo + u * (max(params.v_o_max, v_lo) - v_lo)


def sample_obstacles(family: str, seed: int, settings: CampaignSettings,
                     params: AvoidanceParams) -> list[Swept]:
    """The swept parameters of every obstacle of one encounter, drawn from its ``seed``."""
    rng = np.random.default_rng(seed)
    t_lo, t_hi = settings.t_conflict
    out = []
    if family == 'crowd':
        lo, hi = CROWD_SIZE
        count = lo + int(rng.integers(0, hi - lo + 1))
        for u in rng.random((count, 4)):
            speed = _speed(float(u[0]), settings, params)
            angle = math.pi * (2.0 * float(u[1]) - 1.0)
            miss = settings.miss_max * (2.0 * float(u[2]) - 1.0)
            t_c = t_lo + float(u[3]) * (t_hi - t_lo)
            out.append((speed, angle, miss, t_c))
    elif family == 'pair':
        u = rng.random(7)
        t_c = t_lo + float(u[0]) * (t_hi - t_lo)
        a_lo, a_hi = PAIR_ANGLES
        for j, sign in enumerate((1.0, -1.0)):
            speed = _speed(float(u[1 + 3 * j]), settings, params)
            angle = sign * math.radians(a_lo + float(u[2 + 3 * j]) * (a_hi - a_lo))
            miss = settings.miss_max * (2.0 * float(u[3 + 3 * j]) - 1.0)
            out.append((speed, angle, miss, t_c + j * PAIR_SPREAD * (2.0 * float(u[0]) - 1.0)))
    else:
        raise ValueError(f'not a multi-obstacle family: {family!r}')
    out = [(v, a, m, min(max(t, t_lo), t_hi)) for v, a, m, t in out]
    raised = [start_far_enough(_GEOMETRY, v, a, m, t, settings) for v, a, m, t in out]
    if family == 'pair':   # later by the same amount: the threats stay simultaneous
        shift = max(r - t for r, (_, _, _, t) in zip(raised, out))
        raised = [start_far_enough(_GEOMETRY, v, a, m, t + shift, settings)
                  for v, a, m, t in out]
    return [Swept(float(v), float(a), float(m), r) for (v, a, m, _), r in zip(out, raised)]


def multi_mapping(family: str, seed: int, settings: CampaignSettings, law: Law,
                  controller: ControllerConfig | None = None, *,
                  control_rate: float | None = None,
                  robot_limits: Mapping[str, float] | None = None) -> dict[str, Any]:
    """The scenario mapping (an ``obstacles:`` list) of a multi-obstacle campaign encounter."""
    obstacles = []
    mapping: dict[str, Any] = {}
    swept = sample_obstacles(family, seed, settings, law.params)
    for j, s in enumerate(swept):
        one = swept_mapping(_GEOMETRY, s, seed, settings, law, controller,
                            control_rate=control_rate, robot_limits=robot_limits)
        obstacles.append({'name': f'o{j + 1}', **one.pop('obstacle')})
        if j == 0:
            mapping = one
    mapping['obstacles'] = obstacles
    mapping['name'] = f'{family}_{len(swept)}obstacles_s{seed}'
    mapping['description'] = (f'{family} encounter: {len(swept)} obstacles, ' + '; '.join(
        f'{s.speed:.2f} m/s from {math.degrees(s.angle):.0f} deg aimed {s.miss:+.2f} m off '
        f'at {s.t_conflict:.1f} s' for s in swept) + '.')
    return mapping
