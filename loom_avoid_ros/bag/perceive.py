"""The camera model over a whole bag at once, equal to its frame-by-frame calls.

:class:`~..core.perception.PerceptionModel`'s frames, computed on arrays of every frame
instead of one call per frame.

``bag evaluate`` knows every pose pair before it starts, so the per-frame geometry, noise and
outcome need not wait for the control loop. The operations are the model's own, elementwise on
1-d arrays instead of 0-d ones (numpy rounds both alike), and the random streams are drawn in
one call each: ``n`` draws of 3 normals (and of one uniform) from a numpy Generator are the
same numbers as one draw of ``(n, 3)`` (and of ``n``). The tests hold :func:`perceive_frames`
equal to the model frame by frame, with noise, dropouts, delay, field of view and range.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..core.geometry import los_geometry
from ..core.pairing import PoseSample
from ..core.perception import (Measurement, PerceptionConfig, PerceptionModel, Reason,
                               frame_outcome)

__all__ = ['perceive_frames']


def perceive_frames(config: PerceptionConfig, seed: int | None,
                    frames: Sequence[tuple[PoseSample, PoseSample]]
                    ) -> tuple[list[Measurement | None], int]:
    """The newest valid measurement each frame releases (None: none), and how many there are.

    Args:
        config: Camera model.
        seed: Seed of its noise and dropout streams (as :class:`PerceptionModel`).
        frames: (robot, obstacle) pose pairs in order; velocities set.

    Returns:
        Per frame the newest valid measurement it released (float fields, as
        :meth:`Measurement.scalar` gives), and the number of valid measurements released.
    """
    n = len(frames)
    if n == 0:
        return [], 0
    model = PerceptionModel(config, seed=seed)  # its two seeded streams
    cols = np.array([(r.stamp, r.x, r.y, r.vx, r.vy, r.yaw, o.x, o.y, o.vx, o.vy)
                     for r, o in frames], dtype=float)
    t, yaw = cols[:, 0], cols[:, 5]
    geo = los_geometry(cols[:, 1:3], cols[:, 3:5], cols[:, 6:8], cols[:, 8:10])
    rho, los, los_rate, rho_dot = (np.asarray(v, dtype=float).reshape(n) for v in
                                   (geo.rho, geo.los, geo.los_rate, geo.rho_dot))
    noise = model._noise.standard_normal((n, 3)).T  # frame k: the k-th draw of 3
    drop = model._drop.random(n)
    reason, m_los, m_rate, m_loom = frame_outcome(config, rho, los, los_rate, rho_dot, yaw,
                                                  noise, drop)
    valid = reason == int(Reason.DETECTED)
    stamps = [float(s) for s in t.tolist()]
    ok = valid.tolist()
    values = list(zip(m_los.tolist(), m_rate.tolist(), m_loom.tolist()))
    # the delay line: frame j is released at the first frame k with stamp_j + delay <= t_k
    out: list[Measurement | None] = []
    count = 0
    head = 0
    for k in range(n):
        newest = None
        limit = stamps[k] + 1e-9
        while head <= k and stamps[head] + config.delay <= limit:
            if ok[head]:
                newest = Measurement(stamps[head], *values[head], int(Reason.DETECTED))
                count += 1
            head += 1
        out.append(newest)
    return out, count
