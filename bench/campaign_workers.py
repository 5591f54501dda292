"""Campaign wall time: serial against local worker processes, on the same encounters.

Usage: .venv/bin/python bench/campaign_workers.py [--n 200] [--families head-on,crossing]
       [--workers 2] [--chunk 100]

Runs the campaign once serially and once with ``--workers`` processes, side by side in one
run, checks that every per-encounter result is the same and prints both times and the ratio.
The machine's load is printed too: other processes on the cores shrink the ratio.
"""

import argparse
import os
import time

from loom_avoid_ros.campaign.run import run_campaign
from loom_avoid_ros.campaign.settings import CampaignSettings


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--n', type=int, default=200)
    ap.add_argument('--families', default='head-on,crossing,pursuit,near-miss')
    ap.add_argument('--duration', type=float, default=30.0)
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--chunk', type=int, default=100)
    args = ap.parse_args()
    settings = CampaignSettings(n=args.n, duration=args.duration,
                                families=tuple(args.families.split(',')))
    print(f'{len(settings.families)} families x {args.n} encounters x {args.duration:g} s, '
          f'{len(settings.controllers)} controllers; {os.cpu_count()} cores, '
          f'load {os.getloadavg()[0]:.2f}')
    times, docs = {}, {}
    for workers in (1, args.workers):
        start = time.perf_counter()
        result = run_campaign(settings, workers=workers, chunk=args.chunk)
        times[workers] = time.perf_counter() - start
        doc = result.to_dict()
        for key in ('created', 'wall_time', 'timing'):
            doc.pop(key)
        docs[workers] = doc
        print(f'workers {workers}: {times[workers]:7.1f} s')
    print(f'speed-up with {args.workers} workers: {times[1] / times[args.workers]:.2f}x; '
          f'same results: {docs[1] == docs[args.workers]}; load now {os.getloadavg()[0]:.2f}')


if __name__ == '__main__':
    main()
