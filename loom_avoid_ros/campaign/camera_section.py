"""The camera campaign: collision and harm per field of view, and its section of the report.

The safety campaign's encounters (same seeds, families, sweeps and node controller) through a
camera rig instead of the tracker emulator, with the scalar pure core
(:func:`~..core.simulate.simulate`); the tracker and no-avoidance columns with the vectorised
core (:func:`~..core.batch.run_spec`, held equal to the scalar one by the tests). 320x240
cameras; by default an ideal box detector (:func:`~..core.camera.ideal_detection`) stands in for
rendering and detecting the images (``bench/camera_campaign.py --rendered`` renders them); the
estimator and the out-of-view policy are the camera_perception node's.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ..core.batch import run_spec
from ..core.camera import CameraConfig
from ..core.camera_estimation import CameraPerception
from ..core.out_of_view import view_keeping
from ..core.scenario import scenario_from_mapping
from ..core.simulate import simulate
from . import FAMILIES
from .markdown import table
from .sampling import build_spec, encounter_mapping_for, encounter_seed
from .settings import CampaignSettings, load_law_parts

__all__ = ['COLUMNS', 'REPORT_COLUMNS', 'run_batch_columns', 'run_encounter', 'run_campaign',
           'camera_table', 'camera_markdown', 'camera_section']

_SMALL = {'width': 320, 'height': 240}
_RIGS = {
    'ring 360': CameraConfig(count=4, hfov=math.radians(100.0), **_SMALL),
    '180': CameraConfig(count=2, hfov=math.radians(95.0), spacing=math.radians(90.0),
                        mount_yaw=math.radians(-45.0), **_SMALL),
    '120': CameraConfig(hfov=math.radians(120.0), **_SMALL),
    '90': CameraConfig(hfov=math.radians(90.0), **_SMALL),
}
COLUMNS: dict[str, tuple[CameraConfig | None, str]] = {
    'tracker': (None, 'default'),
    **{name: (rig, 'default') for name, rig in _RIGS.items()},
    **{f'{name} keep': (rig, 'keep') for name, rig in _RIGS.items() if name != 'ring 360'},
    '120 stop': (CameraConfig(hfov=math.radians(120.0), coast_time=0.0, release_time=0.0,
                              **_SMALL), 'default'),
}
"""Column -> (camera rig, None for the tracker emulator; controller: the node's ``default`` or
``keep``, its :func:`~..core.out_of_view.view_keeping` form for that rig)."""

REPORT_COLUMNS = ('tracker', 'ring 360', '180', '120', '90')
"""The columns of the report's table."""

REPORT_DURATION = 20.0
"""Simulated time per encounter of the report's camera campaign [s]."""


def _record(summary: Any, i: int | None = None) -> dict[str, Any]:
    """collided, entered T, rho_min of a summary mapping (or element ``i`` of a batch's)."""
    def get(key: str) -> Any:
        return summary[key] if i is None else getattr(summary, key)[i]
    return {'collided': bool(get('collided')), 'entered': bool(get('entered_anti_target')),
            'rho_min': float(get('rho_min'))}


def run_batch_columns(family: str, seed: int, duration: float, n: int) -> list[dict[str, Any]]:
    """``none`` and ``tracker`` of the first ``n`` encounters of a family (vectorised core)."""
    settings = CampaignSettings(duration=duration, seed=seed)
    law = load_law_parts(None)
    seeds = [encounter_seed(seed, family, i) for i in range(n)]
    spec = build_spec(family, seeds, settings, law)
    none = run_spec(spec, avoidance=False, controller=law.controller)
    tracker = run_spec(spec, controller=law.controller)
    return [{'family': family, 'index': k, 'seed': s, 'none': _record(none, k),
             'tracker': _record(tracker, k)} for k, s in enumerate(seeds)]


def run_encounter(task: tuple[str, int, int, float, Sequence[str], bool]) -> dict[str, Any]:
    """The camera columns of one encounter: collided, entered T, rho_min, unseen.

    ``unseen``: it collided without a single measurement before first contact (the obstacle
    never entered the view in time, so no out-of-view policy could act).

    Args:
        task: (family, index, campaign seed, duration [s], columns, ideal detector).
    """
    family, index, seed, duration, columns, ideal = task
    settings = CampaignSettings(duration=duration, seed=seed)
    law = load_law_parts(None)
    enc_seed = encounter_seed(seed, family, index)
    scenario = scenario_from_mapping(encounter_mapping_for(family, enc_seed, settings, law),
                                     f'{family} {enc_seed}')
    out: dict[str, Any] = {'family': family, 'index': index, 'seed': enc_seed}
    for column in columns:
        rig, kind = COLUMNS[column]
        if rig is None:
            continue
        controller = view_keeping(scenario.controller, rig) if kind == 'keep' else None
        result = simulate(scenario, controller=controller,
                          perception=CameraPerception(rig, seed=scenario.seed, ideal=ideal))
        out[column] = _record(result.summary)
        hits = np.flatnonzero(result.columns['rho'] <= scenario.params.r)
        out[column]['unseen'] = bool(hits.size) and not bool(
            result.columns['meas_valid'][:hits[0]].any())
    return out


def run_campaign(families: Sequence[str], n: int, seed: int, duration: float,
                 columns: Sequence[str], ideal: bool = True, workers: int = 1,
                 log: Callable[[str], None] | None = None,
                 progress: Callable[[list[dict[str, Any]]], None] | None = None
                 ) -> list[dict[str, Any]]:
    """Every column of the first ``n`` encounters of each family, one record per encounter.

    ``progress`` is called with the finished records every 50 encounters.
    """
    records: dict[tuple[str, int], dict[str, Any]] = {}
    for family in families:
        for r in run_batch_columns(family, seed, duration, n):
            records[(family, r['index'])] = r
    cameras = [c for c in columns if COLUMNS[c][0] is not None]
    if log:
        log(f'camera campaign: {len(records)} encounters through {", ".join(cameras)}')
    tasks = [(f, i, seed, duration, tuple(cameras), ideal) for i in range(n) for f in families]
    done: list[dict[str, Any]] = []

    def add(r: dict[str, Any]) -> None:
        records[(r['family'], r['index'])].update(r)
        done.append(records[(r['family'], r['index'])])
        if progress and len(done) % 50 == 0:
            progress(done)

    if workers <= 1:
        for r in map(run_encounter, tasks):
            add(r)
    else:
        with multiprocessing.Pool(workers) as pool:
            for r in pool.imap_unordered(run_encounter, tasks, chunksize=2):
                add(r)
    return list(records.values())


def _wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson interval of k successes in n [%]."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return 100 * max(0.0, c - h), 100 * min(1.0, c + h)


def _cell(rows: Sequence[Mapping[str, Any]], column: str) -> str:
    """'collision [CI] / harm' of one column over some encounters [%]."""
    k = sum(r[column]['collided'] for r in rows)
    safe = [r for r in rows if not r['none']['entered']]
    lo, hi = _wilson(k, len(rows))
    harm = (f'{100 * sum(r[column]["entered"] for r in safe) / len(safe):.1f}' if safe
            else 'n/a')
    return f'{100 * k / len(rows):.1f} [{lo:.0f}-{hi:.0f}] / {harm}'


def _unseen(rows: Sequence[Mapping[str, Any]], column: str) -> float:
    """Share [%] of encounters in which ``column`` collides with nothing measured before."""
    return 100.0 * sum(1 for r in rows if r[column].get('unseen')) / len(rows)


def camera_table(records: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> str:
    """Markdown table: per family (and all but pursuit), collision [95 % CI] / harm [%].

    The last column: the share of encounters each single front camera (120, 90) collides in
    without having seen the obstacle before contact.
    """
    groups = [(f, [r for r in records if r['family'] == f]) for f in FAMILIES]
    groups.append(('all but pursuit', [r for r in records if r['family'] != 'pursuit']))
    unseen = [c for c in columns if c in ('120', '90')]
    rows = [[family, str(len(rs))] + [_cell(rs, c) for c in columns]
            + ([' / '.join(f'{_unseen(rs, c):.1f}' for c in unseen)] if unseen else [])
            for family, rs in groups if rs]
    headers = ['family', 'n'] + [f'{c} coll. / harm [%]' for c in columns]
    if unseen:
        headers.append(f'{" / ".join(unseen)}: collided unseen [%]')
    return table(headers, rows)


def camera_markdown(records: Sequence[Mapping[str, Any]], columns: Sequence[str],
                    seed: int, duration: float) -> str:
    """The report's section on the camera campaign."""
    n = max((sum(r['family'] == f for r in records) for f in FAMILIES), default=0)
    return '\n'.join([
        '## Through a monocular camera: field of view\n',
        f'The first {n} encounters of each family (campaign seed {seed}, {duration:g} s each) '
        'through camera rigs instead of the tracker emulator: a ring of four 100 deg cameras '
        '(ring 360), two 95 deg cameras at +-45 deg (180), one 120 deg or one 90 deg camera '
        "looking ahead; 320x240, an ideal box detector, the camera_perception node's "
        'estimator and out-of-view policy (coast 2 s on a scale-free prediction, release '
        "2 s), the nodes' default controller; scalar core. Cells: collision rate [95 % Wilson "
        'interval] / harm (of the encounters tracking alone keeps outside T, the share that '
        'enters T), in %. Last column: the share in which the single camera collided without '
        'a measurement before contact (the obstacle came from outside the view; no '
        'out-of-view policy acts there). See [camera.md](camera.md#fov-campaign).\n',
        camera_table(records, columns), ''])


def camera_section(args: argparse.Namespace) -> str:
    """The section for ``report``'s arguments (``camera_n``, ``seed``, ``workers``); '' if 0."""
    n = int(getattr(args, 'camera_n', 0))
    if n <= 0:
        return ''
    records = run_campaign(FAMILIES, n, args.seed, REPORT_DURATION, REPORT_COLUMNS, True,
                           max(1, int(getattr(args, 'workers', 1))))
    return '\n' + camera_markdown(records, REPORT_COLUMNS, args.seed, REPORT_DURATION)
