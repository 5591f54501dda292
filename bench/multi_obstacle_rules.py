"""Compare rules for several obstacles at once on random 2-4 obstacle encounters (pure core).

Usage: .venv/bin/python bench/multi_obstacle_rules.py [--n 300] [--seed 0] [--workers 1]
                                                      [--duration 20] [--noise] [--rules ...]

Each encounter: the robot on a straight mission along +x at 0.4 m/s; 2-4 obstacles, each an
encounter of a random family (head-on, crossing, near-miss, passing, zig-zag; core.encounters),
speed 0.2-1.0 m/s, approach angle, aim offset and conflict time 5-11 s drawn at random, so the
conflicts overlap. Rules (all on top of the one default ``threat`` controller):

* ``hold`` -- core.multi_threat's default: most threatening (threat class, then the earliest
  closest approach), switched only when another obstacle is clearly more threatening for a
  dwell time; side re-chosen on a switch only if the new obstacle needs it.
* ``hold, one escape heading`` -- the same, steering to the escape heading of the obstacle
  acted on alone (``combine_escape: false``; the default combines every threat's arc,
  core.multi_escape).
* ``hold, keep side`` -- the same, never re-choosing the side on a switch.
* ``hold, dwell 0.5 s``, ``hold, no dwell`` -- the dwell varied.
* ``greedy`` -- the most threatening obstacle, every step.
* ``loom`` -- the obstacle with the most negative loom (smallest TTC), every step.
* ``blend`` -- a combination of per-obstacle terms: every obstacle gets its own controller
  (own engagement, side, memory); the turn rate is the mean of the engaged controllers' turn
  rates (their u_ca averaged), the speed that of the first engaged one.
* ``none`` -- no avoidance (the baseline: how many encounters enter T anyway).

Prints per rule: T entries, collisions, harm (T entered although no avoidance stays out),
switches of the obstacle acted on per encounter, u_ca sign flips per encounter and per engaged
second, rho_min percentiles.
"""

from __future__ import annotations

import argparse
import math
import time
from multiprocessing import Pool
from typing import Any

import numpy as np

from loom_avoid_ros.core import (MultiPerception, SelectionConfig, scenario_from_mapping,
                                 simulate)
from loom_avoid_ros.core.control_loop import STOP_MODES
from loom_avoid_ros.core.encounters import encounter_mapping
from loom_avoid_ros.core.geometry import los_geometry
from loom_avoid_ros.core.metrics import summarize
from loom_avoid_ros.core.session import AvoidanceSession, OdometrySample
from loom_avoid_ros.core.unicycle import robot_step

RULES: dict[str, Any] = {
    'hold (default)': SelectionConfig(),
    'hold, one escape heading': SelectionConfig(combine_escape=False),
    'hold, keep side': SelectionConfig(reselect_side=False),
    'hold, dwell 0.5 s': SelectionConfig(switch_dwell=0.5),
    'hold, no dwell': SelectionConfig(switch_dwell=0.0),
    'greedy': SelectionConfig(rule='greedy'),
    'loom': SelectionConfig(rule='loom'),
    'blend': 'blend',
    'none': None,
}
FAMILIES = ('head-on', 'crossing', 'near-miss', 'passing', 'zig-zag')
NOISE = {'los_noise_std': 0.01, 'los_rate_noise_std': 0.02, 'loom_noise_std': 0.05}


def encounter(index: int, seed: int, duration: float, noise: bool) -> dict[str, Any]:
    """The mapping of random encounter ``index``."""
    rng = np.random.default_rng([seed, index])
    n = int(rng.integers(2, 5))
    entries = []
    base: dict[str, Any] = {}
    for k in range(n):
        family = str(rng.choice(FAMILIES))
        side = 1.0 if rng.random() < 0.5 else -1.0
        angle = side * rng.uniform(math.radians(30), math.radians(170))
        miss = rng.uniform(-0.5, 0.5)
        if family == 'near-miss':
            miss = side * rng.uniform(0.7, 1.5)
        mapping = encounter_mapping(family, speed=float(rng.uniform(0.2, 1.0)), angle=angle,
                                    miss=miss, seed=seed * 1000 + index * 10 + k,
                                    duration=duration, t_conflict=float(rng.uniform(5, 11)),
                                    perception=NOISE if noise else None)
        entries.append(dict(mapping['obstacle'], name=f'o{k + 1}_{family.replace("-", "_")}'))
        base = mapping
    base = dict(base)
    base.pop('obstacle')
    base['obstacles'] = entries
    base['name'] = f'multi_{index}'
    base['seed'] = seed * 1000 + index
    return base


def start_range(index: int, seed: int, duration: float) -> float:
    """The smallest initial robot-obstacle distance of encounter ``index`` [m]."""
    mapping = encounter(index, seed, duration, False)
    return min(math.hypot(o['start']['x'], o['start']['y']) for o in mapping['obstacles'])


def _flips(u_ca: np.ndarray, engaged: np.ndarray) -> int:
    """Sign changes of u_ca between consecutive engaged steps with |u_ca| > 0.05 rad/s."""
    signs = np.sign(u_ca[engaged & (np.abs(u_ca) > 0.05)])
    return int(np.count_nonzero(signs[1:] != signs[:-1]))


def simulate_blend(scenario: Any) -> dict[str, Any]:
    """Every obstacle its own controller; the mean of the engaged ones' turn rates."""
    dt, n = scenario.dt, scenario.steps
    names = scenario.obstacle_names
    obstacles = scenario.obstacles
    camera = MultiPerception(scenario.perception, names, seed=scenario.seed)
    sessions = [AvoidanceSession(params=scenario.params, controller=scenario.controller,
                                 tracking=scenario.tracking, mission=scenario.trajectory,
                                 dt=dt) for _ in names]
    robot = scenario.robot_start
    states = [o.start for o in obstacles]
    rho = np.zeros((n, len(names)))
    rho_dot = np.zeros((n, len(names)))
    u_ca, engaged = np.zeros(n), np.zeros(n, dtype=bool)
    for i in range(n):
        t = i * dt
        xy, vxy = robot.position_xy(), robot.velocity_xy()
        poses = [(o.position_xy(), o.velocity_xy()) for o in states]
        released = [m.scalar() for m in camera.observe(t, xy, vxy, robot.yaw, poses)
                    if bool(m.valid)]
        odom = OdometrySample(t, float(robot.x), float(robot.y), float(robot.yaw),
                              float(robot.v))
        cmds = []
        for name, session in zip(names, sessions):
            session.add_odometry(odom)
            mine = [m for m in released if m.obstacle_id == name]
            cmds.append(session.step(t, mine[-1] if mine else None))
        active = [c for c in cmds if c.engaged]
        if any(c.mode in STOP_MODES for c in cmds):
            v, omega = 0.0, 0.0
        elif active:
            v, omega = active[0].v, float(np.mean([c.omega for c in active]))
        else:
            v, omega = cmds[0].v, cmds[0].omega
        for session in sessions:
            session.loop.v_prev = v
        u_ca[i] = omega - cmds[0].u_tr if active else 0.0
        engaged[i] = bool(active)
        for j, (p, q) in enumerate(poses):
            g = los_geometry(xy, vxy, p, q)
            rho[i, j], rho_dot[i, j] = g.rho, g.rho_dot
        states = [o.model.step(s, t, dt, xy) for o, s in zip(obstacles, states)]
        robot = robot_step(robot, v, omega, dt, scenario.limits)
    summary = summarize(scenario.params, t=np.arange(n) * dt, rho=rho, rho_dot=rho_dot,
                        u_ca=u_ca, engaged=engaged, saturated=np.zeros(n, dtype=bool),
                        tracking_error=np.zeros(n), dt=dt)
    summary['flips'] = _flips(u_ca, engaged)
    summary['switches'] = summary['engaged_switches'] = math.nan
    return summary


def run_one(job: tuple[int, int, float, bool]) -> dict[str, dict[str, Any]]:
    """All rules on one encounter."""
    index, seed, duration, noise = job
    scenario = scenario_from_mapping(encounter(index, seed, duration, noise))
    out = {}
    for name, rule in RULES.items():
        if rule == 'blend':
            out[name] = simulate_blend(scenario)
            continue
        result = simulate(scenario, avoidance=rule is not None,
                          selection=rule if rule is not None else None)
        s = dict(result.summary)
        s['flips'] = _flips(result.columns['u_ca'], result.columns['engaged'])
        out[name] = s
    out['_n'] = {'obstacles': len(scenario.obstacles)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--n', type=int, default=300)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--duration', type=float, default=20.0)
    ap.add_argument('--workers', type=int, default=1)
    ap.add_argument('--noise', action='store_true', help='camera noise on all three inputs')
    ap.add_argument('--rules', nargs='*', default=None,
                    help=f'subset of the rules (default all; none is always run): {list(RULES)}')
    ap.add_argument('--progress', type=int, default=0,
                    help='print the table every this many encounters (workers 1)')
    ap.add_argument('--json', help='write every summary here')
    ap.add_argument('--from-json', help='re-print the table of a --json file (no runs)')
    ap.add_argument('--min-start-range', type=float, default=0.0,
                    help='leave out encounters with an obstacle starting closer than this [m]')
    args = ap.parse_args()
    if args.from_json:
        import json
        with open(args.from_json, encoding='utf-8') as f:
            results = json.load(f)
        for name in list(RULES):
            if name not in results[0]:
                del RULES[name]
        args.json = None
        table(results, args, 0.0)
        return
    if args.rules:
        for name in list(RULES):
            if name not in args.rules and name != 'none':
                del RULES[name]
    jobs = [(i, args.seed, args.duration, args.noise) for i in range(args.n)]
    start = time.perf_counter()
    results: list[dict[str, dict[str, Any]]] = []
    if args.workers > 1:
        with Pool(args.workers) as pool:
            results = pool.map(run_one, jobs, chunksize=4)
    else:
        for k, job in enumerate(jobs):
            results.append(run_one(job))
            if args.progress and (k + 1) % args.progress == 0 and k + 1 < len(jobs):
                table(results, args, time.perf_counter() - start)
    table(results, args, time.perf_counter() - start)


def table(results: list[dict[str, dict[str, Any]]], args: argparse.Namespace,
          wall: float) -> None:
    """Print the comparison of the rules over ``results``."""
    if args.min_start_range > 0.0:
        kept = [r for i, r in enumerate(results)
                if start_range(i, args.seed, args.duration) >= args.min_start_range]
        print(f'{len(results) - len(kept)} of {len(results)} encounters left out: an obstacle '
              f'starts within {args.min_start_range:g} m')
        results = kept
    counts = np.bincount([r['_n']['obstacles'] for r in results], minlength=5)[2:]
    print(f'{len(results)} encounters ({counts[0]} x 2, {counts[1]} x 3, {counts[2]} x 4 '
          f'obstacles), seed {args.seed}, {args.duration:g} s, noise {args.noise}; '
          f'{wall:.0f} s wall')
    none_entered = np.array([r['none']['entered_anti_target'] for r in results])
    header = (f'{"rule":<20} {"T entry":>8} {"collide":>8} {"harm":>5} {"switch/enc":>10} '
              f'{"eng.sw/enc":>10} '
              f'{"flips/enc":>9} {"flips/eng s":>11} {"rho p5":>7} {"rho p50":>7}')
    print(header)
    for name in RULES:
        rows = [r[name] for r in results]
        entered = np.array([s['entered_anti_target'] for s in rows])
        collided = sum(bool(s['collided']) for s in rows)
        harm = int(np.count_nonzero(entered & ~none_entered))
        switches = np.array([s.get('switches', math.nan) for s in rows], dtype=float)
        eswitches = np.array([s.get('engaged_switches', math.nan) for s in rows], dtype=float)
        flips = np.array([s['flips'] for s in rows], dtype=float)
        eng = sum(s['engaged_time'] for s in rows)
        rho = np.array([s['rho_min'] for s in rows])
        multi = name not in ('blend', 'none')
        sw = f'{np.mean(switches):.2f}' if multi else '-'
        esw = f'{np.mean(eswitches):.2f}' if multi else '-'
        print(f'{name:<20} {int(entered.sum()):>8} {collided:>8} {harm:>5} {sw:>10} {esw:>10} '
              f'{flips.mean():>9.2f} {flips.sum() / eng if eng else 0.0:>11.3f} '
              f'{np.percentile(rho, 5):>7.3f} {np.percentile(rho, 50):>7.3f}', flush=True)
    if args.json:
        import json
        from loom_avoid_ros.core.metrics import json_safe
        with open(args.json, 'w', encoding='utf-8') as f:
            json.dump([{k: json_safe(v) for k, v in r.items()} for r in results], f)


if __name__ == '__main__':
    main()
