"""Measure the candidate engagement / side / speed rules on a grid of encounters (pure core).

Usage: .venv/bin/python bench/engagement_rules.py [--noise] [--quick] [--jobs N]

The hysteresis-family rows take --side-rule / --speed-policy (default hold / max, the
``hysteresis`` preset); the ``threat`` rows are whole controllers (the nodes' default, and
variants). ``bench/controller_tuning.py`` compares the controllers on campaign encounters.

Prints, per rule set: collisions, mean engaged time, engagements per encounter (toggling),
u_ca sign flips per engaged second (chatter), rho_min percentiles and median tracking error.
The encounter grid: head-on, crossing from 135/90/45 deg, overtaking, pursuit from 120 deg
and zig-zag from 150 deg, obstacle speeds 0.2-1.4 m/s, aimed 0 and 0.3 m off the robot.
"""

import argparse
import math
from multiprocessing import Pool
import time

import numpy as np

from loom_avoid_ros.core import scenario_from_mapping, simulate
from loom_avoid_ros.core.encounters import encounter_mapping

NO_HOLD = dict(release_hold=0.0)
RULES = {
    'always (paper as printed)': dict(engagement='always', **NO_HOLD),
    'approaching (l < 0)': dict(engagement='approaching', **NO_HOLD),
    'conflict (l <= -beta/gamma)': dict(engagement='conflict', **NO_HOLD),
    'hysteresis 3 s / 6 s': dict(engagement='hysteresis', engage_ttc=3, release_ttc=6,
                                 **NO_HOLD),
    'hysteresis 5 s / 10 s': dict(engagement='hysteresis', engage_ttc=5, release_ttc=10,
                                  **NO_HOLD),
    'hysteresis 8 s / 16 s': dict(engagement='hysteresis', engage_ttc=8, release_ttc=16,
                                  **NO_HOLD),
    'hysteresis 8 s / 16 s, hold 1 s': dict(engagement='hysteresis', engage_ttc=8,
                                            release_ttc=16, release_hold=1.0),
    'hysteresis 8 s / l=0, hold 1 s': dict(engagement='hysteresis', engage_ttc=8,
                                           release_ttc=math.inf, release_hold=1.0),
    'hysteresis 5 s / 10 s, hold 1 s': dict(engagement='hysteresis', engage_ttc=5,
                                            release_ttc=10, release_hold=1.0),
    # whole controllers: the threat rule with its escape steering (core.threat)
    'threat (default)': dict(engagement='threat', side_rule='escape', speed_policy='max'),
    'threat, engage hold 0.3 s': dict(engagement='threat', side_rule='escape',
                                      speed_policy='max', engage_hold=0.3),
    'threat, adaptive speed': dict(engagement='threat', side_rule='escape',
                                   speed_policy='adaptive'),
    'threat, widen speed': dict(engagement='threat', side_rule='escape',
                                speed_policy='widen'),
    'threat, rear_angle 0 (before)': dict(engagement='threat', side_rule='escape',
                                          speed_policy='max', rear_angle=0.0),
    'threat, law u_ca (side hold)': dict(engagement='threat', side_rule='hold',
                                         speed_policy='max'),
}


def encounters(noise, quick):
    perception = ({'los_noise_std': 0.01, 'los_rate_noise_std': 0.02, 'loom_noise_std': 0.05}
                  if noise else None)
    families = [('head-on', math.pi), ('crossing', math.radians(135)),
                ('crossing', math.radians(90)), ('crossing', math.radians(45)),
                ('overtaking', 0.0), ('pursuit', math.radians(120)),
                ('zig-zag', math.radians(150))]
    out = []
    for fam, ang in families:
        speeds = [0.6, 0.8, 1.0, 1.4] if fam == 'overtaking' else [0.2, 0.35, 0.5, 0.7, 1.0, 1.4]
        for v in speeds[::2] if quick else speeds:
            for miss in (0.0, 0.3):
                out.append(encounter_mapping(fam, speed=v, angle=ang, miss=miss,
                                             perception=perception))
    return out


def run_one(job):
    mapping, controller = job
    result = simulate(scenario_from_mapping(dict(mapping, controller=controller)))
    c = result.columns
    u = c['u_ca'][c['engaged']]
    flips = int(np.count_nonzero(np.diff(np.sign(u)) != 0)) if u.size > 1 else 0
    return result.summary, flips


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--noise', action='store_true', help='noisy camera')
    ap.add_argument('--quick', action='store_true', help='every other speed')
    ap.add_argument('--jobs', type=int, default=2)
    ap.add_argument('--speed-policy', default='max')
    ap.add_argument('--side-rule', default='hold')
    args = ap.parse_args()
    encs = encounters(args.noise, args.quick)
    print(f'{len(encs)} encounters, speed policy {args.speed_policy}, side rule '
          f'{args.side_rule}, noise {args.noise}')
    print(f'{"rule":34s} {"coll":>5s} {"eng s":>6s} {"#eng":>5s} {"max":>4s} '
          f'{"flip/s":>6s} {"rho p5":>6s} {"p50":>5s} {"trk":>5s}')
    with Pool(args.jobs) as pool:
        for name, rule in RULES.items():
            start = time.perf_counter()
            ctl = {'speed_policy': args.speed_policy, 'side_rule': args.side_rule, **rule}
            res = pool.map(run_one, [(m, ctl) for m in encs])
            s = [r[0] for r in res]
            eng_time = sum(x['engaged_time'] for x in s)
            flips = sum(r[1] for r in res) / max(eng_time, 1e-9)
            rho = [x['rho_min'] for x in s]
            print(f'{name:34s} {sum(x["collided"] for x in s):5d} '
                  f'{eng_time / len(s):6.1f} {np.mean([x["engagements"] for x in s]):5.1f} '
                  f'{max(x["engagements"] for x in s):4d} {flips:6.2f} '
                  f'{np.percentile(rho, 5):6.2f} {np.median(rho):5.2f} '
                  f'{np.median([x["max_tracking_error"] for x in s]):5.2f}'
                  f'   ({time.perf_counter() - start:.0f} s)', flush=True)


if __name__ == '__main__':
    main()
