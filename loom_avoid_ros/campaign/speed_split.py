"""Outcomes split by how fast the obstacle is (``bench/harm_by_speed.py``, its test).

A distance-free controller cannot see the obstacle's speed: a fast obstacle's wide pass and a
slow one's near pass give the same loom and LOS rate. Splitting harm by the obstacle's top
speed shows where a controller's harm lies.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..core.batch import BatchSpec, run_spec
from ..core.errors import ParameterError

__all__ = ['RECORD_CHUNK', 'no_avoidance_top_speed', 'speed_bin']

RECORD_CHUNK = 200
"""Encounters recorded at a time: the per-step columns of 30 s at 50 Hz take ~0.2 MB each."""


def no_avoidance_top_speed(spec: BatchSpec, rejoin_tolerance: float,
                           chunk: int = RECORD_CHUNK) -> tuple[np.ndarray, np.ndarray]:
    """Without avoidance: whether each encounter enters T, and the obstacle's top speed.

    The top speed is the first obstacle's, over the whole encounter, as it moves while the robot
    only tracks its mission (only a pursuer reacts to the robot, so for the other obstacles it
    is the same whatever the controller does).

    Args:
        spec: Single-obstacle encounters.
        rejoin_tolerance: As for :func:`~loom_avoid_ros.core.batch.run_spec` [m].
        chunk: Encounters recorded at a time (memory).

    Returns:
        (entered T, top speed [m/s]), arrays (n,).

    Raises:
        ParameterError: ``chunk`` below 1, or encounters with several obstacles.
    """
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise ParameterError('chunk', f'must be a positive integer, got {chunk!r}')
    if spec.more_obstacles:
        raise ParameterError('spec', 'the speed split is defined for one obstacle per encounter')
    entered, top = [], []
    for start in range(0, spec.n, chunk):
        part = spec.take(np.arange(start, min(start + chunk, spec.n)))
        run = run_spec(part, avoidance=False, record=True, rejoin_tolerance=rejoin_tolerance)
        entered.append(run.entered_anti_target)
        top.append(np.max(run.columns['obstacle_speed'], axis=1))
    return (np.concatenate(entered) if entered else np.zeros(0, dtype=bool),
            np.concatenate(top) if top else np.zeros(0))


def speed_bin(top_speed: ArrayLike, v_r_max: float, edges: ArrayLike) -> np.ndarray:
    """Bin index of each top speed, in units of V_r,max; outside the edges: the nearest end bin.

    Args:
        top_speed: Obstacle top speeds [m/s].
        v_r_max: V_r,max [m/s].
        edges: Increasing bin edges, at least two, from 0 up (units of V_r,max).

    Raises:
        ParameterError: ``v_r_max`` not positive, or edges that do not make a bin.
    """
    edges = np.asarray(edges, dtype=float)
    if not v_r_max > 0.0:
        raise ParameterError('v_r_max', f'must be positive, got {v_r_max!r}')
    if edges.ndim != 1 or edges.size < 2 or not np.all(np.diff(edges) > 0.0) or edges[0] < 0.0:
        raise ParameterError('edges', f'must be at least two increasing numbers from 0 up, '
                                      f'got {edges.tolist()!r}')
    ratio = np.asarray(top_speed, dtype=float) / v_r_max
    return np.clip(np.searchsorted(edges, ratio, 'right') - 1, 0, edges.size - 2)
