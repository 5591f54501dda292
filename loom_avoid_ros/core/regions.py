"""The paper's regions T, A and Omega_A (Sections IV-V), evaluated on true states.

These use the range, so they are for analysis only (campaigns, tests), never for control.

The conflict region. Section IV defines it abstractly: for a closed set Delta_A with
A subset Delta_A subset X, Omega_A = Delta_A minus A, and the avoidance argument (Leitmann) shows
V-dot >= 0 on Omega_A. Section V then prints Omega_A directly as a box in (x1, 1/x4),

    Omega_A = {-1/(tau_safe + Delta_t) < x1 <= -beta/gamma,  r + (x6 + V_o,max) Delta_t < 1/x4
               <= omega},

without naming Delta_A. Read exactly, that box is (outside A) and (x1 <= -beta/gamma) and
(rho <= omega): it equals Delta_A minus A for Delta_A = A U B with B = {x1 <= -beta/gamma,
1/x4 <= omega} (:func:`in_conflict_box`). That Delta_A does not contain A in its interior:
A's boundary where the approach is slow (x1 > -beta/gamma, time-to-collision above
gamma/beta ~ 1 s with the paper's gains) or where rho > omega touches neither B nor Omega_A,
so a trajectory can enter A there without ever crossing Omega_A, where the proof's
inequalities hold (:func:`enters_avoidance_set_outside_conflict_region`). The box is also
empty in x1 when the robot heads straight at the obstacle (|x5 - x2| = 0: the interval
(-1/(tau_safe + pi/beta), -beta/gamma] is empty since gamma = tau_safe beta + pi).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .angles import wrap_angle
from .params import AvoidanceParams

__all__ = ['in_anti_target', 'in_avoidance_set', 'in_conflict_box', 'in_conflict_region',
           'enters_avoidance_set_outside_conflict_region']


def in_anti_target(params: AvoidanceParams, *, rho: ArrayLike, loom: ArrayLike) -> np.ndarray:
    """T = {x1 <= -1/tau_safe} U {rho <= r}."""
    return (np.asarray(loom) <= -1.0 / params.tau_safe) | (np.asarray(rho) <= params.r)


def in_avoidance_set(params: AvoidanceParams, *, rho: ArrayLike, loom: ArrayLike,
                     heading: ArrayLike, los: ArrayLike, speed: ArrayLike) -> np.ndarray:
    """A = {x1 <= -1/(tau_safe + Delta_t)} U {rho <= r + (x6 + V_o,max) Delta_t}.

    Delta_t(x) = (pi - |x5 - x2|) / beta. The theorem applies to encounters that start
    outside A.
    """
    a1, a2 = _avoidance_parts(params, rho=rho, loom=loom, heading=heading, los=los,
                              speed=speed)
    return a1 | a2


def _delta_t(params: AvoidanceParams, heading: ArrayLike, los: ArrayLike) -> np.ndarray:
    """Delta_t(x) = (pi - |x5 - x2|) / beta [s], with x5 - x2 wrapped to (-pi, pi]."""
    rel = np.abs(np.asarray(wrap_angle(np.subtract(heading, los))))
    return (math.pi - rel) / params.beta


def _avoidance_parts(params: AvoidanceParams, *, rho: ArrayLike, loom: ArrayLike,
                     heading: ArrayLike, los: ArrayLike, speed: ArrayLike
                     ) -> tuple[np.ndarray, np.ndarray]:
    delta_t = _delta_t(params, heading, los)
    a1 = np.asarray(loom) <= -1.0 / (params.tau_safe + delta_t)
    a2 = np.asarray(rho) <= params.r + (np.asarray(speed) + params.v_o_max) * delta_t
    return a1, a2


def in_conflict_box(params: AvoidanceParams, *, rho: ArrayLike, loom: ArrayLike) -> np.ndarray:
    """B = {x1 <= -beta/gamma} and {1/x4 <= omega}: the box the printed Omega_A cuts A out of.

    ``loom`` may be the signed x1 = rho_dot/rho or the measurable min(x1, 0): the threshold
    -beta/gamma is negative, so both give the same set.
    """
    return ((np.asarray(loom) <= -params.beta / params.gamma)
            & (np.asarray(rho) <= params.omega))


def in_conflict_region(params: AvoidanceParams, *, rho: ArrayLike, loom: ArrayLike,
                       heading: ArrayLike, los: ArrayLike, speed: ArrayLike) -> np.ndarray:
    """The conflict region Omega_A exactly as printed (Section V; module docstring).

    -1/(tau_safe + Delta_t) < x1 <= -beta/gamma and r + (x6 + V_o,max) Delta_t < 1/x4 <= omega,
    i.e. Delta_A minus A with Delta_A = A U :func:`in_conflict_box`.
    """
    delta_t = _delta_t(params, heading, los)
    x1, inv_x4 = np.asarray(loom), np.asarray(rho)
    loom_band = (-1.0 / (params.tau_safe + delta_t) < x1) & (x1 <= -params.beta / params.gamma)
    range_band = ((params.r + (np.asarray(speed) + params.v_o_max) * delta_t < inv_x4)
                  & (inv_x4 <= params.omega))
    return loom_band & range_band


def enters_avoidance_set_outside_conflict_region(
        params: AvoidanceParams, *, rho: ArrayLike, loom: ArrayLike, heading: ArrayLike,
        los: ArrayLike, speed: ArrayLike) -> np.ndarray:
    """Steps k of a sampled trajectory where it enters A from a state not in Omega_A.

    Per step: in A at k, outside A at k - 1, and not in Omega_A at k - 1 (step 0 is False).
    Where this is true the theorem's argument (V-dot >= 0 on Omega_A) says nothing about the
    entry.
    """
    inside = in_avoidance_set(params, rho=rho, loom=loom, heading=heading, los=los,
                              speed=speed)
    conflict = in_conflict_region(params, rho=rho, loom=loom, heading=heading, los=los,
                                  speed=speed)
    out = np.zeros(np.shape(inside), dtype=bool)
    out[1:] = inside[1:] & ~inside[:-1] & ~conflict[:-1]
    return out
