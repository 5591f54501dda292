"""Compare the robot velocity-limiter profiles on random encounters (pure core, batch sim).

Usage: .venv/bin/python bench/limiter_profiles.py [--per-family N] [--seed S]

Profiles (``robot.limits.profile``): ``jackal`` (the original model: 2.0 m/s^2 both ways, v
and omega clipped apart), ``jackal_j100`` (what the Jazzy diff_drive_controller does with the
J100 config: 4.0 m/s^2 braking) and ``jackal_j100_coupled`` (the same with the turning radius
kept, as Clearpath's ``preserve_turning_radius: true`` asks). Prints per profile the mean
rho_min, how many runs enter the anti-target set T, the mean lowest robot speed, and against
the original model: how many runs' rho_min moved by more than 1 cm, and by how much at most.
"""

import argparse

import numpy as np

from loom_avoid_ros.core.batch import simulate_batch
from loom_avoid_ros.core.encounters import FAMILIES, encounter_mapping
from loom_avoid_ros.core.scenario import scenario_from_mapping

PROFILES = ('jackal', 'jackal_j100', 'jackal_j100_coupled')


def main() -> None:
    """Run the comparison and print one line per profile."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--per-family', type=int, default=40)
    parser.add_argument('--seed', type=int, default=1)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    draws = [(family, dict(speed=float(rng.uniform(0.3, 1.6)),
                           angle=float(rng.uniform(0.5, 3.0)),
                           miss=float(rng.uniform(-0.5, 0.5)),
                           seed=int(rng.integers(1 << 30)), duration=12.0,
                           t_conflict=float(rng.uniform(3.0, 6.0)), perception=None))
             for family in FAMILIES for _ in range(args.per_family)]
    results = {}
    for profile in PROFILES:
        scenarios = []
        for family, kwargs in draws:
            mapping = encounter_mapping(family, **kwargs)
            mapping['robot']['limits'] = {'profile': profile}
            scenarios.append(scenario_from_mapping(mapping))
        results[profile] = simulate_batch(scenarios).summary
    base = np.asarray(results['jackal']['rho_min'])
    for profile in PROFILES:
        s = results[profile]
        moved = np.abs(np.asarray(s['rho_min']) - base)
        print(f'{profile:<20} runs {base.size}  mean rho_min {np.mean(s["rho_min"]):.4f} m  '
              f'entered T {int(np.sum(s["entered_anti_target"]))}  '
              f'mean lowest speed {np.mean(s["robot_min_speed"]):.4f} m/s  '
              f'rho_min moved >1 cm: {int(np.sum(moved > 0.01))} (max {moved.max():.3f} m)')


if __name__ == '__main__':
    main()
