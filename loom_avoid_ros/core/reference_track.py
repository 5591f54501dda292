"""A bounded-random obstacle's track at every step, vectorised over time, bit for bit.

``reference_lean.track_columns`` steps a non-reactive obstacle model step by step: ~60 numpy
calls per step on (n,) arrays. A :class:`~.obstacles.BoundedRandomBatch` step
(``obstacles._advance``) is mostly a function of the time alone -- the draw index, whether it
moves, the target speed and the clipped turn rate -- and of two short recurrences: the speed
slews toward its target (``old + clip(target - old, -a dt, a dt)``) and the heading turns
(``wrap_angle(heading + rate dt)``). :func:`random_columns` runs only those recurrences step
by step and every other operation of the step once over the (steps, n) arrays, the same
elementwise operations on the same numbers; the positions are the running sums of the step's
increments (``np.add.accumulate`` adds in step order, as the loop does), so the same bits
(``test_reference_shared.py::test_the_vectorised_random_track_is_the_stepped_one`` compares
it with the stepped model).
"""

from __future__ import annotations

import numpy as np

from .angles import wrap_angle
from .obstacles import BoundedRandomBatch, ObstacleState

__all__ = ['random_columns']


def random_columns(steps: int, n: int, dt: float, state: ObstacleState,
                   model: BoundedRandomBatch) -> list[np.ndarray]:
    """``track_columns``' x, y, heading, speed, vx, vy, turn rate, accel, cos and sin of heading.

    Args:
        steps: Steps of the run.
        n: Encounters (columns).
        dt: Control period [s].
        state: The obstacles' states at step 0.
        model: Their model.
    """
    def first(value: object) -> np.ndarray:
        return np.broadcast_to(np.asarray(value, dtype=float), (n,))

    t = np.array([i * dt for i in range(steps - 1)])[:, None]   # each update's time, as stepped
    start = np.asarray(model.start_time, dtype=float)
    # BoundedRandomBatch.step: the draw in force, then obstacles._advance's time-only parts
    k = np.minimum(np.floor_divide(np.maximum(t - model.start_time, 0.0), model.segment),
                   model.counts - 1).astype(np.intp)
    rows = np.arange(len(model.counts))
    moving = t >= start
    target = np.where(moving, model.speeds[rows, k], 0.0)
    limit = np.asarray(model.turn_rate, dtype=float)
    rate = np.where(moving, np.clip(np.asarray(model.rates[rows, k], dtype=float), -limit,
                                    limit), 0.0)
    del k, moving
    step_v = np.asarray(model.accel, dtype=float) * dt
    speed, heading = np.empty((steps, n)), np.empty((steps, n))
    speed[0], heading[0] = first(state.speed), first(state.heading)
    dtheta = rate * dt   # unicycle_step's, on the clipped rate
    for i in range(steps - 1):   # the two recurrences
        old = speed[i]
        speed[i + 1] = old + np.clip(target[i] - old, -step_v, step_v)
        heading[i + 1] = wrap_angle(heading[i] + dtheta[i])
    del target
    turn_rate, accel = np.empty((steps, n)), np.empty((steps, n))
    turn_rate[0], accel[0] = first(state.turn_rate), first(state.accel)
    turn_rate[1:] = rate
    accel[1:] = (speed[1:] - speed[:-1]) / dt
    del rate
    # unicycle_step's chord factors and increments, at once
    small = np.abs(dtheta) < 1e-9
    safe = np.where(small, 1.0, dtheta)
    s_fac = np.where(small, 1.0 - dtheta * dtheta / 6.0, np.sin(safe) / safe)
    c_fac = np.where(small, dtheta / 2.0, (1.0 - np.cos(safe)) / safe)
    del small, safe, dtheta
    cos_h, sin_h = np.cos(heading), np.sin(heading)
    dist = speed[1:] * dt
    x, y = np.empty((steps, n)), np.empty((steps, n))
    x[0], y[0] = first(state.x), first(state.y)
    x[1:] = dist * (s_fac * cos_h[:-1] - c_fac * sin_h[:-1])
    y[1:] = dist * (s_fac * sin_h[:-1] + c_fac * cos_h[:-1])
    np.add.accumulate(x, axis=0, out=x)
    np.add.accumulate(y, axis=0, out=y)
    # ObstacleState.velocity_xy
    vx, vy = np.multiply(speed, cos_h), np.multiply(speed, sin_h)
    return [x, y, heading, speed, vx, vy, turn_rate, accel, cos_h, sin_h]
