"""Compare controllers on campaign-like encounters with the batch simulator (the nodes' code).

Usage:
  .venv/bin/python bench/controller_tuning.py [--n 400] [--seed 11] [--camera ideal|noisy]
      [--controllers none,hysteresis,threat] [--set field=value ...] [--no-reference]
      [--extra near-miss,lanes]

Per family and controller: T entry, harm (share of the encounters where ``none`` stays outside T
that the controller makes enter T), T entry where the full-information reference avoids
(``ref-avoid``), p50 of the max tracking error (all, and where ``none`` was safe). Families: the
campaign's (head-on, crossing, overtaking, zig-zag, random; sampled exactly as
``loom_avoid_ros.campaign`` does, from ``--seed``), and, with ``--extra``, near misses (aim
offset 1-3 m either side, approach angle 0-180 deg either side, 0.1-2 m/s) and parallel lanes
(head-on and overtaking, 0.8-2.5 m apart either side). The reference's outcome is cached under
/tmp (it takes minutes). ``--set`` changes fields of the ``threat`` controller (tuning).
"""

from __future__ import annotations

import argparse
import math
import pickle
import time
from pathlib import Path

import numpy as np

from loom_avoid_ros.campaign import NOISY_CAMERA
from loom_avoid_ros.campaign.sampling import encounter_mapping_for, encounter_seed
from loom_avoid_ros.campaign.settings import CampaignSettings, load_law_parts
from loom_avoid_ros.core.batch import BatchSpec, run_spec
from loom_avoid_ros.core.controller import PRESETS, ControllerConfig
from loom_avoid_ros.core.encounters import encounter_mapping
from loom_avoid_ros.core.reference import run_reference
from loom_avoid_ros.core.scenario import scenario_from_mapping

FAMILIES = ('head-on', 'crossing', 'overtaking', 'zig-zag', 'random')
EXTRA = ('near-miss', 'lanes')
CACHE = Path('/tmp/loom_controller_tuning')


def _extra_mapping(family: str, index: int, seed: int, settings: CampaignSettings, law,
                   perception) -> dict:
    """Near misses and parallel lanes, drawn from their own seeds."""
    u = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(
        100 + EXTRA.index(family), index))).random(5)
    side = 1.0 if u[1] < 0.5 else -1.0
    if family == 'near-miss':
        kind, angle = 'crossing', side * math.pi * u[2]
        speed = 0.1 + 1.9 * u[0]
        miss = (1.0 + 2.0 * u[3]) * (1.0 if u[4] < 0.5 else -1.0)
    else:
        kind = 'head-on' if u[2] < 0.5 else 'overtaking'
        angle = math.pi if kind == 'head-on' else 0.0
        speed = 0.1 + 1.9 * u[0] if kind == 'head-on' else 0.6 + 1.4 * u[0]
        miss = side * (0.8 + 1.7 * u[3])
    t_conflict = 3.0 + 7.0 * u[4]
    # start at least 2.5 m away (as the campaign does)
    ux, uy = -math.cos(angle), math.sin(angle)
    ax, ay = settings.mission_speed + speed * ux, speed * uy
    bx, by = -miss * uy, miss * ux
    qa, qb = ax * ax + ay * ay, ax * bx + ay * by
    disc = qb * qb - qa * (bx * bx + by * by - 2.5 ** 2)
    if qa > 0.0 and disc > 0.0:
        t_conflict = max(t_conflict, (-qb + math.sqrt(disc)) / qa)
    t_conflict = min(t_conflict, 22.5)
    eseed = int(np.random.SeedSequence(seed, spawn_key=(200, index)).generate_state(1)[0])
    return encounter_mapping(
        kind, speed=speed, angle=angle, miss=miss, seed=eseed, duration=settings.duration,
        t_conflict=t_conflict, mission_speed=settings.mission_speed,
        control_rate=settings.control_rate, perception=perception,
        params=law.params.as_dict(), turn_rate=law.params.psi_dot_o_max,
        tracking={'k_heading': law.tracking.k_heading, 'k_speed': law.tracking.k_speed})


def build_spec(family: str, n: int, seed: int, camera: str) -> BatchSpec:
    """The family's first ``n`` encounters of campaign ``seed``."""
    perception = dict(NOISY_CAMERA) if camera == 'noisy' else {}
    settings = CampaignSettings(seed=seed, n=n, perception=perception)
    law = load_law_parts(None)
    if family in EXTRA:
        maps = [_extra_mapping(family, i, seed, settings, law, perception or None)
                for i in range(n)]
    else:
        maps = [encounter_mapping_for(family, encounter_seed(seed, family, i), settings, law)
                for i in range(n)]
    return BatchSpec.from_scenarios([scenario_from_mapping(m, f'{family} {i}')
                                     for i, m in enumerate(maps)])


def reference_entered(family: str, n: int, seed: int, spec: BatchSpec) -> np.ndarray:
    """Whether the full-information reference enters T (cached; the camera does not matter)."""
    CACHE.mkdir(exist_ok=True)
    path = CACHE / f'ref_{family}_{seed}_{n}.pkl'
    if path.exists():
        return pickle.loads(path.read_bytes())
    out = run_reference(spec).summary.entered_anti_target.astype(bool)
    path.write_bytes(pickle.dumps(out))
    return out


def controllers(names: list[str], changes: dict[str, object]) -> dict[str, ControllerConfig]:
    out = {}
    for name in names:
        if name == 'none':
            out[name] = PRESETS['threat']
        else:
            base = name.split('+')[0]
            out[name] = ControllerConfig.preset(base, **(changes if base == 'threat' else {}))
    return out


def _parse_set(items: list[str]) -> dict[str, object]:
    out: dict[str, object] = {}
    for item in items:
        key, value = item.split('=', 1)
        try:
            out[key] = float(value)
        except ValueError:
            out[key] = value
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--n', type=int, default=400)
    ap.add_argument('--seed', type=int, default=11)
    ap.add_argument('--camera', choices=('ideal', 'noisy'), default='ideal')
    ap.add_argument('--controllers', default='none,hysteresis,threat')
    ap.add_argument('--families', default=','.join(FAMILIES))
    ap.add_argument('--extra', default='', help='near-miss,lanes')
    ap.add_argument('--set', nargs='*', default=[], help='threat controller field=value')
    ap.add_argument('--no-reference', action='store_true')
    args = ap.parse_args()
    families = [f for f in args.families.split(',') if f] + [f for f in args.extra.split(',')
                                                             if f]
    configs = controllers(args.controllers.split(','), _parse_set(args.set))
    print(f'n={args.n} seed={args.seed} camera={args.camera} set={args.set}')
    print(f'{"family":11s} {"controller":11s} {"T entry":>8s} {"harm":>7s} {"ref-avoid":>9s} '
          f'{"ref":>6s} {"dev p50":>7s} {"dev|safe":>8s} {"eng|safe":>8s} {"rho p5":>6s}')
    pooled: dict[str, list] = {}
    for family in families:
        start = time.perf_counter()
        spec = build_spec(family, args.n, args.seed, args.camera)
        ref = (np.zeros(args.n, bool) if args.no_reference
               else reference_entered(family, args.n, args.seed,
                                      spec if args.camera == 'ideal' else
                                      build_spec(family, args.n, args.seed, 'ideal')))
        res = {}
        for name, cfg in configs.items():
            res[name] = run_spec(spec, avoidance=name != 'none', controller=cfg)
        safe = ~res['none'].entered_anti_target if 'none' in res else np.ones(args.n, bool)
        for name, r in res.items():
            t = r.entered_anti_target.astype(bool)
            dev = r.max_tracking_error
            harm = np.mean(t[safe]) if safe.any() else math.nan
            ra = np.mean(t[~ref])
            pooled.setdefault(name, []).append((t, safe, ref, dev))
            print(f'{family:11s} {name:11s} {np.mean(t):8.2%} {harm:7.2%} {ra:9.2%} '
                  f'{np.mean(ref):6.2%} {np.median(dev):7.2f} '
                  f'{np.median(dev[safe]) if safe.any() else math.nan:8.2f} '
                  f'{np.mean(r.engagements[safe] > 0) if safe.any() else math.nan:8.2%} '
                  f'{np.percentile(r.rho_min, 5):6.2f}')
        print(f'   ({time.perf_counter() - start:.0f} s)', flush=True)
    for name, rows in pooled.items():
        t = np.concatenate([x[0] for x in rows])
        safe = np.concatenate([x[1] for x in rows])
        ref = np.concatenate([x[2] for x in rows])
        dev = np.concatenate([x[3] for x in rows])
        print(f'{"pooled":11s} {name:11s} {np.mean(t):8.2%} {np.mean(t[safe]):7.2%} '
              f'{np.mean(t[~ref]):9.2%} {np.mean(ref):6.2%} {np.median(dev):7.2f} '
              f'{np.median(dev[safe]):8.2f}')


if __name__ == '__main__':
    main()
