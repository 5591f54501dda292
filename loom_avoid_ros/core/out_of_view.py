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

:func:`view_keeping` is the controller side of the policy: the escape controller turns to
pi/2 + escape_angle off the LOS, which puts the obstacle behind any front camera. With an
escape cone reaching down to the camera's half field of view minus a margin, the robot turns
only as far as the view's edge and keeps the obstacle in sight; headings further away are still
accepted, so the tracking command decides within the band.
"""

from __future__ import annotations

import math

from .camera import CameraConfig
from .controller import ControllerConfig, SideRule

__all__ = ['predict_scale_free', 'view_half_width', 'view_keeping']

VIEW_MARGIN = math.radians(10.0)
"""Default margin [rad] between the escape band's near edge and the edge of the view."""


def view_half_width(camera: CameraConfig) -> float:
    """Largest |bearing| [rad] up to which the rig sees without a gap, from straight ahead.

    Only the cameras whose views chain from the front count; a ring that closes returns pi.
    """
    half = 0.5 * camera.hfov
    views = sorted((float(y) + k - half, float(y) + k + half) for y in camera.yaws
                   for k in (-2.0 * math.pi, 0.0, 2.0 * math.pi))
    left, right = 0.0, 0.0
    for _ in views:   # grow the covered interval around 0 until it stops growing
        for lo, hi in views:
            if lo <= left and hi > left:
                left = hi
            if hi >= right and lo < right:
                right = lo
    return min(math.pi, left, -right)


def view_keeping(controller: ControllerConfig, camera: CameraConfig,
                 margin: float = VIEW_MARGIN) -> ControllerConfig:
    """The escape controller with its escape band reaching to the edge of the camera's view.

    The escape heading is pi/2 + escape_angle off the LOS; the band (``escape_cone``) is widened
    so that its near edge is ``view_half_width(camera) - margin`` off the LOS: the robot turns
    away only that far, and the obstacle stays in the image. A rig that sees beyond the escape
    heading, or a controller without the escape side rule, is returned unchanged.
    """
    if controller.side_rule is not SideRule.ESCAPE:
        return controller
    far = 0.5 * math.pi + controller.escape_angle
    near = view_half_width(camera) - margin
    if near >= far:
        return controller
    return controller.replace(escape_cone=max(controller.escape_cone, far - max(near, 0.0)))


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
