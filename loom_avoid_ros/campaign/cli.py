"""The ``campaign`` and ``report`` commands.

Import-light on purpose: building the parsers needs only the standard library and the
package's names, so ``python -m loom_avoid_ros campaign --help`` loads neither numpy nor
matplotlib; each command imports what it runs when it runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import ALL_FAMILIES as FAMILIES  # the single- and multi-obstacle families
from . import CONTROLLER_TITLES, CONTROLLERS, NOISY_CAMERA

if TYPE_CHECKING:
    from .results import CampaignResult
    from .settings import CampaignSettings

__all__ = ['configure_campaign', 'run_campaign', 'configure_report', 'run_report', 'COMMANDS']


def _log(text: str) -> None:
    print(text, file=sys.stderr)


def _families(text: str) -> tuple[str, ...]:
    if text == 'all':
        return FAMILIES
    return tuple(part.strip() for part in text.split(',') if part.strip())


def _common_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--seed', type=int, default=1, help='campaign seed (default: %(default)s)')
    p.add_argument('--params', dest='params_file',
                   help="gains: ROS params file or plain mapping (default: the paper's)")
    p.add_argument('--duration', type=float, default=30.0,
                   help='simulated time per encounter [s] (default: %(default)s)')
    p.add_argument('--control-rate', type=float, default=50.0,
                   help='control rate [Hz] (default: %(default)s)')
    p.add_argument('--camera', choices=('ideal', 'noisy'), default='ideal',
                   help='ideal camera, or noise + 60 ms delay + 5 %% dropouts '
                        '(default: %(default)s)')
    p.add_argument('--no-ideal-check', action='store_true',
                   help='do not re-run counterexamples with ideal actuators')
    p.add_argument('--workers', type=int, default=1,
                   help='local processes running chunks of encounters at once; the results '
                        'do not depend on it (default: %(default)s)')
    p.add_argument('--chunk', type=int, default=1000,
                   help='encounters of a family simulated together (default: %(default)s)')
    p.add_argument('--scheduler', metavar='ADDRESS',
                   help='run the chunks on a dask.distributed cluster, e.g. tcp://host:8786 '
                        '(its workers need this package installed; --workers is ignored); '
                        'the results do not depend on it')


def configure_campaign(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``python -m loom_avoid_ros campaign``."""
    parser.add_argument('--family', default='all',
                        help=f'family, comma-separated families, or all ({", ".join(FAMILIES)})')
    parser.add_argument('--n', type=int, default=200,
                        help='encounters per family (default: %(default)s)')
    parser.add_argument('--json', type=Path, required=True, help='write the results here')
    parser.add_argument('--png', type=Path, help='write the figures into this folder')
    parser.add_argument('--counterexamples', type=Path,
                        help='write every counterexample as a scenario YAML into this folder '
                             '(default: <json folder>/counterexamples)')
    parser.add_argument('--controllers', default=','.join(CONTROLLERS),
                        help='controllers to compare (default: %(default)s)')
    _common_arguments(parser)


def _settings(args: argparse.Namespace, families: tuple[str, ...], n: int,
              controllers: tuple[str, ...] = CONTROLLERS) -> CampaignSettings:
    from .settings import CampaignSettings

    return CampaignSettings(
        seed=args.seed, n=n, families=families, duration=args.duration,
        control_rate=args.control_rate,
        perception=dict(NOISY_CAMERA) if args.camera == 'noisy' else {},
        params_file=args.params_file, controllers=controllers,
        ideal_check=not args.no_ideal_check)


def _print_table(result: CampaignResult) -> None:
    print(f'{"controller":28s} {"n":>6s} {"collide":>8s} {"enter T":>8s} {"rho p1":>7s} '
          f'{"p5":>6s} {"p50":>6s}   theorem applies: n, enter T')
    for name, agg in result.controllers.items():
        rho = agg['rho_min']
        applies = agg.get('theorem_applies_anti_target_rate')
        print(f'{CONTROLLER_TITLES[name]:28s} {agg["n"]:6d} {agg["collision_rate"]:8.1%} '
              f'{agg["anti_target_rate"]:8.1%} {rho["p1"]:7.3f} {rho["p5"]:6.3f} '
              f'{rho["p50"]:6.3f}   {agg["theorem_applies_n"]:6d}, '
              + (f'{applies:.1%}' if applies is not None else 'n/a'))


def run_campaign(args: argparse.Namespace) -> int:
    """Run ``campaign``; returns the exit status (0; 2 on bad input via LoomAvoidError)."""
    from .export import export_counterexamples, write_json
    from .run import run_campaign as run

    controllers = tuple(c.strip() for c in args.controllers.split(',') if c.strip())
    result = run(_settings(args, _families(args.family), args.n, controllers), log=_log,
                 workers=args.workers, chunk=args.chunk, scheduler=args.scheduler)
    folder = args.counterexamples or args.json.parent / 'counterexamples'
    cxs = result.counterexamples
    if cxs:
        for cx, path in zip(cxs, export_counterexamples(result, folder)):
            cx['file'] = str(path)
    write_json(result, args.json)
    if args.png:
        from .figures import plot_campaign

        plot_campaign(result, args.png)
    _print_table(result)
    print(f'{len(cxs)} counterexample(s) (theorem applies, T entered)'
          + (f' written to {folder}' if cxs else '') + f'; results in {args.json}')
    return 0


def configure_report(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``python -m loom_avoid_ros report``."""
    parser.add_argument('--n', type=int, default=2000,
                        help='encounters per family (default: %(default)s)')
    parser.add_argument('--out', type=Path, default=Path('docs/safety.md'),
                        help='report file (default: %(default)s)')
    parser.add_argument('--figures', type=Path, default=Path('docs/figures'),
                        help='figure folder (default: %(default)s)')
    parser.add_argument('--counterexamples', type=Path,
                        default=Path('config/counterexamples'),
                        help='folder for a handful of representative counterexample YAMLs '
                             '(default: %(default)s)')
    parser.add_argument('--json', type=Path,
                        help='also keep the full campaign results (per encounter) here')
    parser.add_argument('--from-json', type=Path,
                        help='re-render from results saved with --json instead of simulating')
    parser.add_argument('--noisy-n', type=int, default=500,
                        help='encounters per family re-run through the noisy camera '
                             '(0: skip; default: %(default)s)')
    parser.add_argument('--variants-n', type=int, default=400,
                        help='encounters per family for the gain / controller variants '
                             '(0: skip; default: %(default)s)')
    parser.add_argument('--camera-n', type=int, default=12,
                        help='encounters per family through camera rigs of 360/180/120/90 deg '
                             '(campaign.camera_section; 0: skip; default: %(default)s)')
    _common_arguments(parser)


def _simulate_report(args: argparse.Namespace
                     ) -> tuple[CampaignResult, CampaignResult | None, dict[str, Any] | None]:
    """The campaign, its noisy-camera re-run and the variants, as the arguments ask."""
    from .run import VARIANTS, run_campaign, run_variants

    settings = _settings(args, FAMILIES, args.n)
    _log(f'campaign: {len(FAMILIES)} families x {args.n} encounters, seed {args.seed}')
    where = dict(workers=args.workers, chunk=args.chunk, scheduler=args.scheduler)
    result = run_campaign(settings, _log, **where)
    noisy = None
    if args.noisy_n > 0:
        noisy_settings = dataclasses.replace(
            settings, n=min(args.noisy_n, args.n), perception=dict(NOISY_CAMERA),
            controllers=('paper', 'node'), ideal_check=False)
        _log(f'noisy camera: {len(FAMILIES)} families x {noisy_settings.n} encounters')
        noisy = run_campaign(noisy_settings, _log, **where)
    variants = None
    if args.variants_n > 0:
        _log(f'variants: {len(VARIANTS)} x {len(FAMILIES)} families x '
             f'{min(args.variants_n, args.n)} encounters')
        variants = run_variants(result, min(args.variants_n, args.n), _log, **where)
    return result, noisy, variants


def run_report(args: argparse.Namespace) -> int:
    """Run ``report``: campaign over every family, figures, counterexamples, ``safety.md``."""
    from .export import (export_counterexamples, representative, write_counterexample_csv,
                         write_json)
    from .figures import plot_campaign
    from .camera_section import camera_section
    from .report import ReportPaths, headline_table, render_report
    from .results import CampaignResult

    if args.from_json:
        saved = json.loads(args.from_json.read_text(encoding='utf-8'))
        result = CampaignResult.from_dict(saved)
        noisy = (CampaignResult.from_dict(saved['noisy_camera']) if 'noisy_camera' in saved
                 else None)
        variants = saved.get('variants')
    else:
        result, noisy, variants = _simulate_report(args)
    figures = plot_campaign(result, args.figures)
    chosen = representative(result.counterexamples, result.law.params.v_r_max)
    if args.counterexamples.exists():
        for old in args.counterexamples.glob('cx_*.yaml'):
            old.unlink()
    files = export_counterexamples(result, args.counterexamples, chosen) if chosen else []
    for cx, path in zip(chosen, files):
        cx['file'] = str(path)
    if args.json and not args.from_json:
        extra: dict[str, Any] = {}
        if noisy is not None:
            extra['noisy_camera'] = noisy.to_dict()
        if variants is not None:
            extra['variants'] = variants
        write_json(result, args.json, extra)
    summary = result.to_dict(encounters=False)
    summary.pop('counterexamples')
    summary['counterexample_count'] = len(result.counterexamples)
    summary['exported_counterexamples'] = chosen
    if noisy is not None:
        summary['noisy_camera'] = {k: v for k, v in noisy.to_dict(encounters=False).items()
                                   if k in ('controllers', 'by_family', 'n_per_family')}
    if variants is not None:
        summary['variants'] = variants
    args.figures.mkdir(parents=True, exist_ok=True)
    (args.figures / 'safety_summary.json').write_text(
        json.dumps(summary, indent=1, allow_nan=False) + '\n', encoding='utf-8')
    write_counterexample_csv(result.counterexamples, args.figures / 'counterexamples.csv')
    (args.figures / 'readme_table.md').write_text(headline_table(result), encoding='utf-8')
    paths = ReportPaths(args.out, args.figures, args.counterexamples)
    text = render_report(result, noisy, variants, figures, chosen, paths)
    text += camera_section(args)   # '' with --camera-n 0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text, encoding='utf-8')
    print(f'wrote {args.out}, {len(figures)} figures in {args.figures}, '
          f'{len(files)} counterexample YAMLs in {args.counterexamples}')
    return 0


COMMANDS = {
    'campaign': ('safety campaign: batch-simulate encounter families with five controllers, '
                 'write JSON, plots and counterexample scenarios', configure_campaign,
                 run_campaign),
    'report': ('run the safety campaign over every family and write docs/safety.md',
               configure_report, run_report),
}
"""name -> (help, configure, run), in the form ``loom_avoid_ros.cli`` registers commands."""
