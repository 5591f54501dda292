"""The paper's anti-target set T and avoidance set A (Section V), evaluated on true states.

These use the range, so they are for analysis only (campaigns, tests), never for control.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .angles import wrap_angle
from .params import AvoidanceParams

__all__ = ['in_anti_target', 'in_avoidance_set']


def in_anti_target(params: AvoidanceParams, *, rho: ArrayLike, loom: ArrayLike) -> np.ndarray:
    """T = {x1 <= -1/tau_safe} U {rho <= r}."""
    return (np.asarray(loom) <= -1.0 / params.tau_safe) | (np.asarray(rho) <= params.r)


def in_avoidance_set(params: AvoidanceParams, *, rho: ArrayLike, loom: ArrayLike,
                     heading: ArrayLike, los: ArrayLike, speed: ArrayLike) -> np.ndarray:
    """A = {x1 <= -1/(tau_safe + Delta_t)} U {rho <= r + (x6 + V_o,max) Delta_t}.

    Delta_t(x) = (pi - |x5 - x2|) / beta. The theorem applies to encounters that start
    outside A.
    """
    rel = np.abs(np.asarray(wrap_angle(np.subtract(heading, los))))
    delta_t = (math.pi - rel) / params.beta
    a1 = np.asarray(loom) <= -1.0 / (params.tau_safe + delta_t)
    a2 = np.asarray(rho) <= params.r + (np.asarray(speed) + params.v_o_max) * delta_t
    return a1 | a2
