"""Speed of the pure core: u_ca scalar and vectorised, and the scalar closed loop.

Usage: .venv/bin/python bench/core_speed.py

Prints the median of several repeats, measured side by side in one run.
"""

import statistics
import time

import numpy as np

from loom_avoid_ros.core import PAPER_PARAMS, load_scenario, simulate, u_ca
from loom_avoid_ros.core.scenario import builtin_scenarios


def best_of(fn, repeats=5):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), min(times)


def main():
    p = PAPER_PARAMS
    calls = 20000

    def scalar():
        for _ in range(calls):
            u_ca(p, loom=-0.3, los=0.2, los_rate=0.05, heading=0.4, speed=0.4, accel=0.1)

    med, low = best_of(scalar)
    print(f'u_ca scalar:        {1e6 * med / calls:8.2f} us/call (best {1e6 * low / calls:.2f})')

    n = 1_000_000
    rng = np.random.default_rng(0)
    cols = dict(loom=rng.uniform(-3, 0, n), los=rng.uniform(-4, 4, n),
                los_rate=rng.uniform(-2, 2, n), heading=rng.uniform(-4, 4, n),
                speed=rng.uniform(0.2, 0.5, n), accel=rng.uniform(-3, 3, n))
    med, low = best_of(lambda: u_ca(p, **cols))
    print(f'u_ca vectorised:    {1e9 * med / n:8.2f} ns/state over 10^6 states '
          f'(best {1e9 * low / n:.2f}; target <= 50)')

    scenario = load_scenario(builtin_scenarios()['paper_scenario_1'])
    med, low = best_of(lambda: simulate(scenario), repeats=3)
    print(f'closed loop (pure core, Scenario 1, {scenario.control_rate:g} Hz): '
          f'{scenario.duration / med:8.1f} simulated s per wall s '
          f'({1e6 * med / scenario.steps:.0f} us/step)')


if __name__ == '__main__':
    main()
