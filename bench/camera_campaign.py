"""Safety campaign on the camera path: collision and harm rates per field of view.

Usage: nice -n 5 .venv/bin/python bench/camera_campaign.py [--n 30] [--seed 7] [--jobs 1]
       [--columns tracker,120,120 keep] [--rendered] [--out FILE]

The encounters are the safety campaign's (same families, sweeps and node controller;
``loom_avoid_ros.campaign``, campaign seed ``--seed``), simulated with the scalar pure core
(``core.simulate``). The columns (:data:`loom_avoid_ros.campaign.camera_section.COLUMNS`):
``none`` (tracking alone, the baseline for harm, always run) and ``tracker`` (the all-round
tracker emulator), both with the vectorised core; ``ring 360`` / ``180`` / ``120`` /
``90`` (cameras with the default out-of-view policy), ``... keep`` (the same camera with
the view-keeping escape, ``core.out_of_view.view_keeping``), ``120 stop`` (the
stale-perception stop alone).
Cameras are 320x240; by default an ideal box detector stands in for rendering + detection
(``--rendered``: render noise-free images and detect them).

Collision: rho <= r at some step. Harm: of the encounters where tracking alone stays outside
T, the share the controller makes enter T. Rates are in % with 95 % Wilson intervals.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from loom_avoid_ros.campaign import FAMILIES
from loom_avoid_ros.campaign.camera_section import COLUMNS, camera_table, run_campaign


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--n', type=int, default=30, help='encounters per family')
    parser.add_argument('--seed', type=int, default=7, help='campaign seed')
    parser.add_argument('--jobs', type=int, default=1, help='worker processes')
    parser.add_argument('--duration', type=float, default=20.0, help='simulated time [s]')
    parser.add_argument('--columns', default='tracker,ring 360,180,120,90',
                        help=f'comma-separated, of: {", ".join(COLUMNS)}')
    parser.add_argument('--rendered', action='store_true',
                        help='render images and detect (default: ideal box detector)')
    parser.add_argument('--families', default=','.join(f for f in FAMILIES if f != 'pursuit'))
    parser.add_argument('--out', type=Path, help='write the per-encounter records (JSON)')
    args = parser.parse_args()
    columns = tuple(c.strip() for c in args.columns.split(','))
    start = time.perf_counter()
    records = run_campaign(args.families.split(','), args.n, args.seed, args.duration, columns,
                           not args.rendered, args.jobs, print,
                           (lambda done: args.out.write_text(json.dumps(done))) if args.out
                           else None)
    if args.out:
        args.out.write_text(json.dumps(records))
    print(f'seed {args.seed}, {len(records)} encounters, {args.duration:g} s each, '
          f'{"rendered" if args.rendered else "ideal detector"}, '
          f'{time.perf_counter() - start:.0f} s wall\n')
    print(camera_table(records, columns))


if __name__ == '__main__':
    main()
