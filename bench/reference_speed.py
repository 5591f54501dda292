"""Full-information reference: the fast escape search against the exhaustive one.

Usage: .venv/bin/python bench/reference_speed.py [--n 300] [--families head-on,pursuit]

For each family: the campaign's encounters (paper's gains, 30 s), ``run_reference`` with
``exhaustive=True`` (every candidate run with all its metrics) and by default (ranking metrics
only, early retirement, only the winners run in full), measured side by side in one run;
prints both CPU times of this process (``time.process_time``: less sensitive than the wall
clock to other processes sharing the cores), the ratio and whether the choices and the chosen
metrics are identical.
"""

import argparse
import os
import time

import numpy as np

from loom_avoid_ros.campaign.sampling import build_spec, encounter_seed
from loom_avoid_ros.campaign.settings import CampaignSettings, load_law_parts
from loom_avoid_ros.core.reference import run_reference

PLAN = ('kind', 'start', 'heading', 'speed', 'trigger', 'side', 'flee')


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--n', type=int, default=300)
    ap.add_argument('--families', default='head-on,crossing,overtaking,zig-zag,pursuit,random')
    ap.add_argument('--seed', type=int, default=1)
    args = ap.parse_args()
    settings = CampaignSettings(n=args.n, seed=args.seed)
    law = load_law_parts(None)
    print(f'{args.n} encounters per family, 30 s at 50 Hz; {os.cpu_count()} cores, '
          f'load {os.getloadavg()[0]:.2f}')
    total = {'exhaustive': 0.0, 'fast': 0.0}
    for family in args.families.split(','):
        seeds = [encounter_seed(args.seed, family, i) for i in range(args.n)]
        spec = build_spec(family, seeds, settings, law)
        times, results = {}, {}
        for name, exhaustive in (('exhaustive', True), ('fast', False)):
            start = time.process_time()
            results[name] = run_reference(spec, exhaustive=exhaustive)
            times[name] = time.process_time() - start
            total[name] += times[name]
        a, b = results['exhaustive'], results['fast']
        same_plan = all(np.array_equal(getattr(a.plan, f), getattr(b.plan, f)) for f in PLAN)
        same_metrics = all(np.array_equal(x, getattr(b.summary, k), equal_nan=True)
                           for k, x in a.summary.metrics().items())
        print(f'{family:10s} searched {int(a.searched.sum()):5d}: exhaustive '
              f'{times["exhaustive"]:7.1f} s CPU, fast {times["fast"]:7.1f} s CPU, '
              f'{times["exhaustive"] / times["fast"]:4.1f}x; same choices {same_plan}, '
              f'same metrics {same_metrics}', flush=True)
    print(f'all families: exhaustive {total["exhaustive"]:.1f} s CPU, '
          f'fast {total["fast"]:.1f} s CPU, '
          f'{total["exhaustive"] / total["fast"]:.2f}x; load now {os.getloadavg()[0]:.2f}')


if __name__ == '__main__':
    main()
