"""Batch closed-loop simulator against the scalar pure-core loop, on the same encounters.

Usage: .venv/bin/python bench/batch_vs_scalar.py [--n 10000] [--duration 30] [--rate 50]
       [--family crossing|all] [--camera ideal|noisy] [--scalar-n 20] [--controller node|paper]

Builds N campaign encounters (the campaign's sampler, seed 1), runs them all through
core.batch (one time loop over arrays) and the first --scalar-n of them through
core.simulate.simulate (one encounter at a time), checks that both give the same rho_min and
outcome on the shared encounters, and prints both times and their ratio. The scalar loop is
slow (about 0.5 s per 30 s encounter), so by default it runs on a subset and its time for all N
is extrapolated from the measured per-encounter time; --scalar-n N measures it on all.
"""

import argparse
import os
import platform
import time

import numpy as np

from loom_avoid_ros.campaign import FAMILIES
from loom_avoid_ros.campaign.sampling import encounter_mapping_for, encounter_seed
from loom_avoid_ros.campaign.settings import CampaignSettings, controller_configs, load_law_parts
from loom_avoid_ros.core import scenario_from_mapping, simulate
from loom_avoid_ros.core.batch import simulate_batch


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--n', type=int, default=10000)
    ap.add_argument('--duration', type=float, default=30.0)
    ap.add_argument('--rate', type=float, default=50.0)
    ap.add_argument('--family', default='crossing', help="a family, or 'all' (N split evenly)")
    ap.add_argument('--camera', choices=('ideal', 'noisy'), default='ideal')
    ap.add_argument('--scalar-n', type=int, default=20)
    ap.add_argument('--controller', choices=('node', 'paper'), default='node')
    args = ap.parse_args()

    families = FAMILIES if args.family == 'all' else (args.family,)
    perception = ({'los_noise_std': 0.01, 'los_rate_noise_std': 0.02, 'loom_noise_std': 0.05,
                   'delay': 0.06, 'dropout': 0.05} if args.camera == 'noisy' else {})
    settings = CampaignSettings(n=args.n, families=families, duration=args.duration,
                                control_rate=args.rate, perception=perception)
    law = load_law_parts(None)
    controller = controller_configs(law.controller)[args.controller]
    start = time.perf_counter()
    scenarios = []
    for k in range(args.n):
        family = families[k % len(families)]
        mapping = encounter_mapping_for(family, encounter_seed(1, family, k), settings, law,
                                        controller)
        scenarios.append(scenario_from_mapping(mapping))
    build = time.perf_counter() - start
    steps = scenarios[0].steps
    print(f'{args.n} encounters ({", ".join(families)}), {args.duration:g} s at {args.rate:g} Hz '
          f'= {steps} steps each, {args.camera} camera, {args.controller} controller')
    print(f'machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, '
          f'load {os.getloadavg()[0]:.2f}; building the scenarios took {build:.1f} s')

    start = time.perf_counter()
    batch = simulate_batch(scenarios)
    t_batch = time.perf_counter() - start

    k = min(args.scalar_n, args.n)
    start = time.perf_counter()
    scalar = [simulate(s).summary for s in scenarios[:k]]
    t_scalar = time.perf_counter() - start
    per = t_scalar / max(k, 1)
    t_scalar_all = per * args.n

    rho_b = batch.rho_min[:k]
    rho_s = np.array([s['rho_min'] for s in scalar])
    same_t = all(bool(batch.entered_anti_target[i]) == s['entered_anti_target']
                 for i, s in enumerate(scalar))
    print(f'batch : {t_batch:8.2f} s for {args.n} encounters '
          f'({1e6 * t_batch / (args.n * steps):.3f} us per encounter-step)')
    label = 'measured' if k == args.n else f'extrapolated from {k} measured'
    print(f'scalar: {t_scalar_all:8.1f} s for {args.n} encounters ({label}: '
          f'{per:.3f} s per encounter)')
    print(f'ratio scalar / batch: {t_scalar_all / t_batch:.0f}x')
    print(f'agreement on the {k} shared encounters: max |rho_min batch - scalar| = '
          f'{np.max(np.abs(rho_b - rho_s)):.3g} m, same "entered T" outcome: {same_t}')
    print('target <= 10 s for 10,000 x 30 s x 50 Hz: '
          + ('met' if t_batch <= 10.0 * args.n * steps / (10000 * 1500) else 'NOT met')
          + ' (scaled to this run)')


if __name__ == '__main__':
    main()
