"""Several obstacles in the camera: rendering with occlusion, blob labelling, tracks and ids."""

import math

import numpy as np
import pytest

from loom_avoid_ros.core import load_scenario, simulate
from loom_avoid_ros.core.camera import CameraConfig, CameraRig, detect
from loom_avoid_ros.core.camera_estimation import perception_source
from loom_avoid_ros.core.camera_tracks import (BlobTracker, MultiCameraPerception, TrackerConfig,
                                               _label_runs, detect_all, label_components)
from loom_avoid_ros.core.errors import ParameterError
from loom_avoid_ros.core.scenario import builtin_scenarios

SHIPPED = builtin_scenarios()


def body(rho, bearing):
    return (rho * math.cos(bearing), rho * math.sin(bearing))


def flood_labels(mask):
    """Reference 8-connected labelling by flood fill (slow, obvious)."""
    h, w = mask.shape
    labels = np.zeros((h, w), int)
    n = 0
    for v in range(h):
        for u in range(w):
            if mask[v, u] and not labels[v, u]:
                n += 1
                stack = [(v, u)]
                labels[v, u] = n
                while stack:
                    a, b = stack.pop()
                    for da in (-1, 0, 1):
                        for db in (-1, 0, 1):
                            y, x = a + da, b + db
                            if 0 <= y < h and 0 <= x < w and mask[y, x] and not labels[y, x]:
                                labels[y, x] = n
                                stack.append((y, x))
    return labels, n


@pytest.mark.parametrize('seed', range(6))
def test_labelling_equals_a_flood_fill(seed):
    rng = np.random.default_rng(seed)
    mask = rng.random((23, 31)) < (0.2 + 0.08 * seed)
    labels, n = label_components(mask)
    ref, m = flood_labels(mask)
    assert n == m
    np.testing.assert_array_equal(labels, ref)   # both number in raster order of first pixel
    # the bounding boxes detect_all takes from the runs are each label's pixels' extent
    _, _, boxes, sizes = _label_runs(mask)
    assert boxes.shape == (n, 4)
    np.testing.assert_array_equal(sizes[1:], np.bincount(ref.ravel(), minlength=n + 1)[1:])
    for label in range(1, n + 1):
        vs, us = np.nonzero(ref == label)
        assert tuple(boxes[label - 1]) == (us.min(), vs.min(), us.max(), vs.max())


def test_one_obstacle_renders_bit_identically():
    cfg = CameraConfig(count=2, width=160, height=120, noise_std=3.0, exposure_jitter=0.05,
                       blur_sigma=0.8)
    a, b = CameraRig(cfg, seed=4), CameraRig(cfg, seed=4)
    for step in range(3):
        xy = (3.0 + step, 0.5 * step)
        for x, y in zip(a.render_all((0.1, 0.2), 0.3, xy),
                        b.render_scene((0.1, 0.2), 0.3, [xy])):
            np.testing.assert_array_equal(x, y)


def test_the_nearer_sphere_hides_the_farther():
    cfg = CameraConfig()
    rig = CameraRig(cfg)
    near, far = body(2.0, 0.2), body(6.0, 0.2)      # far's silhouette wholly inside near's
    np.testing.assert_array_equal(rig.render_many(0, [far, near]), rig.render(0, near))
    # half hidden: the far one's visible part only adds to the image
    beside = body(6.0, 0.2 + math.asin(0.3 / 2.0))
    both = rig.render_many(0, [near, beside]).astype(int)
    alone = rig.render(0, near).astype(int)
    assert np.all(both >= alone) and np.any(both > alone)
    # apart, the image is the union of the two
    left, right = body(4.0, 0.4), body(5.0, -0.3)
    img = rig.render_many(0, [left, right]).astype(int)
    bg = int(cfg.background)
    expected = rig.render(0, left).astype(int) + rig.render(0, right).astype(int) - bg
    np.testing.assert_array_equal(img, expected)


def test_every_blob_is_found_and_measured_like_a_single_one():
    cfg = CameraConfig()
    rig = CameraRig(cfg)
    spots = [(4.0, 0.4), (5.0, -0.3), (2.5, 0.0)]
    found = detect_all(rig.render_many(0, [body(*s) for s in spots]), rig.pixels, cfg)
    assert len(found) == 3
    assert [round(d.bearing, 3) for d in found] == [0.0, 0.4, -0.3]   # largest first
    for d in found:
        single = detect(rig.render(0, body(*next(s for s in spots if
                                                  abs(s[1] - d.bearing) < 0.01))),
                        rig.pixels, cfg)
        assert d.bearing == pytest.approx(single.bearing, abs=1e-9)
        assert d.excess == pytest.approx(single.excess, rel=1e-9)
        assert d.pixels == single.pixels and d.box == single.box
    assert detect_all(rig.render_many(0, []), rig.pixels, cfg) == []


def frames(tracker, rig, cfg, paths, times):
    """Run the tracker on rendered frames of obstacles on ``paths(t)``; ids per frame."""
    out = []
    for t in times:
        img = rig.render_many(0, [body(*p) for p in paths(t)])
        published = tracker.update(t, 0.0, detect_all(img, rig.pixels, cfg))
        out.append({tid: est for tid, est in published})
    return out


def test_ids_stay_with_their_obstacles_and_each_track_estimates_its_own():
    cfg = CameraConfig()
    rig = CameraRig(cfg)
    tracker = BlobTracker(cfg)
    times = np.arange(60) * 0.02
    # two obstacles closing at different rates, one crossing the view
    paths = lambda t: [(5.0 - 1.0 * t, 0.5 - 0.2 * t), (6.0 - 0.5 * t, -0.4)]  # noqa: E731
    seen = frames(tracker, rig, cfg, paths, times)
    assert tracker.created == 2 and [t.id for t in tracker.tracks] == ['track_1', 'track_2']
    last = seen[-1]
    t = times[-1]
    assert set(last) == {'track_1', 'track_2'}
    for tid, (rho, rate, bearing, bearing_rate) in {
            'track_1': (5.0 - t, -1.0, 0.5 - 0.2 * t, -0.2),
            'track_2': (6.0 - 0.5 * t, -0.5, -0.4, 0.0)}.items():
        est = last[tid]
        assert est.los == pytest.approx(bearing, abs=2e-3)
        assert est.los_rate == pytest.approx(bearing_rate, abs=0.02)
        assert est.loom == pytest.approx(rate / rho, rel=0.05)


def test_a_new_blob_gets_a_new_id_and_a_lost_one_is_retired():
    cfg = CameraConfig()
    rig = CameraRig(cfg)
    tracker = BlobTracker(cfg)
    times = np.arange(80) * 0.02
    # the second obstacle appears at 0.3 s and vanishes (inside the image) at 0.8 s
    paths = lambda t: [(4.0, 0.3)] + ([(5.0, -0.3)] if 0.3 <= t < 0.8 else [])  # noqa: E731
    seen = frames(tracker, rig, cfg, paths, times)
    assert tracker.created == 2 and tracker.retired == 1
    assert [t.id for t in tracker.tracks] == ['track_1']
    assert all('track_1' in s for s in seen[cfg.min_points:])
    assert 'track_2' in seen[int(0.7 / 0.02)] and 'track_2' not in seen[int(0.9 / 0.02)]
    # gates: a jump larger than gate_los is a new obstacle, not the old one moved
    strict = BlobTracker(cfg, TrackerConfig(gate_los=0.01))
    frames(strict, rig, cfg, lambda t: [(4.0, 0.3 if t < 0.1 else 0.35)], times[:10])
    assert strict.created == 2
    with pytest.raises(ParameterError):
        TrackerConfig(gate_los=0.0)


class Labelled(MultiCameraPerception):
    """Records, per detected track estimate, the true obstacle nearest its LOS angle."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.owners = []       # (t, track id, index of the nearest true obstacle, error [rad])

    def observe(self, t, robot_xy, robot_vxy, robot_yaw, obstacles):
        out = super().observe(t, robot_xy, robot_vxy, robot_yaw, obstacles)
        truth = [math.atan2(xy[1] - robot_xy[1], xy[0] - robot_xy[0]) for xy, _ in obstacles]
        for tid, est in self.last_tracks:
            if est.outcome.value == 'detected':
                err = [abs(math.remainder(est.los - lam, 2 * math.pi)) for lam in truth]
                self.owners.append((t, tid, int(np.argmin(err)), min(err)))
        return out


def id_switches(owners):
    """How often a track's nearest true obstacle changes, and the ids of each obstacle."""
    last, switches, ids = {}, 0, {}
    for _, tid, j, _ in owners:
        switches += tid in last and last[tid] != j
        last[tid] = j
        ids.setdefault(j, set()).add(tid)
    return switches, {j: sorted(v) for j, v in ids.items()}


def test_two_converging_with_the_camera_stays_out_of_the_anti_target():
    scenario = load_scenario(SHIPPED['two_converging'])
    kind, source = perception_source(scenario, 'camera')
    assert kind == 'camera' and isinstance(source, MultiCameraPerception)
    camera = Labelled(source.config, seed=scenario.seed)
    s = simulate(scenario, perception=camera).summary
    assert not s['collided'] and not s['entered_anti_target'], s
    # pinned numbers of the shipped scenario (docs/camera.md). With the combined escape
    # heading and speed_policy widen (the defaults since 2026-12-21) the robot turns further
    # off both obstacles: 1.616 m (0.522 m before); the obstacles then leave the view and are
    # re-acquired under new ids (7 tracks, was 5), but no track jumps to the other obstacle.
    assert s['rho_min'] == pytest.approx(1.616, abs=0.005), s['rho_min']
    assert [round(o['rho_min'], 2) for o in s['per_obstacle']] == [2.41, 1.62]
    switches, owners = id_switches(camera.owners)
    assert switches == 0 and len(owners[0]) == 3 and len(owners[1]) == 4, owners
    assert max(e for *_, e in camera.owners) < 0.1      # LOS error of every estimate [rad]
    assert camera.tracker.created == 7


@pytest.mark.slow
def test_a_noisy_camera_in_the_crowd_stays_out_of_the_anti_target():
    # crowd_crossing with a noisy front camera (noise 3 DN, blur 0.7 px, exposure jitter 3 %)
    # collided with the oncoming obstacle under speed_policy max and the single escape heading
    # (rho_min 0.270 m at 18.0 s, a strict xfail until 2026-12-21); with the combined escape
    # heading and widen it stays out (pinned). Obstacles are lost and re-acquired (9 tracks),
    # and one track (track_6) passes from one obstacle to another: 3 id switches, measured.
    scenario = load_scenario(SHIPPED['crowd_crossing']).with_changes(duration=18.5)
    camera = Labelled(CameraConfig(noise_std=3.0, blur_sigma=0.7, exposure_jitter=0.03),
                      seed=scenario.seed)
    s = simulate(scenario, perception=camera).summary
    assert not s['entered_anti_target'], s['per_obstacle']
    assert s['rho_min'] == pytest.approx(1.686, abs=0.01), s['rho_min']
    assert id_switches(camera.owners)[0] == 3 and camera.tracker.created == 9
