"""Camera perception against ground truth, and its cost per frame.

Usage: .venv/bin/python bench/camera_perception.py [--quick]

An obstacle (R_o = 0.3 m) approaches a robot at rest on a straight line (1 m/s, miss distance
0.5 m, from 12 m; 50 frames/s). Every frame is rendered, detected and estimated from the image
alone; the estimates are compared with the true geometry, binned by range and by true TTC:

* bearing: |LOS angle error| [mrad]; LOS rate: |error| [mrad/s]; loom: |error| [1/s];
  TTC: |TTC_est - TTC| / TTC with TTC_est = -1/loom (median and 90th percentile per bin);
* "usable from": the largest true TTC whose bin has a 90th-percentile TTC error <= 25 %.

Then the per-frame cost at 640x480 (render; detect + estimate), median of repeats.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from loom_avoid_ros.core import los_geometry
from loom_avoid_ros.core.camera import CameraConfig, CameraRig, detect
from loom_avoid_ros.core.camera_estimation import CameraPerception

RANGE_BINS = ((1.0, 2.0), (2.0, 3.0), (3.0, 5.0), (5.0, 8.0), (8.0, 12.0))
TTC_BINS = ((0.5, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 5.0), (5.0, 8.0), (8.0, 12.0))


def approach(cfg: CameraConfig, seed: int, speed: float = 1.0, miss: float = 0.5,
             start: float = 12.0, dt: float = 0.02) -> np.ndarray:
    """Rows (rho, ttc, los err, rate err, loom err, ttc rel err) of valid frames."""
    cam = CameraPerception(cfg, seed=seed)
    rows = []
    n = int((start - 0.9) / speed / dt)
    for k in range(n):
        t = k * dt
        obstacle = (start - speed * t, miss)
        (m,) = cam.observe(t, (0.0, 0.0), (0.0, 0.0), 0.0, obstacle, (-speed, 0.0))
        if not bool(m.valid):
            continue
        g = los_geometry((0.0, 0.0), (0.0, 0.0), obstacle, (-speed, 0.0))
        rho, rate = float(g.rho), float(g.rho_dot) / float(g.rho)
        ttc = -1.0 / rate if rate < 0 else math.inf
        loom = float(m.loom)
        ttc_est = -1.0 / loom if loom < 0 else math.inf
        rel = abs(ttc_est - ttc) / ttc if math.isfinite(ttc_est) else math.inf
        rows.append((rho, ttc, abs(float(m.los) - float(g.los)),
                     abs(float(m.los_rate) - float(g.los_rate)), abs(loom - min(rate, 0.0)), rel))
    return np.array(rows)


def pct(values: np.ndarray, q: float) -> float:
    return float(np.percentile(values, q)) if len(values) else math.nan


def table(name: str, cfg: CameraConfig, seeds: int) -> dict:
    rows = np.concatenate([approach(cfg, s) for s in range(seeds)])
    out = {'name': name, 'range': [], 'usable_ttc': None}
    print(f'\n{name}')
    print('| range [m] | bearing med/p90 [mrad] | LOS rate med/p90 [mrad/s] | '
          'loom med/p90 [1/s] | TTC err med/p90 |')
    print('|---|---|---|---|---|')
    for lo, hi in RANGE_BINS:
        sel = rows[(rows[:, 0] >= lo) & (rows[:, 0] < hi)]
        cells = [f'{1e3 * pct(sel[:, 2], 50):.2f} / {1e3 * pct(sel[:, 2], 90):.2f}',
                 f'{1e3 * pct(sel[:, 3], 50):.1f} / {1e3 * pct(sel[:, 3], 90):.1f}',
                 f'{pct(sel[:, 4], 50):.3f} / {pct(sel[:, 4], 90):.3f}',
                 f'{100 * pct(sel[:, 5], 50):.0f} % / {100 * pct(sel[:, 5], 90):.0f} %']
        print(f'| {lo:g}-{hi:g} | ' + ' | '.join(cells) + ' |')
    usable = None
    for lo, hi in TTC_BINS:
        sel = rows[(rows[:, 1] >= lo) & (rows[:, 1] < hi)]
        if len(sel) and pct(sel[:, 5], 90) <= 0.25:
            usable = hi
    out['usable_ttc'] = usable
    print(f'loom usable (TTC p90 error <= 25 %) up to a true TTC of: '
          f'{usable if usable is not None else "never"} s')
    return out


def cost(cfg: CameraConfig, repeats: int) -> tuple[float, float]:
    """Median render and detect+estimate time per frame [ms]."""
    rig = CameraRig(cfg, seed=0)
    cam = CameraPerception(cfg, seed=0)
    render, process = [], []
    for k in range(repeats):
        xy = (4.0 - 0.02 * k, 0.5)
        t0 = time.perf_counter()
        img = rig.render(0, xy)
        t1 = time.perf_counter()
        cam.process(0.02 * k, 0.0, [img])
        t2 = time.perf_counter()
        render.append(t1 - t0)
        process.append(t2 - t1)
    assert detect(img, rig.pixels, cfg) is not None
    return 1e3 * statistics.median(render), 1e3 * statistics.median(process)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='one seed, fewer variants')
    args = parser.parse_args()
    seeds = 1 if args.quick else 3
    hfov = math.radians(120.0)
    variants = [(f'{w}x{w * 3 // 4}, noise {n:g} DN', CameraConfig(
        width=w, height=w * 3 // 4, hfov=hfov, noise_std=n)) for w in (160, 320, 640)
        for n in (0.0, 4.0)]
    variants.append(('640x480, noise 4 DN, blur 1 px, exposure jitter 5 %', CameraConfig(
        hfov=hfov, noise_std=4.0, blur_sigma=1.0, exposure_jitter=0.05)))
    if not args.quick:
        for window, order in ((0.1, 1), (0.4, 1), (0.2, 2), (0.4, 2)):
            variants.append((f'640x480, noise 4 DN, window {window:g} s, order {order}',
                             CameraConfig(hfov=hfov, noise_std=4.0, window=window,
                                          fit_order=order, min_points=order + 2)))
    print('# Camera perception vs ground truth (hfov 120 deg, R_o 0.3 m, 50 frames/s)')
    summary = [table(name, cfg, seeds) for name, cfg in variants]
    print('\n| variant | loom usable up to TTC [s] |\n|---|---|')
    for s in summary:
        print(f'| {s["name"]} | {s["usable_ttc"]} |')
    print('\n# Cost per frame, one camera (median)')
    print('| image | render [ms] | detect + estimate [ms] |\n|---|---|---|')
    for label, cfg in (('640x480 noise-free', CameraConfig(hfov=hfov)),
                       ('640x480 noise 4 DN', CameraConfig(hfov=hfov, noise_std=4.0)),
                       ('320x240 noise 4 DN', CameraConfig(width=320, height=240, hfov=hfov,
                                                           noise_std=4.0))):
        r, p = cost(cfg, 60 if args.quick else 200)
        print(f'| {label} | {r:.2f} | {p:.2f} |')


if __name__ == '__main__':
    main()
