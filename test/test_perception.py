"""The camera model: noise, delay, dropouts, range and field of view."""

import math

import numpy as np
import pytest

from loom_avoid_ros.core import (ParameterError, PerceptionConfig, PerceptionModel, Reason,
                                 VelocityEstimator, los_geometry)

ROBOT = dict(robot_xy=np.array([0.0, 0.0]), robot_vxy=np.array([0.4, 0.0]), robot_yaw=0.0)
AHEAD = dict(obstacle_xy=np.array([3.0, 0.5]), obstacle_vxy=np.array([-1.0, 0.0]))


def test_ideal_camera_reports_the_geometry():
    cam = PerceptionModel(PerceptionConfig())
    (m,) = cam.observe(0.0, **ROBOT, **AHEAD)
    g = los_geometry(ROBOT['robot_xy'], ROBOT['robot_vxy'], AHEAD['obstacle_xy'],
                     AHEAD['obstacle_vxy'])
    assert bool(m.valid) and m.stamp == 0.0
    assert (float(m.los), float(m.los_rate), float(m.loom)) == (g.los, g.los_rate, g.loom)


def test_noise_statistics_and_loom_stays_nonpositive():
    cfg = PerceptionConfig(los_noise_std=0.02, los_rate_noise_std=0.05, loom_noise_std=0.1)
    cam = PerceptionModel(cfg, seed=7)
    g = los_geometry(ROBOT['robot_xy'], ROBOT['robot_vxy'], AHEAD['obstacle_xy'],
                     AHEAD['obstacle_vxy'])
    samples = np.array([[float(m.los), float(m.los_rate), float(m.loom)]
                        for k in range(4000) for m in cam.observe(k * 0.02, **ROBOT, **AHEAD)])
    assert np.std(samples[:, 0] - g.los) == pytest.approx(0.02, rel=0.06)
    assert np.mean(samples[:, 1] - g.los_rate) == pytest.approx(0.0, abs=0.005)
    assert np.std(samples[:, 1] - g.los_rate) == pytest.approx(0.05, rel=0.06)
    assert np.all(samples[:, 2] <= 0.0)


def test_same_seed_same_measurements_and_independent_dropout_stream():
    def run(cfg, seed):
        cam = PerceptionModel(cfg, seed=seed)
        return [float(m.los) for k in range(50) for m in cam.observe(k * 0.02, **ROBOT, **AHEAD)]
    noisy = PerceptionConfig(los_noise_std=0.01)
    assert run(noisy, 3) == run(noisy, 3)
    assert run(noisy, 3) != run(noisy, 4)
    with_drop = run(PerceptionConfig(los_noise_std=0.01, dropout=0.5), 3)
    valid = [v for v in with_drop if not math.isnan(v)]
    assert 10 < len(valid) < 40
    # the noise on frames that survive is the same noise as without dropouts
    assert set(valid) <= set(run(noisy, 3))


def test_delay_releases_in_order_with_original_stamps():
    cam = PerceptionModel(PerceptionConfig(delay=0.1))
    released = []
    for k in range(20):
        out = cam.observe(k * 0.02, **ROBOT, **AHEAD)
        released.append([m.stamp for m in out])
    assert released[:5] == [[]] * 5
    assert released[5] == [0.0]
    assert released[6] == [pytest.approx(0.02)]
    assert cam.pending == 5


def test_range_and_field_of_view():
    cam = PerceptionModel(PerceptionConfig(max_range=2.0))
    (m,) = cam.observe(0.0, **ROBOT, **AHEAD)
    assert m.reason == Reason.OUT_OF_RANGE and math.isnan(float(m.loom))
    cam = PerceptionModel(PerceptionConfig(fov=math.radians(60)))
    behind = dict(obstacle_xy=np.array([-3.0, 0.0]), obstacle_vxy=np.array([1.0, 0.0]))
    (m,) = cam.observe(0.0, **ROBOT, **behind)
    assert m.reason == Reason.OUT_OF_FOV
    (m,) = cam.observe(0.02, **ROBOT, **AHEAD)
    assert bool(m.valid)


def test_invalid_inputs_yield_no_measurement():
    cam = PerceptionModel(PerceptionConfig())
    (m,) = cam.observe(0.0, **ROBOT, obstacle_xy=np.zeros(2), obstacle_vxy=np.zeros(2))
    assert m.reason == Reason.INVALID_INPUT
    (m,) = cam.observe(0.0, robot_xy=np.array([np.nan, 0]), robot_vxy=np.zeros(2),
                       robot_yaw=0.0, **AHEAD)
    assert m.reason == Reason.INVALID_INPUT


def test_batch_frames():
    cam = PerceptionModel(PerceptionConfig(max_range=4.0), shape=(3,))
    obstacles = np.array([[3.0, 0.0], [5.0, 0.0], [0.0, 0.0]])
    (m,) = cam.observe(0.0, np.zeros((3, 2)), np.zeros((3, 2)), np.zeros(3), obstacles,
                       np.zeros((3, 2)))
    assert list(m.reason) == [Reason.DETECTED, Reason.OUT_OF_RANGE, Reason.INVALID_INPUT]


@pytest.mark.parametrize('kw', [{'dropout': 1.0}, {'fov': 0.0}, {'delay': -0.1},
                                {'los_noise_std': float('nan')}, {'max_range': 0.0}])
def test_config_validation(kw):
    with pytest.raises(ParameterError, match=next(iter(kw))):
        PerceptionConfig(**kw)


def test_velocity_estimator():
    est = VelocityEstimator(time_constant=0.0)
    assert est.update(0.0, [0.0, 0.0]) is None
    assert np.allclose(est.update(0.1, [0.1, -0.2]), [1.0, -2.0])
    assert est.update(0.1, [0.5, 0.5]) is None            # stamp did not increase
    smooth = VelocityEstimator(time_constant=0.2)
    smooth.update(0.0, [0.0, 0.0])
    for k in range(1, 200):
        v = smooth.update(k * 0.02, [0.5 * k * 0.02, 0.0])
    assert np.allclose(v, [0.5, 0.0])
