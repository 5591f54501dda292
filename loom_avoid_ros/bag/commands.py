"""The bag commands: ``replay``, ``evaluate``, ``plot`` and ``info``.

``configure_*`` fill an argparse sub-parser, ``run_*`` run the command and return the exit
status; bad input raises :class:`~loom_avoid_ros.core.errors.BagError` (one ``error:`` line from
the caller). Only the standard library is imported at module level -- rclpy, rosbags, mcap and
matplotlib are imported by the run functions -- so ``--help`` stays fast and ROS-free.

They are registered in :mod:`loom_avoid_ros.cli` (``python -m loom_avoid_ros <command>``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

__all__ = ['configure_replay', 'run_replay', 'configure_evaluate', 'run_evaluate',
           'configure_plot', 'run_plot', 'configure_info', 'run_info', 'COMMANDS']


def _warn(text: str) -> None:
    print(f'warning: {text}', file=sys.stderr)


def _open(args: argparse.Namespace) -> Any:
    from .read import open_bag

    bag = open_bag(args.bag, recover=args.recover)
    for problem in bag.problems:
        _warn(problem)
    return bag


def _add_bag(p: argparse.ArgumentParser) -> None:
    p.add_argument('bag', type=Path, help='bag folder (metadata.yaml + .mcap) or an .mcap file')
    p.add_argument('--recover', action='store_true',
                   help='use the readable part of a truncated or corrupt .mcap instead of '
                        'failing (a bag whose recorder was killed is recovered anyway)')


def _add_topics(p: argparse.ArgumentParser) -> None:
    p.add_argument('--namespace', default='', help='namespace of the loop topics in the bag')
    p.add_argument('--map', action='append', default=[], metavar='KEY:=TOPIC',
                   help='read a quantity from another topic, e.g. odom:=/j100/platform/odom '
                        '(keys: robot, obstacle, odom, cmd, perception, frame, u_ca, u_tr, '
                        'engaged, target, range, state)')


def _add_params(p: argparse.ArgumentParser) -> None:
    p.add_argument('--params', type=Path, metavar='FILE',
                   help="the nodes' ROS params file (sections avoidance, perception_emulator) "
                        "or a plain mapping; overrides the bag's parameters")
    p.add_argument('-p', '--set', action='append', default=[], metavar='NAME:=VALUE',
                   help='override one parameter (law, controller, tracking, trajectory.*, '
                        'control_rate, lockstep, or a camera parameter)')


def _run_data(args: argparse.Namespace, bag: Any) -> Any:
    from .data import RunData, topic_map

    overrides = {}
    for item in args.map:
        key, sep, topic = item.partition(':=')
        if not sep:
            from ..core.errors import BagError

            raise BagError(f'--map {item!r}: expected KEY:=TOPIC')
        overrides[key.strip()] = topic.strip()
    return RunData(bag, topic_map(args.namespace, overrides))


def _parameters(args: argparse.Namespace, bag: Any, required: bool) -> Any:
    from .data import parse_assignment, run_parameters
    from .record import PARAMS_KEY

    overrides = dict(parse_assignment(s) for s in args.set)
    if not required and PARAMS_KEY not in bag.custom_data and args.params is None \
            and not overrides:
        return None
    return run_parameters(bag, args.params, overrides)


# replay --------------------------------------------------------------------------------------

def configure_replay(p: argparse.ArgumentParser) -> None:
    """Arguments of ``replay``."""
    _add_bag(p)
    p.add_argument('--rate', type=float, default=1.0, help='speed factor (default: %(default)s)')
    p.add_argument('--start', type=float, default=0.0, metavar='SECONDS',
                   help='skip the first SECONDS of the bag')
    p.add_argument('--duration', type=float, metavar='SECONDS',
                   help='replay at most SECONDS of the bag')
    p.add_argument('--topics', nargs='+', metavar='TOPIC', help='replay only these topics')
    p.add_argument('--remap', action='append', default=[], metavar='FROM:=TO',
                   help='publish a recorded topic under another name')
    p.add_argument('--loop', action='store_true', help='start over at the end, until Ctrl-C')
    p.add_argument('--no-clock', action='store_true',
                   help='do not publish /clock from the bag time line (then a recorded /clock '
                        'is replayed like any topic)')
    p.add_argument('--clock-rate', type=float, default=100.0, metavar='HZ',
                   help='/clock ticks between messages (default: %(default)s Hz)')
    p.add_argument('--wait', type=float, default=0.0, metavar='SECONDS',
                   help='wait up to SECONDS for a subscriber on every replayed topic')


def run_replay(args: argparse.Namespace) -> int:
    """Publish the bag over ROS 2 with its timing."""
    from .replay import ReplayOptions, parse_remap, replay

    bag = _open(args)
    options = ReplayOptions(rate=args.rate, start=args.start, duration=args.duration,
                            topics=args.topics, remap=parse_remap(args.remap), loop=args.loop,
                            clock=not args.no_clock, clock_rate=args.clock_rate, wait=args.wait)
    stats = replay(bag, options, warn=_warn, info=print)
    total = sum(stats.published.values())
    print(f'published {total} messages on {len(stats.published)} topics'
          + (f' and {stats.clock_ticks} /clock ticks' if options.clock else '')
          + f' in {stats.wall_time:.2f} s' + (f' ({stats.loops} passes)' if args.loop else ''))
    if stats.interrupted and not args.loop:
        print('interrupted', file=sys.stderr)
        return 130
    return 0


# evaluate ------------------------------------------------------------------------------------

def configure_evaluate(p: argparse.ArgumentParser) -> None:
    """Arguments of ``evaluate``."""
    _add_bag(p)
    _add_params(p)
    _add_topics(p)
    p.add_argument('--json', type=Path, metavar='FILE', help='also write the results as JSON')


def _gap_lines(agreement: dict[str, Any]) -> list[str]:
    lines = [f'  re-computed vs recorded commands: {agreement["compared_steps"]} steps compared '
             f'({agreement["recorded_steps"]} recorded, {agreement["recomputed_steps"]} '
             're-computed)']
    units = {'omega': 'rad/s', 'v': 'm/s', 'u_ca': 'rad/s', 'u_tr': 'rad/s'}
    for key, unit in units.items():
        if key in agreement:
            gap = agreement[key]
            lines.append(f'    |d {key}|  max {gap["max"]:.3g} {unit}, '
                         f'rms {gap["rms"]:.3g} {unit}')
    if 'engaged_mismatches' in agreement:
        lines.append(f'    engaged differs on {agreement["engaged_mismatches"]} steps')
    return lines


def run_evaluate(args: argparse.Namespace) -> int:
    """Re-run perception and avoidance offline on the bag's poses; print the metrics."""
    from ..core.metrics import format_table, json_safe
    from .evaluate import evaluate_run

    start = time.perf_counter()
    bag = _open(args)
    run = _run_data(args, bag)
    from .multi import is_multi_bag, obstacle_poses

    multi = is_multi_bag(run)  # several obstacles: their topics come from the parameters
    for key in ('robot', 'odom') if multi else ('robot', 'obstacle', 'odom'):
        run.poses(key, 'the offline re-run')  # the topics first: they are what a bag is for
    params = _parameters(args, bag, required=True)
    if params.multi:
        obstacle_poses(run, params, 'the offline re-run')
    if run.has('cmd'):
        run.commands()
        for key in ('u_ca', 'u_tr', 'engaged'):
            if run.has(key):
                run.debug(key)
    read_time = time.perf_counter() - start
    result = evaluate_run(run, params)
    total = time.perf_counter() - start
    factor = result.duration / total if total > 0 else float('inf')
    partial = '' if bag.closed_cleanly else ' [PARTIAL: bag not closed cleanly]'
    print(f'evaluate {bag.path}: {result.steps} steps, {result.duration:.2f} s{partial}')
    print(f'  parameters: {params.source}'
          + (f' (scenario {params.scenario})' if params.scenario else ''))
    print(f'  perception re-run from: {result.perception}')
    columns = {'re-run': result.summary}
    if result.recorded_summary is not None:
        columns['recorded'] = result.recorded_summary
    per = {k: c.get('per_obstacle') for k, c in columns.items()}
    columns = {k: {n: v for n, v in c.items() if n != 'per_obstacle'}
               for k, c in columns.items()}
    print(format_table(columns, '  metrics (re-run: open loop on the recorded poses; recorded: '
                                "the bag's controller outputs):"))
    for which, entries in per.items():  # several obstacles
        for e in entries or ():
            print(f'  {which} {e["name"]}: rho_min {e["rho_min"]:.4g} m, tau_min '
                  f'{e["tau_min"]:.4g} s, entered_anti_target '
                  f'{str(e["entered_anti_target"]).lower()}')
    if result.agreement is not None:
        print('\n'.join(_gap_lines(result.agreement)))
    if result.rejected:
        print('  inputs the nodes reject: ' + ', '.join(f'{k} {v}' for k, v in
                                                      sorted(result.rejected.items())))
    print(f'  speed: {result.duration:.2f} s of bag in {total:.3f} s = {factor:.0f}x real time '
          f'(read {read_time:.3f} s, re-run {result.loop_time:.3f} s)')
    if args.json is not None:
        data = {'bag': str(bag.path), 'closed_cleanly': bag.closed_cleanly,
                'problems': bag.problems, 'parameters': params.source,
                'scenario': params.scenario, 'steps': result.steps,
                'duration': result.duration, 'real_time_factor': factor,
                'summary': json_safe(result.summary),
                'recorded_summary': (json_safe(result.recorded_summary)
                                     if result.recorded_summary is not None else None),
                'agreement': result.agreement, 'rejected': result.rejected,
                'frames': result.frames, 'measurements': result.measurements,
                'perception': result.perception,
                'timing': {'read_s': read_time, 'rerun_s': result.loop_time, 'total_s': total,
                           'real_time_factor': factor}}
        try:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(data, indent=2) + '\n', encoding='utf-8')
        except OSError as exc:
            from ..core.errors import BagError

            raise BagError(f'{args.json}: cannot write: {exc.strerror or exc}') from None
        print(f'wrote {args.json}')
    return 0


# plot ----------------------------------------------------------------------------------------

def configure_plot(p: argparse.ArgumentParser) -> None:
    """Arguments of ``plot``."""
    _add_bag(p)
    p.add_argument('--out', type=Path, required=True, metavar='DIR',
                   help='folder for the PNG figures')
    p.add_argument('--figures', nargs='+', metavar='NAME',
                   help='figures to draw: trajectories, time_histories, perception (default: '
                        'all the bag has topics for)')
    p.add_argument('--mark-every', type=float, metavar='SECONDS',
                   help='time marks on the paths every SECONDS (default: about ten marks)')
    p.add_argument('--dpi', type=int, default=120, help='resolution (default: %(default)s)')
    _add_params(p)
    _add_topics(p)


def run_plot(args: argparse.Namespace) -> int:
    """Write the paper-style PNG figures of the bag."""
    from ..core.errors import BagError
    from .plot import build_figures, write_figures

    if args.mark_every is not None and not args.mark_every > 0:
        raise BagError(f'--mark-every must be positive, got {args.mark_every!r}')
    if not 10 <= args.dpi <= 1200:
        raise BagError(f'--dpi must be in [10, 1200], got {args.dpi}')
    bag = _open(args)
    run = _run_data(args, bag)
    params = _parameters(args, bag, required=False)
    figures, skipped = build_figures(run, params, args.figures, args.mark_every)
    if params is None:
        _warn(f'{bag.path}: no run parameters: r, tau_safe and the limits drawn are the '
              'defaults (pass --params FILE)')
    for path in write_figures(figures, args.out, args.dpi):
        print(f'wrote {path}' + ('' if bag.closed_cleanly else ' (PARTIAL data)'))
    for name, why in skipped.items():
        print(f'skipped {name}.png: {why}')
    return 0


# info ----------------------------------------------------------------------------------------

def configure_info(p: argparse.ArgumentParser) -> None:
    """Arguments of ``info``."""
    _add_bag(p)


def run_info(args: argparse.Namespace) -> int:
    """Describe the bag: topics, counts, QoS, duration, whether it was closed cleanly."""
    print(_open(args).describe())
    return 0


COMMANDS = {
    'replay': ('publish a bag over ROS 2 with its timing (rate, start, topics, remap, loop, '
               '/clock)', configure_replay, run_replay),
    'evaluate': ('re-run perception and avoidance offline on a bag and report the metrics',
                 configure_evaluate, run_evaluate),
    'plot': ('write paper-style figures (trajectories, u_ca, range, time-to-collision) of a '
             'bag', configure_plot, run_plot),
    'info': ('describe a bag: topics, types, counts, QoS, duration, closed cleanly or not',
             configure_info, run_info),
}
"""name -> (help, configure, run), in the form cli.py registers its commands."""
