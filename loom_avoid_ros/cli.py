"""Umbrella command line for everything that is not a ROS node.

``python -m loom_avoid_ros --help`` lists the commands. Errors on bad input are one line on
stderr and a non-zero exit status, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from .bag.commands import COMMANDS as _BAG_COMMANDS
from .campaign.cli import COMMANDS as _CAMPAIGN_COMMANDS
from .core.errors import LoomAvoidError

__all__ = ['main']

# simulate ---------------------------------------------------------------------------------

def _configure_simulate(p: argparse.ArgumentParser) -> None:
    p.add_argument('--scenario', default='paper_scenario_1',
                   help='scenario YAML file, or the name of a shipped scenario '
                        '(default: %(default)s)')
    p.add_argument('--no-avoidance', action='store_true',
                   help='run the tracking controller alone (baseline)')
    p.add_argument('--out', type=Path, help='write summary.json here')
    _add_perception_argument(p)


def _add_perception_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument('--perception', choices=('tracker', 'camera'), default=None,
                   help='tracker: measurements from tracker poses (the emulator); camera: '
                        'rendered images, detected and estimated without range (default: '
                        'camera if the scenario has a camera: section, else tracker)')


def _run_simulate(args: argparse.Namespace) -> int:
    from .core.metrics import format_summary, json_safe
    from .core.scenario import load_scenario, resolve_scenario
    from .core.simulate import simulate

    from .core.camera_estimation import perception_source

    scenario = load_scenario(resolve_scenario(args.scenario))
    source, perception = perception_source(scenario, args.perception)
    start = time.perf_counter()
    result = simulate(scenario, avoidance=not args.no_avoidance, perception=perception)
    summary = dict(result.summary, wall_time=time.perf_counter() - start,
                   perception_source=source)
    print(format_summary(summary, f'{scenario.name} (pure core, {source}'
                                  f'{", no avoidance" if args.no_avoidance else ""})'))
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / 'summary.json').write_text(json.dumps(json_safe(summary), indent=2) + '\n')
    return 0


# demo ---------------------------------------------------------------------------------------

def _configure_demo(p: argparse.ArgumentParser) -> None:
    p.add_argument('--scenario', default='paper_scenario_1',
                   help='scenario YAML file, or the name of a shipped scenario '
                        '(default: %(default)s)')
    p.add_argument('--out', type=Path, default=Path('demo_out'),
                   help='output folder: summary.json, bag, logs (default: %(default)s)')
    p.add_argument('--no-record', action='store_true', help='do not record a bag')
    p.add_argument('--realtime', type=float, nargs='?', const=1.0, metavar='K',
                   help='run the sim in real time, K sim seconds per wall second (default '
                        '1), with its live view on sim/markers (docs/sim.md); default: '
                        'lockstep')
    p.add_argument('--robot-topics', action='store_true',
                   help='lockstep: publish (and record) every topic the nodes publish on a '
                        'robot, not the lighter set of the lockstep loop (same commands; the '
                        'sample bags are recorded so)')
    _add_perception_argument(p)


def _run_demo(args: argparse.Namespace) -> int:
    from .core.metrics import format_summary
    from .demo import run_loop

    summary = run_loop(args.scenario, args.out, record=not args.no_record,
                       rate_factor=args.realtime, perception=args.perception,
                       robot_topics=args.robot_topics)
    shown = {k: v for k, v in summary.items()
             if k not in ('exit_status', 'scenario', 'commands', 'mode')}
    how = 'lockstep' if args.realtime is None else f'real time x{args.realtime:g}'
    node = ('camera_perception' if summary.get('perception_source') == 'camera'
            else 'perception_emulator')
    print(format_summary(shown, f'{summary["scenario"]}: ROS 2 loop over DDS, {how} '
                                f'(sim, {node}, avoidance)'))
    print(f'wrote {args.out / "summary.json"}'
          + ('' if args.no_record else f' and the bag {args.out / "bag"}'))
    return 0 if not summary.get('missed_deadlines') else 3


# check-params -------------------------------------------------------------------------------

def _configure_check(p: argparse.ArgumentParser) -> None:
    p.add_argument('file', type=Path, nargs='?',
                   help='parameter file (ROS params file or plain mapping); default: the '
                        "paper's parameters")
    p.add_argument('--node', default='avoidance', help='node section to read (%(default)s)')


def _run_check(args: argparse.Namespace) -> int:
    from .core.config import load_law
    from .core.params import PAPER_PARAMS

    params = load_law(args.file, args.node)[0] if args.file else PAPER_PARAMS
    print(f'parameters: {args.file or "paper defaults"}')
    print(f'  gamma = tau_safe beta + pi = {params.gamma:.6g}')
    failed = 0
    for condition in params.conditions():
        print('  ' + condition.describe())
        failed += not condition.holds
    print(f'  eq. u_bound (as printed, tau_r read as tau_safe): |u_ca| <= '
          f'{params.u_max_bound():.6g} rad/s')
    if failed:
        print(f'{failed} condition(s) violated: the theorem does not apply to these gains',
              file=sys.stderr)
        return 1
    print('all sufficient conditions hold')
    return 0


Configure = Callable[[argparse.ArgumentParser], None]
Run = Callable[[argparse.Namespace], int]

# name -> (help, configure the sub-parser, run); run functions import lazily so that
# `--help` and the pure-core commands never load rclpy.
_COMMANDS: dict[str, tuple[str, Configure, Run]] = {
    'demo': ('run a scenario with the three ROS 2 nodes in lockstep over DDS, record it',
             _configure_demo, _run_demo),
    'simulate': ('run a scenario in closed loop with the pure-numpy core (no ROS)',
                 _configure_simulate, _run_simulate),
    'check-params': ("check the theorem's sufficient conditions for a parameter file",
                     _configure_check, _run_check),
    **_BAG_COMMANDS,  # replay, evaluate, plot, info
    **_CAMPAIGN_COMMANDS,  # campaign, report
}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='python -m loom_avoid_ros',
        description='Distance-free collision avoidance: simulation, campaigns and bag tools.')
    sub = parser.add_subparsers(dest='command', metavar='<command>', required=True)
    for name, (help_text, configure, _) in _COMMANDS.items():
        configure(sub.add_parser(name, help=help_text, description=help_text))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` and run the command; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        return _COMMANDS[args.command][2](args)
    except LoomAvoidError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('interrupted', file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and closed: not an error of ours
        sys.stderr.close()
        return 0
