"""Harm and T entry by how fast the obstacle is, on the campaign's encounters (batch core).

Usage:
  .venv/bin/python bench/harm_by_speed.py [--families head-on,crossing,...] [--n 1200]
      [--seeds 1] [--camera ideal|noisy] [--controllers threat,hysteresis,paper]
      [--bins 0,1,1.5,2,3,10]

The distance-free controllers cannot see the obstacle's speed: a fast obstacle's wide pass and
a slow one's near pass give the same loom and LOS rate. This splits their outcome by the
obstacle's top speed over the encounter, in units of V_r,max (the obstacle as it moves when the
robot does not avoid; only the pursuit family's obstacle reacts to the robot). Per speed bin
and controller, pooled over families and seeds: encounters where no avoidance stays outside T
(``safe``), the share of those the controller makes enter T (harm), and the share of all
encounters it enters T. Encounters are the campaign's (``loom_avoid_ros.campaign``, same seeds).
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from loom_avoid_ros.campaign import NOISY_CAMERA
from loom_avoid_ros.campaign.sampling import build_spec, encounter_seed
from loom_avoid_ros.campaign.settings import CampaignSettings, load_law_parts
from loom_avoid_ros.campaign.speed_split import no_avoidance_top_speed, speed_bin
from loom_avoid_ros.core import LoomAvoidError
from loom_avoid_ros.core.batch import run_spec
from loom_avoid_ros.core.controller import PRESETS

FAMILIES = 'head-on,crossing,overtaking,zig-zag,random,near-miss,passing'


def _pct(part: int, whole: int) -> str:
    return f'{100.0 * part / whole:.2f} %' if whole else 'n/a'


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--families', default=FAMILIES)
    ap.add_argument('--n', type=int, default=1200)
    ap.add_argument('--seeds', default='1')
    ap.add_argument('--camera', choices=('ideal', 'noisy'), default='ideal')
    ap.add_argument('--controllers', default='threat,hysteresis,paper')
    ap.add_argument('--bins', default='0,1,1.5,2,3,10',
                    help='edges of the speed bins, in units of V_r,max')
    args = ap.parse_args()
    law = load_law_parts(None)
    try:
        edges = np.array([float(x) for x in args.bins.split(',')])
        speed_bin([], law.params.v_r_max, edges)
    except (ValueError, LoomAvoidError):
        ap.error(f'--bins must be at least two increasing numbers from 0 up, got {args.bins!r}')
    names = args.controllers.split(',')
    unknown = [name for name in names if name not in PRESETS]
    if unknown:
        ap.error(f'unknown controller(s) {", ".join(unknown)} (known: {", ".join(PRESETS)})')
    shape = (len(edges) - 1,)
    total, safe = np.zeros(shape, int), np.zeros(shape, int)
    entered = {name: np.zeros(shape, int) for name in names}
    harmed = {name: np.zeros(shape, int) for name in names}
    for seed in (int(s) for s in args.seeds.split(',')):
        settings = CampaignSettings(seed=seed, n=args.n)
        if args.camera == 'noisy':
            settings = dataclasses.replace(settings, perception=dict(NOISY_CAMERA))
        for family in args.families.split(','):
            seeds = [encounter_seed(seed, family, i) for i in range(args.n)]
            spec = build_spec(family, seeds, settings, law)
            none_entered, top = no_avoidance_top_speed(spec, settings.rejoin_tolerance)
            where = speed_bin(top, law.params.v_r_max, edges)
            total += np.bincount(where, minlength=shape[0])
            safe += np.bincount(where[~none_entered], minlength=shape[0])
            for name in names:
                run = run_spec(spec, controller=PRESETS[name],
                               rejoin_tolerance=settings.rejoin_tolerance)
                hit = run.entered_anti_target
                entered[name] += np.bincount(where[hit], minlength=shape[0])
                harmed[name] += np.bincount(where[hit & ~none_entered], minlength=shape[0])
            print(f'# seed {seed} {family}: {spec.n} encounters', flush=True)
    print(f'\ncamera {args.camera}, seeds {args.seeds}, n {args.n} per family, families '
          f'{args.families}; V_r,max = {law.params.v_r_max:g} m/s')
    head = ' | '.join(f'{name}: harm (count) / enters T' for name in names)
    print(f'| top obstacle speed / V_r,max | encounters | no avoidance outside T | {head} |')
    print('|---|---:|---:|' + '---:|' * len(names))
    for k in range(shape[0]):
        cells = ' | '.join(f'{_pct(harmed[name][k], safe[k])} ({harmed[name][k]}) / '
                           f'{_pct(entered[name][k], total[k])}' for name in names)
        print(f'| {edges[k]:g}-{edges[k + 1]:g} | {total[k]} | {safe[k]} | {cells} |')
    cells = ' | '.join(f'{_pct(int(harmed[name].sum()), int(safe.sum()))} '
                       f'({int(harmed[name].sum())}) / '
                       f'{_pct(int(entered[name].sum()), int(total.sum()))}' for name in names)
    print(f'| all | {int(total.sum())} | {int(safe.sum())} | {cells} |')


if __name__ == '__main__':
    main()
