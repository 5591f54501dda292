"""How fast ``evaluate`` re-runs a bag, against the targets of 200x (goal 1000x) real time.

Usage: .venv/bin/python bench/evaluate_speed.py [--bag BAG] [--repeat 3] [--rt]

Without ``--bag`` it first records a 30 s bag of the ROS loop (paper Scenario 1, 30 s long;
about 20 s of wall time, needs DDS: set ROS_DOMAIN_ID). Then it times, in this process, what
``python -m loom_avoid_ros evaluate`` does -- open and scan the .mcap, decode the needed topics,
re-run perception and the controller -- ``--repeat`` times (the first one cold: typestore
built, decoders generated), and prints the best and the cold time, the breakdown and the factor
over real time. It does not loop for a statistic: run it again when the machine is idle.
"""

import argparse
import os
from pathlib import Path
import random
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from quiet import add_rt_argument, apply_rt  # noqa: E402


def record_30s_bag(folder: Path) -> Path:
    from loom_avoid_ros.core.scenario import dump_scenario, load_scenario, resolve_scenario
    from loom_avoid_ros.demo import run_loop

    os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 101)))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    scenario = load_scenario(resolve_scenario('paper_scenario_1')).with_changes(duration=30.0)
    path = dump_scenario(scenario, folder / 'paper_scenario_1_30s.yaml')
    start = time.perf_counter()
    summary = run_loop(str(path), folder / 'run', record=True)
    print(f'recorded a {summary["sim_duration"]:g} s bag in {time.perf_counter() - start:.1f} s '
          f'of wall time ({summary["steps"]} steps)')
    return folder / 'run' / 'bag'


def once(bag_path: Path) -> dict:
    from loom_avoid_ros.bag.data import RunData, run_parameters
    from loom_avoid_ros.bag.evaluate import evaluate_run
    from loom_avoid_ros.bag.read import open_bag

    t0 = time.perf_counter()
    bag = open_bag(bag_path)
    t1 = time.perf_counter()
    run = RunData(bag)
    for key in ('robot', 'obstacle', 'odom'):
        run.poses(key)
    run.commands()
    for key in ('u_ca', 'u_tr', 'engaged'):
        run.debug(key)
    params = run_parameters(bag)
    t2 = time.perf_counter()
    result = evaluate_run(run, params)
    t3 = time.perf_counter()
    return {'scan': t1 - t0, 'decode': t2 - t1, 'rerun': t3 - t2, 'total': t3 - t0,
            'duration': result.duration, 'steps': result.steps, 'messages': bag.message_count,
            'omega_gap': result.agreement['omega']['max']}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--bag', type=Path, help='bag to evaluate (default: record a 30 s one)')
    parser.add_argument('--repeat', type=int, default=3)
    add_rt_argument(parser)
    args = parser.parse_args()
    print(apply_rt(args.rt))
    with tempfile.TemporaryDirectory() as tmp:
        bag = args.bag or record_30s_bag(Path(tmp))
        runs = [once(bag) for _ in range(max(args.repeat, 1))]
    cold, best = runs[0], min(runs, key=lambda r: r['total'])
    d = best['duration']
    print(f'bag: {d:g} s, {best["steps"]} steps, {best["messages"]} messages; '
          f'recomputed vs recorded |d omega| max {best["omega_gap"]:.3g} rad/s')
    for name, r in (('cold', cold), ('best', best)):
        print(f'{name}: {r["total"]:.3f} s = {d / r["total"]:.0f}x real time '
              f'(scan {r["scan"]:.3f} s, decode {r["decode"]:.3f} s, re-run {r["rerun"]:.3f} s '
              f'= {r["rerun"] / r["steps"] * 1e6:.0f} us/step)')
    print(f'target 200x (goal 1000x): {d / 200 * 1e3:.0f} ms ({d / 1000 * 1e3:.0f} ms) for the '
          f'whole evaluation; measured {d / best["total"]:.0f}x '
          f'({"meets" if d / best["total"] >= 200 else "misses"} the target); the re-run alone '
          f'reaches {d / best["rerun"]:.0f}x')


if __name__ == '__main__':
    main()
