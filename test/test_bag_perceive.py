"""bag.perceive (the camera on every frame at once) equals PerceptionModel frame by frame."""

import struct

import numpy as np
import pytest

from loom_avoid_ros.bag.perceive import perceive_frames
from loom_avoid_ros.core.pairing import PoseSample
from loom_avoid_ros.core.perception import PerceptionConfig, PerceptionModel


def frame_by_frame(config, seed, frames):
    camera = PerceptionModel(config, seed=seed)
    out, count = [], 0
    for r, o in frames:
        newest = None
        for m in camera.observe(r.stamp, (r.x, r.y), (r.vx, r.vy), r.yaw, (o.x, o.y),
                                (o.vx, o.vy)):
            if bool(m.valid):
                newest = m.scalar()
                count += 1
        out.append(newest)
    return out, count


def key(m):
    if m is None:
        return None
    return (m.stamp, m.reason, m.frame_id, *(struct.pack('<d', v) for v in
                                            (m.los, m.los_rate, m.loom)))


def random_frames(rng, n):
    frames = []
    for k in range(n):
        t = 0.02 * k
        r = PoseSample(t, 'map', *rng.uniform(-3, 3, 2), rng.uniform(-4, 4),
                       *rng.uniform(-0.5, 0.5, 2))
        o = PoseSample(t, 'map', *rng.uniform(-3, 3, 2), 0.0, *rng.uniform(-0.6, 0.6, 2))
        if k % 37 == 5:  # the same point: invalid geometry
            o = PoseSample(t, 'map', r.x, r.y, 0.0, 0.1, 0.0)
        if k % 53 == 7:
            r = PoseSample(t, 'map', r.x, r.y, float('nan'), r.vx, r.vy)
        frames.append((r, o))
    return frames


@pytest.mark.parametrize('config', [
    PerceptionConfig(),
    PerceptionConfig(los_noise_std=0.02, los_rate_noise_std=0.01, loom_noise_std=0.05),
    PerceptionConfig(los_noise_std=0.01, dropout=0.2, delay=0.05, fov=2.0, max_range=3.0,
                     camera_yaw=0.3),
    PerceptionConfig(delay=0.019999),
], ids=['ideal', 'noisy', 'everything', 'delay_one_frame'])
def test_equals_the_model_frame_by_frame(config):
    frames = random_frames(np.random.default_rng(3), 600)
    fast, count = perceive_frames(config, 11, frames)
    ref, ref_count = frame_by_frame(config, 11, frames)
    assert count == ref_count and len(fast) == len(ref)
    assert [key(m) for m in fast] == [key(m) for m in ref]
    assert 0 < count < len(frames) or config == PerceptionConfig()
    assert any(m is None for m in ref)  # the invalid frames are covered


def test_no_frames():
    assert perceive_frames(PerceptionConfig(), 0, []) == ([], 0)
