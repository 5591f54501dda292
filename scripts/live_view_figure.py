#!/usr/bin/env python3
"""Render the sim's live view of a real run to a PNG, from the marker messages themselves.

Runs ``demo --realtime K`` on a scenario with the recorder (which records sim/markers in a
real-time demo), reads the MarkerArray messages back from the bag exactly as they were
published, keeps them as a viewer does (each (namespace, id) drawn until replaced) and draws
that state at a few instants with matplotlib -- what RViz or Foxglove would have shown then,
seen from above.

    .venv/bin/python scripts/live_view_figure.py --out docs/figures/live_view.png
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Circle, FancyArrow  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from loom_avoid_ros.bag.read import open_bag  # noqa: E402
from loom_avoid_ros.core.angles import yaw_from_quaternion  # noqa: E402
from loom_avoid_ros.demo import run_loop  # noqa: E402
from loom_avoid_ros.nodes.common import to_nanoseconds  # noqa: E402

__all__ = ['main', 'draw_markers']


def draw_markers(ax: Any, markers: dict[tuple[str, int], Marker]) -> None:
    """Draw the markers a viewer holds, top view (x right, y up), in their own colours."""
    for (ns, _), m in sorted(markers.items(), key=lambda kv: kv[1].pose.position.z):
        rgba = (m.color.r, m.color.g, m.color.b, m.color.a)
        x, y = m.pose.position.x, m.pose.position.y
        if m.type in (Marker.CYLINDER, Marker.SPHERE):
            ax.add_patch(Circle((x, y), m.scale.x / 2.0, color=rgba, zorder=3))
        elif m.type == Marker.ARROW:
            q = m.pose.orientation
            yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)
            ax.add_patch(FancyArrow(x, y, m.scale.x * math.cos(yaw), m.scale.x * math.sin(yaw),
                                    width=m.scale.y, head_width=3 * m.scale.z,
                                    length_includes_head=True, color=rgba, zorder=4))
        elif m.type == Marker.LINE_STRIP:
            ax.plot([p.x for p in m.points], [p.y for p in m.points], color=rgba,
                    lw=max(m.scale.x * 60, 0.8), zorder=2 if ns != 'safety_radius' else 3)
        elif m.type == Marker.TEXT_VIEW_FACING:
            ax.text(x, y, m.text, color=rgba, ha='center', fontsize=8, zorder=5)


def main() -> int:
    """Run the scenario in real time, collect sim/markers, write the figure."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', default='paper_scenario_1')
    parser.add_argument('--realtime', type=float, default=1.0, metavar='K')
    parser.add_argument('--times', type=float, nargs='+', default=[3.0, 6.5, 12.0],
                        help='instants to draw [s, sim time]')
    parser.add_argument('--out', type=Path, default=Path('docs/figures/live_view.png'))
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        summary = run_loop(args.scenario, Path(tmp), record=True, rate_factor=args.realtime)
        _, raw = open_bag(Path(tmp) / 'bag').raw('/sim/markers')
        arrays = [deserialize_message(data, MarkerArray) for data in raw]
    print(f'{len(arrays)} MarkerArray messages; rho_min {summary["rho_min"]:.3f} m, '
          f'real-time factor {summary["real_time_factor"]:.2f}')

    # replay the messages as a viewer holds them, snapshot at each requested instant
    held: dict[tuple[str, int], Marker] = {}
    snapshots: list[tuple[float, dict[tuple[str, int], Marker]]] = []
    wanted = sorted(args.times)
    for array in arrays:
        t = to_nanoseconds(array.markers[0].header.stamp) * 1e-9
        while wanted and t > wanted[0] + 1e-9:
            snapshots.append((wanted.pop(0), dict(held)))
        for m in array.markers:
            held[(m.ns, m.id)] = m
    snapshots += [(w, dict(held)) for w in wanted]
    fig, axes = plt.subplots(1, len(snapshots), figsize=(4.6 * len(snapshots), 4.2),
                             squeeze=False)
    for ax, (t, markers) in zip(axes[0], snapshots):
        draw_markers(ax, markers)
        ax.set_aspect('equal')
        ax.set_xlim(-4.2, 3.8)
        ax.set_ylim(-2.4, 2.6)
        ax.grid(alpha=0.3)
        ax.set_title(f'sim/markers at t = {t:g} s')
        ax.set_xlabel('x [m] (map)')
    axes[0][0].set_ylabel('y [m]')
    fig.suptitle(f'{args.scenario}, live run at {args.realtime:g}x real time: robot (blue, '
                 'heading arrow), obstacle (grey) with safety radius r, desired path, tracks',
                 fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
