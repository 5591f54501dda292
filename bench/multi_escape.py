"""The speed policy and the combined escape heading on the campaign's encounters (batch core).

Usage:
  .venv/bin/python bench/multi_escape.py [--families crowd,pair] [--n 300] [--seeds 1,2,3]
      [--camera ideal|noisy] [--variants default,single,max,max-single]

Variants of the default ``threat`` controller: ``default`` (speed_policy widen, the combined
escape heading of core.multi_escape), ``single`` (widen, the escape heading of the obstacle
acted on alone: ``selection.combine_escape: false``), ``max`` (speed_policy max, combined),
``max-single`` (the default before 2026-12-21). Per family, variant and seed: T entries, harm
(T entered where no avoidance stays outside T) and the p50 of the max tracking error; then the
sums over the seeds. Encounters are the campaign's (``loom_avoid_ros.campaign``, same seeds).
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from loom_avoid_ros.campaign import NOISY_CAMERA
from loom_avoid_ros.campaign.sampling import build_spec, encounter_seed
from loom_avoid_ros.campaign.settings import CampaignSettings, load_law_parts
from loom_avoid_ros.core.batch import run_spec
from loom_avoid_ros.core.multi_threat import SelectionConfig

VARIANTS = {
    'default': ({}, True),
    'single': ({}, False),
    'max': ({'speed_policy': 'max'}, True),
    'max-single': ({'speed_policy': 'max'}, False),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--families', default='crowd,pair')
    ap.add_argument('--n', type=int, default=300)
    ap.add_argument('--seeds', default='1,2,3')
    ap.add_argument('--camera', choices=('ideal', 'noisy'), default='ideal')
    ap.add_argument('--variants', default=','.join(VARIANTS))
    args = ap.parse_args()
    law = load_law_parts(None)
    variants = args.variants.split(',')
    for name in variants:
        if name not in VARIANTS:
            raise SystemExit(f'unknown variant {name!r} (known: {", ".join(VARIANTS)})')
    perception = dict(NOISY_CAMERA) if args.camera == 'noisy' else {}
    totals: dict[tuple[str, str], np.ndarray] = {}
    print(f'{"family":10s} {"variant":11s} {"seed":>4s} {"T":>5s} {"harm":>5s} {"dev p50":>8s}')
    for family in args.families.split(','):
        for seed in (int(s) for s in args.seeds.split(',')):
            settings = CampaignSettings(seed=seed, n=args.n, perception=perception)
            seeds = [encounter_seed(seed, family, i) for i in range(args.n)]
            spec = build_spec(family, seeds, settings, law)
            none = run_spec(spec, avoidance=False, controller=law.controller,
                            rejoin_tolerance=settings.rejoin_tolerance).entered_anti_target
            for name in variants:
                changes, combine = VARIANTS[name]
                run = dataclasses.replace(spec, selection=SelectionConfig(
                    combine_escape=combine)) if spec.n_obstacles > 1 else spec
                out = run_spec(run, controller=law.controller.replace(**changes),
                               rejoin_tolerance=settings.rejoin_tolerance)
                entered = out.entered_anti_target
                row = np.array([entered.sum(), (entered & ~none).sum(), args.n])
                totals[(family, name)] = totals.get((family, name), 0) + row
                print(f'{family:10s} {name:11s} {seed:4d} {row[0]:5d} {row[1]:5d} '
                      f'{np.median(out.max_tracking_error):8.2f}', flush=True)
    print('\nsums over the seeds: T entered / harm of n')
    for (family, name), (t, h, n) in totals.items():
        print(f'{family:10s} {name:11s} T {t:4d} ({100 * t / n:4.1f} %)  '
              f'harm {h:3d} ({100 * h / n:4.2f} %)  of {n}')


if __name__ == '__main__':
    main()
