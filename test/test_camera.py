"""The monocular camera in the core: rendering, detection and estimation against ground truth."""

import math

import numpy as np
import pytest

from loom_avoid_ros.core import ParameterError, ScenarioError, los_geometry
from loom_avoid_ros.core.camera import (CameraConfig, CameraRig, Intrinsics,
                                        camera_config_from_mapping, detect)
from loom_avoid_ros.core.camera_estimation import (CameraEstimator, CameraPerception, Outcome,
                                                   WindowFit, angular_radius)
from loom_avoid_ros.core.out_of_view import predict_scale_free


def body(rho, bearing):
    return (rho * math.cos(bearing), rho * math.sin(bearing))


@pytest.mark.parametrize('rho,bearing', [(6.0, 0.0), (3.0, 0.4), (1.5, -0.7), (0.8, 0.2),
                                         (10.0, -0.3)])
def test_detected_bearing_and_size_match_the_truth(rho, bearing):
    cfg = CameraConfig()
    rig = CameraRig(cfg)
    d = detect(rig.render(0, body(rho, bearing)), rig.pixels, cfg)
    assert d is not None and not d.truncated
    assert d.bearing == pytest.approx(bearing, abs=2e-4)
    assert abs(d.elevation) < 1e-6
    true_alpha = math.asin(cfg.object_radius / rho)
    contrast = (cfg.foreground - cfg.background) / cfg.background
    assert angular_radius(d.excess, contrast) == pytest.approx(true_alpha, rel=3e-3)


def test_edges_move_by_fractions_of_a_pixel():
    cfg = CameraConfig()
    rig = CameraRig(cfg)
    pixel = 1.0 / rig.intrinsics.fx                    # ~ one pixel of bearing [rad]
    bearings = [0.3 + k * 0.1 * pixel for k in range(6)]
    found = [detect(rig.render(0, body(4.0, b)), rig.pixels, cfg).bearing for b in bearings]
    assert np.all(np.diff(found) > 0.0)                # every tenth of a pixel is seen
    np.testing.assert_allclose(found, bearings, atol=0.05 * pixel)


def test_a_blob_cut_by_the_image_border_is_flagged_and_not_used():
    cfg = CameraConfig(hfov=math.radians(90.0))
    rig = CameraRig(cfg)
    d = detect(rig.render(0, body(2.0, math.radians(45.0))), rig.pixels, cfg)
    assert d is not None and d.truncated
    est = CameraEstimator(cfg)
    assert est.update(0.0, 0.0, [d]) is None and est.outcome is Outcome.TRUNCATED
    assert detect(rig.render(0, body(2.0, math.radians(120.0))), rig.pixels, cfg) is None


def test_a_ring_sees_behind_and_reports_the_world_los():
    cfg = CameraConfig(count=4, hfov=math.radians(100.0))
    cam = CameraPerception(cfg)
    yaw = 0.3
    for k in range(cfg.min_points):
        t = k * 0.02
        (m,) = cam.observe(t, (0.0, 0.0), (0.0, 0.0), yaw, (-3.0 + 0.01 * k, 0.5), (0.0, 0.0))
    assert cam.last_estimate.camera == 2                # the rear camera
    last = -3.0 + 0.01 * (cfg.min_points - 1)
    assert float(m.los) == pytest.approx(math.atan2(0.5, last), abs=1e-3)


def straight_approach(cfg, speed=1.0, miss=0.6, start=8.0, steps=300, dt=0.02, yaw_rate=0.0):
    """Robot at rest turning at ``yaw_rate``, obstacle on a straight line; estimates vs truth."""
    cam = CameraPerception(cfg, seed=3)
    rows = []
    for n in range(steps):
        t = n * dt
        obstacle = (start - speed * t, miss)
        yaw = yaw_rate * t
        (m,) = cam.observe(t, (0.0, 0.0), (0.0, 0.0), yaw, obstacle, (-speed, 0.0))
        g = los_geometry((0.0, 0.0), (0.0, 0.0), obstacle, (-speed, 0.0))
        rows.append((t, float(g.rho), float(g.los), float(g.los_rate),
                     min(float(g.rho_dot / g.rho), 0.0), bool(m.valid), float(m.los),
                     float(m.los_rate), float(m.loom)))
    return np.array(rows)


def test_loom_and_los_rate_from_pixels_track_the_truth_without_range_or_size():
    cfg = CameraConfig(hfov=math.radians(160.0))
    rows = straight_approach(cfg)
    t, rho, los, rate, loom, valid, m_los, m_rate, m_loom = rows.T
    use = (valid > 0) & (rho > 1.0) & (rho < 5.0)
    assert use.sum() > 140
    np.testing.assert_allclose(m_los[use], los[use], atol=2e-3)
    assert np.all(np.abs(m_rate[use] - rate[use]) <= 0.02 + 0.05 * np.abs(rate[use]))
    # pixel quantisation: up to about 0.03 1/s at 4-5 m (bench/camera_perception.py)
    np.testing.assert_allclose(m_loom[use], loom[use], rtol=0.1, atol=0.035)
    # R_o is not an input of the estimator: a bigger object's loom is as good
    big = straight_approach(CameraConfig(hfov=math.radians(160.0), object_radius=0.45))
    both = use & (big[:, 5] > 0)
    assert both.sum() > 140
    np.testing.assert_allclose(big[both, 8], loom[both], rtol=0.1, atol=0.035)


def test_the_robots_own_turning_does_not_leak_into_the_los_rate():
    cfg = CameraConfig(count=4, hfov=math.radians(100.0))
    rows = straight_approach(cfg, yaw_rate=2.0, steps=200)
    t, rho, los, rate, loom, valid, m_los, m_rate, m_loom = rows.T
    use = (valid > 0) & (rho > 1.5)
    assert use.sum() > 100
    # camera switches included: the bearing spins at -2 rad/s, the LOS rate stays small
    np.testing.assert_allclose(m_rate[use], rate[use], atol=0.03)


def test_noise_blur_and_exposure_jitter_keep_the_estimates_usable():
    cfg = CameraConfig(hfov=math.radians(160.0), noise_std=4.0, blur_sigma=1.0,
                       exposure_jitter=0.05, window=0.3)
    rows = straight_approach(cfg)
    t, rho, los, rate, loom, valid, m_los, m_rate, m_loom = rows.T
    use = (valid > 0) & (rho > 1.0) & (rho < 4.0)
    assert use.sum() > 80
    assert np.median(np.abs(m_los[use] - los[use])) < 3e-3
    assert np.median(np.abs(m_loom[use] - loom[use])) < 0.06


def test_window_fit_recovers_value_and_slope():
    fit = WindowFit(0.2, order=2, min_points=4)
    for k in range(20):
        t = 0.02 * k
        fit.add(t, (1.0 + 2.0 * t + 3.0 * t * t, -t))
    value, slope = fit.fit()
    t = 0.38
    assert value[0] == pytest.approx(1.0 + 2.0 * t + 3.0 * t * t)
    assert slope[0] == pytest.approx(2.0 + 6.0 * t)
    assert slope[1] == pytest.approx(-1.0)
    assert len(fit) == 11


def test_scale_free_prediction_equals_straight_line_geometry():
    robot, obstacle, v_obs = np.array([0.0, 0.0]), np.array([4.0, 1.0]), np.array([-1.0, 0.2])
    g0 = los_geometry(robot, (0, 0), obstacle, v_obs)
    for tau in (0.0, 0.5, 1.5, 3.0):
        g = los_geometry(robot, (0, 0), obstacle + tau * v_obs, v_obs)
        lam, lam_rate, rate = predict_scale_free(float(g0.los), float(g0.los_rate),
                                                 float(g0.rho_dot / g0.rho), tau)
        assert lam == pytest.approx(float(g.los), abs=1e-12)
        assert lam_rate == pytest.approx(float(g.los_rate), abs=1e-12)
        assert rate == pytest.approx(float(g.rho_dot / g.rho), abs=1e-12)
    assert predict_scale_free(0.0, 0.0, -1.0, 1.0) is None   # predicted collision


def _seen_then_lost(cfg, last_bearing):
    """Feed detections at ``last_bearing`` then empty frames; outcomes per frame."""
    rig = CameraRig(cfg)
    est = CameraEstimator(cfg)
    outs = []
    for n in range(10):
        d = detect(rig.render(0, body(3.0 - 0.02 * n, last_bearing)), rig.pixels, cfg)
        est.update(0.02 * n, 0.0, [d])
    for n in range(10, 400):
        e = est.update(0.02 * n, 0.0, [None])
        outs.append((0.02 * n, est.outcome, e))
    return outs


def test_an_obstacle_that_left_through_a_side_is_coasted_then_released():
    cfg = CameraConfig(hfov=math.radians(90.0), coast_time=1.0, release_time=0.5)
    rig = CameraRig(cfg)
    # the bearing where the blob's edge touches the side (within the near-side band)
    edge = math.atan(rig.intrinsics.cx / rig.intrinsics.fx) - math.asin(0.3 / 2.8) - 0.004
    outs = _seen_then_lost(cfg, edge)
    kinds = [o for _, o, _ in outs]
    assert kinds[0] is Outcome.COASTING and outs[0][2].loom < 0.0 or outs[0][2].loom == 0.0
    coast = [t for t, o, _ in outs if o is Outcome.COASTING]
    release = [t for t, o, e in outs if o is Outcome.RELEASING]
    assert coast and release and max(coast) < min(release)
    assert all(e.loom == 0.0 for _, o, e in outs if o is Outcome.RELEASING)
    assert max(release) <= 0.18 + 1.5 + 1e-9
    assert all(e is None for t, _, e in outs if t > 0.18 + 1.5 + 1e-9)


def test_an_obstacle_that_vanished_inside_the_image_is_lost_at_once():
    outs = _seen_then_lost(CameraConfig(hfov=math.radians(90.0)), 0.0)
    assert all(e is None and o is Outcome.NO_DETECTION for _, o, e in outs)


def test_camera_section_and_validation():
    cfg = camera_config_from_mapping({'hfov_deg': 90, 'count': 2, 'spacing_deg': 90,
                                      'mount_yaw_deg': -45, 'coast_mode': 'hold'})
    np.testing.assert_allclose(np.degrees(cfg.yaws), [-45.0, 45.0])
    for bad in ({'hfov_deg': 175}, {'width': 10.5}, {'colour': 1}, {'coast_mode': 'fly'},
                {'fit_order': 3}, {'background': 220}, {'noise_std': -1}):
        with pytest.raises(ParameterError):
            camera_config_from_mapping(bad)
    k = Intrinsics.from_fov(640, 480, math.radians(90.0))
    assert k.fx == pytest.approx(320.0) and Intrinsics.from_k(640, 480, k.k_matrix()) == k
    with pytest.raises(ParameterError):
        Intrinsics.from_k(640, 480, [0.0] * 9)


def test_scenario_camera_section(tmp_path):
    from loom_avoid_ros.core import load_scenario
    from loom_avoid_ros.core.scenario import builtin_scenarios
    sc = load_scenario(builtin_scenarios()['paper_scenario_1'])
    assert sc.camera is None
    with_cam = sc.with_changes(camera={'hfov_deg': 120, 'noise_std': 2})
    assert with_cam.camera.hfov == pytest.approx(math.radians(120.0))
    with pytest.raises(ScenarioError, match='camera.hfov'):
        sc.with_changes(camera={'hfov_deg': 0})
