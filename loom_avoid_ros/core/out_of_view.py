"""Out-of-view policy: predict (lambda, lambda-dot, rho_dot/rho) without range.

A camera with a narrow field of view loses the obstacle exactly when the law turns the robot
away from it. Stopping then (the controller's stale-perception fail-safe) leaves the robot in
front of an obstacle that keeps coming. The prediction here lets the escape continue for a
bounded time (``CameraConfig.coast_time``) on the last estimate.

It needs no range: in units of the range rho_0 at the last estimate, the relative position is
the unit LOS vector e, and the relative velocity is (rho_dot/rho) e + lambda-dot e_perp, both
measured. Assuming a constant relative velocity, p(tau) = e + w tau gives every later
scale-free quantity. The robot's own change of velocity cannot be added (it would need
rho_0), so the prediction ignores the escape manoeuvre: it predicts the obstacle closer than
it will be, which keeps the escape engaged -- the safe side.
"""

from __future__ import annotations

import math

__all__ = ['predict_scale_free']


def predict_scale_free(los: float, los_rate: float, expansion: float,
                       tau: float) -> tuple[float, float, float] | None:
    """(lambda [rad], lambda-dot [rad/s], rho_dot/rho [1/s]) ``tau`` [s] after an estimate.

    Args:
        los: LOS angle lambda at the estimate [rad].
        los_rate: LOS rate [rad/s].
        expansion: Signed rho_dot/rho [1/s] (the loom before its min(., 0)).
        tau: Prediction horizon [s], >= 0.

    Returns:
        The prediction, or None once the predicted range has shrunk below 1 % of rho_0
        (the constant-velocity model predicts a collision: nothing sensible to report).
    """
    c, s = math.cos(los), math.sin(los)
    # unit LOS e = (c, s); e_perp = (-s, c); w = expansion e + los_rate e_perp   [1/s]
    wx = expansion * c - los_rate * s
    wy = expansion * s + los_rate * c
    px, py = c + wx * tau, s + wy * tau
    r2 = px * px + py * py
    if r2 < 1e-4:
        return None
    lam = math.atan2(py, px)
    lam_rate = (px * wy - py * wx) / r2
    rate = (px * wx + py * wy) / r2
    return lam, lam_rate, rate
