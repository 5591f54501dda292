"""Campaign scale: 2 workers against 1, a dask LocalCluster against processes, RSS, 10⁶.

Usage: .venv/bin/python bench/campaign_scale.py [--n 2000] [--family head-on]
       [--controllers node] [--workers 2] [--chunk 1000] [--no-dask]
       [--rss 10000,100000] [--million N] [--scheduler tcp://host:8786]

One family, one controller set, no ideal-actuator re-check, 30 s encounters at 50 Hz:

* ``--n`` encounters serially, in ``--workers`` local processes and on a dask ``LocalCluster``
  of as many single-threaded worker processes (its start-up timed apart), side by side in one
  run; every per-encounter result is checked equal to the serial run's, and the time for 10⁶
  encounters is extrapolated from each.
* ``--rss``: each size in a fresh process (``--workers`` processes, ``--chunk``), its peak RSS
  (parent and the largest worker) and the bytes per encounter it adds.
* ``--million N``: N encounters measured (with ``--workers`` processes or ``--scheduler``),
  with its peak RSS; takes a while, run it in the background.

The machine's load average is printed with every figure: other processes on the cores shrink
the ratios, so read them with it.
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import time

from loom_avoid_ros.campaign.run import run_campaign
from loom_avoid_ros.campaign.settings import CampaignSettings

MILLION = 1_000_000


def settings_for(args, n):
    return CampaignSettings(n=n, families=(args.family,), ideal_check=False,
                            controllers=tuple(args.controllers.split(',')))


def comparable(result):
    doc = result.to_dict()
    for key in ('created', 'wall_time', 'timing'):
        doc.pop(key)
    return doc


def load():
    return f'load {os.getloadavg()[0]:.1f}'


def peak_rss_mb():
    """Peak RSS of this process and of its largest waited-for child [MB]."""
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    return own, child


def timed(label, settings, **kw):
    start = time.perf_counter()
    result = run_campaign(settings, **kw)
    seconds = time.perf_counter() - start
    per = seconds / settings.n
    print(f'  {label:34s} {seconds:8.1f} s  {per * 1e3:6.2f} ms/encounter  '
          f'10⁶ extrapolated {per * MILLION / 3600:5.2f} h  ({load()})', flush=True)
    return seconds, result


def spin(loops):
    """A pure-Python busy loop; returns its wall time [s]."""
    start = time.perf_counter()
    total = 0
    for i in range(loops):
        total += i
    return time.perf_counter() - start


def ceiling(workers, loops=10_000_000):
    """What ``workers`` processes gain on this machine now: busy loops, serial vs at once."""
    import multiprocessing

    with multiprocessing.get_context('spawn').Pool(workers) as pool:
        pool.map(spin, [1] * workers)  # started and imported before timing
        start = time.perf_counter()
        for _ in range(workers):
            spin(loops)
        serial = time.perf_counter() - start
        start = time.perf_counter()
        pool.map(spin, [loops] * workers)
        parallel = time.perf_counter() - start
    return serial / parallel


def compare(args):
    settings = settings_for(args, args.n)
    print(f'{args.n} {args.family} encounters x 30 s at 50 Hz, controllers {args.controllers}, '
          f'chunk {args.chunk}; {os.cpu_count()} cores, {load()}', flush=True)
    print(f'  ceiling: {args.workers} busy-loop processes vs 1 on this machine now: '
          f'{ceiling(args.workers):.2f}x ({load()})', flush=True)
    serial, reference = timed('serial (1 process)', settings, chunk=args.chunk)
    reference = comparable(reference)
    procs, result = timed(f'{args.workers} local processes', settings,
                          workers=args.workers, chunk=args.chunk)
    same = comparable(result) == reference
    print(f'  speed-up of {args.workers} processes vs 1: {serial / procs:.2f}x; '
          f'same results: {same}; ceiling now {ceiling(args.workers):.2f}x', flush=True)
    if args.no_dask:
        return
    from distributed import LocalCluster

    start = time.perf_counter()
    with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        boot = time.perf_counter() - start
        print(f'  LocalCluster start ({args.workers} workers): {boot:.1f} s', flush=True)
        dask, result = timed(f'dask LocalCluster, {args.workers} workers', settings,
                             chunk=args.chunk, scheduler=cluster.scheduler_address)
    same = comparable(result) == reference
    print(f'  dask LocalCluster vs {args.workers} processes: {procs / dask:.2f}x the speed '
          f'({(procs / (dask + boot)):.2f}x counting its start-up); vs serial '
          f'{serial / dask:.2f}x; same results: {same}', flush=True)


def rss_child(args):
    settings = settings_for(args, args.rss_child)
    base = peak_rss_mb()[0]
    start = time.perf_counter()
    result = run_campaign(settings, workers=args.workers, chunk=args.chunk,
                          scheduler=args.scheduler)
    seconds = time.perf_counter() - start
    own, child = peak_rss_mb()
    print(json.dumps({'n': settings.n, 'seconds': seconds, 'base_mb': base, 'peak_mb': own,
                      'worker_peak_mb': child,
                      'anti_target_rate': result.controllers[settings.controllers[0]][
                          'anti_target_rate'], 'load': os.getloadavg()[0]}))


def rss(args):
    sizes = [int(x) for x in args.rss.split(',')]
    print(f'peak RSS, {args.family}, controllers {args.controllers}, {args.workers} worker(s), '
          f'chunk {args.chunk}, each size in a fresh process:', flush=True)
    rows = []
    for n in sizes:
        cmd = [sys.executable, __file__, '--rss-child', str(n), '--family', args.family,
               '--controllers', args.controllers, '--workers', str(args.workers),
               '--chunk', str(args.chunk)]
        if args.scheduler:
            cmd += ['--scheduler', args.scheduler]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        row = json.loads(out.strip().splitlines()[-1])
        rows.append(row)
        print(f'  n {n:8d}: parent peak {row["peak_mb"]:7.1f} MB (after imports '
              f'{row["base_mb"]:.1f}), largest worker {row["worker_peak_mb"]:7.1f} MB, '
              f'{row["seconds"]:7.1f} s (load {row["load"]:.1f})', flush=True)
    for a, b in zip(rows, rows[1:]):
        per = (b['peak_mb'] - a['peak_mb']) * 1024 * 1024 / (b['n'] - a['n'])
        print(f'  parent: {per:.0f} bytes per added encounter from {a["n"]} to {b["n"]} '
              f'(10⁶: ~{a["peak_mb"] + per * (MILLION - a["n"]) / 2**20:.0f} MB)')


def million(args):
    settings = settings_for(args, args.million)
    where = (f'scheduler {args.scheduler}' if args.scheduler
             else f'{args.workers} local processes')
    print(f'{args.million} {args.family} encounters x 30 s at 50 Hz, controllers '
          f'{args.controllers}, {where}, chunk {args.chunk}; {load()} at start', flush=True)
    start = time.perf_counter()
    result = run_campaign(settings, workers=args.workers, chunk=args.chunk,
                          scheduler=args.scheduler,
                          log=lambda line: print(line, flush=True))
    seconds = time.perf_counter() - start
    own, child = peak_rss_mb()
    agg = result.controllers[settings.controllers[0]]
    print(f'measured: {seconds:.0f} s ({seconds / 3600:.2f} h, '
          f'{seconds / settings.n * 1e3:.2f} ms/encounter); parent peak RSS {own:.0f} MB, '
          f'largest worker {child:.0f} MB; T entered {agg["anti_target_rate"]:.4%} '
          f'(95% CI {agg["anti_target_ci95"]}), collisions {agg["collision_rate"]:.4%}; '
          f'{load()} at the end', flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--n', type=int, default=2000)
    ap.add_argument('--family', default='head-on')
    ap.add_argument('--controllers', default='node')
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--chunk', type=int, default=1000)
    ap.add_argument('--no-dask', action='store_true')
    ap.add_argument('--rss')
    ap.add_argument('--rss-child', type=int, help=argparse.SUPPRESS)
    ap.add_argument('--million', type=int)
    ap.add_argument('--scheduler')
    args = ap.parse_args()
    if args.rss_child:
        rss_child(args)
    elif args.million:
        million(args)
    elif args.rss:
        rss(args)
    else:
        compare(args)


if __name__ == '__main__':
    main()
