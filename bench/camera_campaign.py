"""Safety campaign on the camera path: collision and harm rates per field of view.

Usage: nice -n 5 .venv/bin/python bench/camera_campaign.py [--n 30] [--jobs 2] [--out FILE]

The encounters are the safety campaign's (same seeds, families, sweeps and node controller;
``loom_avoid_ros.campaign``), simulated with the scalar pure core (``core.simulate``), whose
perception is, per column:

* ``none``: no avoidance (tracking alone): the baseline for harm;
* ``tracker``: the all-round tracker emulator (the campaign's node controller);
* ``ring 360``: four 100 deg cameras; ``180``: two 95 deg cameras at +-45 deg;
  ``120``, ``90``: one camera -- rendered 320x240 images, detected and estimated without
  range, with the default out-of-view policy (predict 2 s, release 2 s);
* with ``--stop-only``, also ``120 stop``: one 120 deg camera with the stale-perception stop
  alone (coast 0).

Collision: rho <= r at some step. Harm: of the encounters where tracking alone stays outside
T, the share the controller makes enter T. Rates are in % with 95 % Wilson intervals.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import time
from pathlib import Path

from loom_avoid_ros.campaign import FAMILIES
from loom_avoid_ros.campaign.sampling import encounter_mapping_for, encounter_seed
from loom_avoid_ros.campaign.settings import CampaignSettings, load_law_parts
from loom_avoid_ros.core import scenario_from_mapping, simulate
from loom_avoid_ros.core.camera import CameraConfig
from loom_avoid_ros.core.camera_estimation import CameraPerception

SMALL = {'width': 320, 'height': 240}
CAMERAS = {
    'ring 360': CameraConfig(count=4, hfov=math.radians(100.0), **SMALL),
    '180': CameraConfig(count=2, hfov=math.radians(95.0), spacing=math.radians(90.0),
                        mount_yaw=math.radians(-45.0), **SMALL),
    '120': CameraConfig(hfov=math.radians(120.0), **SMALL),
    '90': CameraConfig(hfov=math.radians(90.0), **SMALL),
}
STOP_ONLY = {'120 stop': CameraConfig(hfov=math.radians(120.0), coast_time=0.0,
                                      release_time=0.0, **SMALL)}


def run_one(task: tuple[str, int, float, bool]) -> dict:
    """Every column of one encounter: collided and entered T."""
    family, index, duration, stop_only = task
    if stop_only:
        CAMERAS.update(STOP_ONLY)
    settings = CampaignSettings(duration=duration)
    law = load_law_parts(None)
    seed = encounter_seed(settings.seed, family, index)
    scenario = scenario_from_mapping(encounter_mapping_for(family, seed, settings, law),
                                     f'{family} {seed}')
    out = {'family': family, 'seed': seed}
    for column in ('none', 'tracker', *CAMERAS):
        if column == 'none':
            s = simulate(scenario, avoidance=False).summary
        elif column == 'tracker':
            s = simulate(scenario).summary
        else:
            s = simulate(scenario, perception=CameraPerception(CAMERAS[column],
                                                               seed=scenario.seed)).summary
        out[column] = {'collided': bool(s['collided']),
                       'entered': bool(s['entered_anti_target']),
                       'rho_min': float(s['rho_min'])}
    return out


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    if n == 0:
        return math.nan, math.nan
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return 100 * max(0.0, c - h), 100 * min(1.0, c + h)


def report(records: list[dict]) -> str:
    columns = [c for c in records[0] if c not in ('family', 'seed')]
    lines = ['| family | n | ' + ' | '.join(f'{c} coll. / harm [%]' for c in columns[1:])
             + ' |', '|---|---|' + '---|' * (len(columns) - 1)]
    groups = [(f, [r for r in records if r['family'] == f]) for f in FAMILIES]
    groups.append(('all but pursuit', [r for r in records if r['family'] != 'pursuit']))
    for family, rows in groups:
        if not rows:
            continue
        safe = [r for r in rows if not r['none']['entered']]
        cells = []
        for c in columns[1:]:
            k = sum(r[c]['collided'] for r in rows)
            h = sum(r[c]['entered'] for r in safe)
            lo, hi = wilson(k, len(rows))
            cells.append(f'{100 * k / len(rows):.1f} [{lo:.0f}-{hi:.0f}] / '
                         f'{100 * h / len(safe) if safe else math.nan:.1f}')
        lines.append(f'| {family} | {len(rows)} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--n', type=int, default=30, help='encounters per family')
    parser.add_argument('--jobs', type=int, default=2, help='worker processes')
    parser.add_argument('--duration', type=float, default=20.0, help='simulated time [s]')
    parser.add_argument('--stop-only', action='store_true',
                        help='add a 120 deg camera with the stop-only policy')
    parser.add_argument('--families', default=','.join(FAMILIES))
    parser.add_argument('--out', type=Path, help='write the per-encounter records (JSON)')
    args = parser.parse_args()
    tasks = [(f, i, args.duration, args.stop_only) for i in range(args.n)
             for f in args.families.split(',')]
    start = time.perf_counter()
    records = []
    with multiprocessing.Pool(args.jobs) as pool:
        for record in pool.imap_unordered(run_one, tasks):
            records.append(record)
            if args.out and len(records) % 10 == 0:
                args.out.write_text(json.dumps(records))
    if args.out:
        args.out.write_text(json.dumps(records))
    print(f'{len(records)} encounters, {args.duration:g} s each, '
          f'{time.perf_counter() - start:.0f} s wall\n')
    print(report(records))


if __name__ == '__main__':
    main()
