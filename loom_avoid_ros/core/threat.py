"""Distance-free threat assessment and escape side for the ``threat`` controller.

Everything here is computed from the camera's three quantities -- loom l = min(rho_dot/rho, 0)
[1/s], LOS angle lambda [rad] and LOS rate lambda_dot [rad/s] -- and the robot's own heading
psi [rad] and speed V [m/s]; never from the range.

For straight-line relative motion, in the LOS frame (e_lambda toward the obstacle, e_perp 90 deg
counter-clockwise) the relative velocity is v_rel = rho (l, lambda_dot). So, with
w = sqrt(l^2 + lambda_dot^2) = |v_rel| / rho:

* miss ratio d/rho = |lambda_dot| / w (a loom with a fast-turning LOS is a miss);
* time to the closest approach s = -l / w^2 [s];
* miss time delta = d / |v_rel| = |lambda_dot| / w^2 [s]; the smallest time-to-collision of the
  pass is 2 delta (at rho = sqrt(2) d), so the pass stays out of {TTC <= tau} iff 2 delta > tau;
* the slowest obstacle consistent with the measurement: v_o = v_r + rho (l, lambda_dot) is
  smallest at rho_slow = -v_r . (l, lambda_dot) / w^2. rho_slow <= rho whenever the obstacle's
  speed exceeds its velocity's projection on the robot's (|v_o|^2 >= v_o . v_r), and it is
  exact for a parked obstacle; d_slow = rho_slow |lambda_dot| / w is then a pessimistic miss
  distance [m] with the robot's own speed as the only scale.

The escape side (alpha_0 convention of eq. ``ca_control``: +1 turns counter-clockwise, i.e.
the escape heading is lambda + alpha_0 (pi/2 + phi)):

1. the LOS turns clearly (|lambda_dot| >= a threshold): move so that it turns faster, i.e.
   alpha_0 = -sign(lambda_dot) -- the manoeuvre only widens the miss the obstacle already has;
2. constant bearing (a collision course) with the robot moving across the LOS: pass behind the
   obstacle. On a collision course the obstacle's velocity across the LOS equals the robot's,
   so its stern is on the side the robot is *not* moving to: alpha_0 = -sign(sin(psi - lambda)),
   the opposite of the law's raw alpha_0 (which runs along the obstacle's course);
3. neither (psi = lambda exactly, head-on or parked on the path): turn to starboard (right,
   alpha_0 = -1), as ships do (COLREGs rule 14).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = ['ThreatGeometry', 'threat_geometry', 'escape_side']


@dataclass(frozen=True)
class ThreatGeometry:
    """Distance-free quantities of one measurement (arrays of one shape).

    Attributes:
        rate: w = sqrt(l^2 + lambda_dot^2) = |v_rel| / rho [1/s].
        miss_ratio: d / rho = |lambda_dot| / w (0 on a collision course, 1 at the closest
            approach); 0 where w = 0.
        time_to_cpa: Time to the closest approach -l / w^2 [s] (inf where w = 0).
        miss_time: d / |v_rel| = |lambda_dot| / w^2 [s]; the pass's smallest TTC is twice this.
        slow_miss: Miss distance [m] if the obstacle were the slowest one consistent with the
            measurement (pessimistic unless the obstacle is slower than the robot); inf where
            the robot does not close on the obstacle (that hypothesis is then rho = 0).
    """

    rate: np.ndarray
    miss_ratio: np.ndarray
    time_to_cpa: np.ndarray
    miss_time: np.ndarray
    slow_miss: np.ndarray


def threat_geometry(loom: ArrayLike, los_rate: ArrayLike, rel: ArrayLike,
                    speed: ArrayLike) -> ThreatGeometry:
    """The quantities of :class:`ThreatGeometry` from one measurement.

    Args:
        loom: l = min(rho_dot/rho, 0) [1/s].
        los_rate: lambda_dot [rad/s].
        rel: wrap(psi - lambda): robot heading relative to the LOS [rad].
        speed: Robot speed V [m/s].
    """
    x1 = np.asarray(loom, dtype=float)
    lr = np.asarray(los_rate, dtype=float)
    w2 = x1 * x1 + lr * lr
    ok = w2 > 0.0
    safe = np.where(ok, w2, 1.0)
    w = np.sqrt(w2)
    ratio = np.where(ok, np.abs(lr) / np.where(ok, w, 1.0), 0.0)
    tcpa = np.where(ok, -x1 / safe, np.inf)
    miss_time = np.where(ok, np.abs(lr) / safe, np.inf)
    rel = np.asarray(rel, dtype=float)
    v = np.asarray(speed, dtype=float)
    # -v_r . (l, lambda_dot) / w^2, with v_r = V (cos rel, sin rel) in the LOS frame.
    rho_slow = np.maximum(0.0, -v * (x1 * np.cos(rel) + lr * np.sin(rel))) / safe
    # rho_slow = 0 (the robot not closing on the obstacle): no slowest obstacle is informative.
    slow_miss = np.where(ok & (rho_slow > 0.0), rho_slow * ratio, np.inf)
    return ThreatGeometry(rate=w, miss_ratio=ratio, time_to_cpa=tcpa, miss_time=miss_time,
                          slow_miss=slow_miss)


def escape_side(los_rate: ArrayLike, rel: ArrayLike, *, rate_threshold: float,
                angle_threshold: float) -> np.ndarray:
    """alpha_0 of the escape manoeuvre (+1: escape heading counter-clockwise of the LOS).

    Args:
        los_rate: lambda_dot [rad/s].
        rel: wrap(psi - lambda) [rad].
        rate_threshold: |lambda_dot| [rad/s] from which the LOS counts as turning (rule 1).
        angle_threshold: |sin(psi - lambda)| from which the robot counts as moving across the
            LOS (rule 2); below both thresholds: starboard (rule 3).

    Returns:
        +1.0 or -1.0 per element.
    """
    lr = np.asarray(los_rate, dtype=float)
    across = np.sin(np.asarray(rel, dtype=float))
    # Strict comparisons: exactly at a threshold (and at lambda_dot = 0, psi = lambda) the
    # next rule decides; the last rule is starboard (-1).
    behind = np.where(across > angle_threshold, -1.0,
                      np.where(across < -angle_threshold, 1.0, -1.0))
    return np.where(lr > rate_threshold, -1.0, np.where(lr < -rate_threshold, 1.0, behind))
