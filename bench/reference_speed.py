"""Full-information reference: the fast escape search against the exhaustive one and main's.

Usage: .venv/bin/python bench/reference_speed.py [--n 300] [--families head-on,pursuit]
       [--main REV]

Issue 14's figure (README's benchmark table): ``--n 1000 --families head-on,crossing,random
--main abd58bf``; ``--n 100 --families head-on,crossing,overtaking,zig-zag,random,crowd,pair
--main abd58bf`` covers every family (the single-obstacle ones against abd58bf's search, crowd
and pair against the exhaustive search).

For each family: the campaign's encounters (paper's gains, 30 s), ``run_reference`` with
``exhaustive=True`` (every candidate run with all its metrics) and by default (ranking metrics
only, early retirement, the full runs flown on the obstacle's precomputed track,
``core/reference_lean.py``), measured side by side in one run;
prints both CPU times of this process (``time.process_time``: less sensitive than the wall
clock to other processes sharing the cores), the ratio and whether the choices and the chosen
metrics are identical. With ``--main REV`` (e.g. ``main``) it also runs the default search of
``core/reference.py`` as it is at git revision REV (loaded from ``git show`` into this package,
so it runs on the same batch simulator) and prints this checkout's speed-up over it (single-
obstacle families only -- several-obstacle families skip it: a revision without the
multi-obstacle reference ranks the first obstacle alone). ``--families crowd,pair`` times
the several-obstacle search (the fast ranking over N obstacle tracks,
``core/reference_multi.py``) against the exhaustive one.
"""

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from loom_avoid_ros.campaign.sampling import build_spec, encounter_seed
from loom_avoid_ros.campaign.settings import CampaignSettings, load_law_parts
from loom_avoid_ros.core.reference import run_reference

PLAN = ('kind', 'start', 'heading', 'speed', 'trigger', 'side', 'flee')


def load_reference_at(rev):
    """``run_reference`` of core/reference.py at git revision ``rev`` (in this package)."""
    root = Path(__file__).resolve().parent.parent
    text = subprocess.run(['git', 'show', f'{rev}:loom_avoid_ros/core/reference.py'], cwd=root,
                          check=True, capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / 'reference_at_rev.py'
    path.write_text(text)
    name = 'loom_avoid_ros.core._reference_at_rev'
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module.run_reference


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--n', type=int, default=300)
    ap.add_argument('--families', default='head-on,crossing,overtaking,zig-zag,pursuit,random')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--main', default=None, metavar='REV',
                    help="also time core/reference.py's default search at this git revision")
    args = ap.parse_args()
    runs = [('exhaustive', lambda spec: run_reference(spec, exhaustive=True)),
            ('fast', run_reference)]
    if args.main:
        old = load_reference_at(args.main)
        runs.append(('main', old))
    settings = CampaignSettings(n=args.n, seed=args.seed)
    law = load_law_parts(None)
    print(f'{args.n} encounters per family, 30 s at 50 Hz; {os.cpu_count()} cores, '
          f'load {os.getloadavg()[0]:.2f}')
    total = {name: 0.0 for name, _ in runs}
    fast_single = 0.0   # the fast search on the families main is timed on
    for family in args.families.split(','):
        seeds = [encounter_seed(args.seed, family, i) for i in range(args.n)]
        spec = build_spec(family, seeds, settings, law)
        times, results = {}, {}
        for name, fn in runs:
            if name == 'main' and spec.n_obstacles > 1:
                continue
            start = time.process_time()
            results[name] = fn(spec)
            times[name] = time.process_time() - start
            total[name] += times[name]
            if spec.n_obstacles == 1 and name == 'fast':
                fast_single += times[name]
        a, b = results['exhaustive'], results['fast']
        same_plan = all(np.array_equal(getattr(a.plan, f), getattr(b.plan, f)) for f in PLAN)
        same_metrics = all(np.array_equal(x, getattr(b.summary, k), equal_nan=True)
                           for k, x in a.summary.metrics().items())
        print(f'{family:10s} searched {int(a.searched.sum()):5d}: exhaustive '
              f'{times["exhaustive"]:7.1f} s CPU, fast {times["fast"]:7.1f} s CPU, '
              f'{times["exhaustive"] / times["fast"]:4.1f}x; same choices {same_plan}, '
              f'same metrics {same_metrics}', flush=True)
        if args.main and 'main' in results:
            c = results['main']
            same_main = all(np.array_equal(getattr(c.plan, f), getattr(b.plan, f))
                            for f in PLAN)
            print(f'{"":10s} {args.main}: {times["main"]:7.1f} s CPU, this checkout '
                  f'{times["main"] / times["fast"]:4.2f}x faster; same choices {same_main}',
                  flush=True)
    print(f'all families: exhaustive {total["exhaustive"]:.1f} s CPU, '
          f'fast {total["fast"]:.1f} s CPU, '
          f'{total["exhaustive"] / total["fast"]:.2f}x; load now {os.getloadavg()[0]:.2f}')
    if args.main and total['main']:
        print(f'single-obstacle families: {args.main} {total["main"]:.1f} s CPU, this checkout '
              f'{fast_single:.1f} s CPU, {total["main"] / fast_single:.2f}x faster '
              f'(issue 14 target >= 3x the search of the day it was filed, abd58bf: '
              f'{"met" if total["main"] / fast_single >= 3.0 else "not met"})')


if __name__ == '__main__':
    main()
