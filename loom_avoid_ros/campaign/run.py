"""The batch runs of a campaign: every controller on every family, variants of the gains."""

from __future__ import annotations

import dataclasses
import datetime
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..core.batch import BatchSummary, run_spec
from ..core.controller import ControllerConfig
from ..core.errors import ParameterError
from ..core.reference import run_reference
from .executors import check_workers, ordered_map
from .results import CampaignResult, FamilyRun, counterexamples
from .sampling import build_spec, encounter_seed, sample_encounter
from .settings import CampaignSettings, Law, controller_configs, load_law_parts
from .stats import aggregate

__all__ = ['IDEAL_LIMITS', 'IDEAL_RATE', 'DEFAULT_CHUNK', 'VARIANTS', 'run_chunk', 'run_family',
           'run_campaign', 'run_variants']

Log = Callable[[str], None]

DEFAULT_CHUNK = 1000
"""Encounters of a family simulated together by default."""

IDEAL_LIMITS = {'v_max': 100.0, 'w_max': 1e6, 'a_max': 1e6, 'alpha_max': 1e9}
"""Robot limits of the ideal-actuator re-check ([m/s], [rad/s], [m/s^2], [rad/s^2])."""
IDEAL_RATE = 500.0
"""Control rate of the ideal-actuator re-check [Hz]."""
_IDEAL_TURN_LIMIT = 1e6   # [rad/s]


def _quiet(_: str) -> None:
    """A log that discards its lines."""


def _ideal_entered(family: str, seeds: Sequence[int], settings: CampaignSettings, law: Law,
                   controller: ControllerConfig) -> np.ndarray:
    """Whether each encounter still enters T with ideal actuators (500 Hz, no limits)."""
    ideal = controller.replace(turn_rate_limit=_IDEAL_TURN_LIMIT)
    spec = build_spec(family, seeds, settings, law, controller=ideal, control_rate=IDEAL_RATE,
                      robot_limits=IDEAL_LIMITS)
    return run_spec(spec, controller=ideal,
                    rejoin_tolerance=settings.rejoin_tolerance).entered_anti_target


def run_chunk(family: str, settings: CampaignSettings, law: Law, start: int,
              stop: int) -> FamilyRun:
    """Run every controller of the settings on encounters ``start`` to ``stop`` of a family.

    Counterexamples of the paper's law and the node's controller (theorem applies, T
    entered) are re-run with ideal actuators when ``settings.ideal_check``. Every encounter
    depends on its own seed only, so chunks can run in any order, anywhere.
    """
    seeds = tuple(encounter_seed(settings.seed, family, i) for i in range(start, stop))
    swept = tuple(sample_encounter(family, s, settings, law.params) for s in seeds)
    spec = build_spec(family, seeds, settings, law)
    configs = controller_configs(law.controller)
    run = FamilyRun(family, seeds, swept, {})
    for name in settings.controllers:
        began = time.perf_counter()
        if name == 'reference':
            ref = run_reference(spec, rejoin_tolerance=settings.rejoin_tolerance)
            run.results[name] = ref.summary
            run.manoeuvres = tuple(ref.plan.describe(i) for i in range(spec.n))
        else:
            run.results[name] = run_spec(spec, avoidance=name != 'none',
                                         controller=configs[name],
                                         rejoin_tolerance=settings.rejoin_tolerance)
        run.timing[name] = time.perf_counter() - began
    if settings.ideal_check:
        for name in ('paper', 'node'):
            r = run.results.get(name)
            if r is None:
                continue
            bad = np.flatnonzero(r.theorem_applies & r.entered_anti_target)
            out = np.full(spec.n, np.nan)
            if bad.size:
                began = time.perf_counter()
                out[bad] = _ideal_entered(family, [seeds[i] for i in bad], settings, law,
                                          configs[name])
                run.timing[f'ideal_{name}'] = time.perf_counter() - began
            run.ideal[name] = out
    return run


def _chunks(n: int, chunk: int) -> list[tuple[int, int]]:
    if not (isinstance(chunk, int) and chunk >= 1):
        raise ParameterError('chunk', f'must be a positive integer, got {chunk!r}')
    return [(lo, min(lo + chunk, n)) for lo in range(0, n, chunk)]


def _log_run(run: FamilyRun, log: Log) -> None:
    for name, summary in run.results.items():
        log(f'  {run.family:10s} {name:9s} {run.timing[name]:6.1f} s  '
            f'T entered {np.mean(summary.entered_anti_target):6.1%}')


def run_family(family: str, settings: CampaignSettings, law: Law, log: Log = _quiet, *,
               chunk: int = DEFAULT_CHUNK) -> FamilyRun:
    """Run every controller on a family's encounters, ``chunk`` encounters at a time."""
    run = FamilyRun.concatenate([run_chunk(family, settings, law, lo, hi)
                                 for lo, hi in _chunks(settings.n, chunk)])
    _log_run(run, log)
    return run


def run_campaign(settings: CampaignSettings, log: Log = _quiet, *, workers: int = 1,
                 chunk: int = DEFAULT_CHUNK, scheduler: str | None = None) -> CampaignResult:
    """Run a campaign: every family, every controller, aggregates and counterexamples.

    Args:
        settings: What to sample and run.
        log: Receives one progress line per family and controller.
        workers: Local processes running chunks at once (1: in this process). The results
            do not depend on it, nor on ``chunk``: each encounter depends on its own seed only.
        chunk: Encounters simulated together (built, run and merged one chunk at a time).
        scheduler: A dask.distributed scheduler's address (``tcp://host:8786``): the chunks
            run on its workers instead (``workers`` is then ignored); same results.
    """
    check_workers(workers)
    law = load_law_parts(settings.params_file)
    created = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds')
    started = time.perf_counter()
    tasks = [(family, settings, law, lo, hi) for family in settings.families
             for lo, hi in _chunks(settings.n, chunk)]
    parts: dict[str, list[FamilyRun]] = {family: [] for family in settings.families}
    runs = []
    for part in ordered_map(run_chunk, tasks, workers=workers, scheduler=scheduler):
        parts[part.family].append(part)
        if sum(p.n for p in parts[part.family]) == settings.n:
            runs.append(FamilyRun.concatenate(parts.pop(part.family)))
            _log_run(runs[-1], log)
    has_ref = 'reference' in settings.controllers
    ref_all = (BatchSummary.concatenate([r.results['reference'] for r in runs])
               if has_ref else None)
    none_all = (BatchSummary.concatenate([r.results['none'] for r in runs])
                if 'none' in settings.controllers else None)
    overall = {name: aggregate(BatchSummary.concatenate([r.results[name] for r in runs]),
                               reference=ref_all, baseline=none_all)
               for name in settings.controllers}
    by_family = {run.family: {name: aggregate(r, reference=run.results.get('reference'),
                                              baseline=run.results.get('none'))
                              for name, r in run.results.items()} for run in runs}
    return CampaignResult(settings, law, runs, overall, by_family, counterexamples(runs),
                          created, time.perf_counter() - started)


VARIANTS: dict[str, tuple[dict[str, Any], dict[str, float]]] = {
    'node controller (default)': ({}, {}),
    'engage at TTC 4 s (release 8 s)': ({'engage_ttc': 4.0, 'release_ttc': 8.0}, {}),
    'engage at TTC 12 s (release 24 s)': ({'engage_ttc': 12.0, 'release_ttc': 24.0}, {}),
    "speed: the tracking law's": ({'speed_policy': 'tracking'}, {}),
    'side: raw sign every step': ({'side_rule': 'raw', 'side_fade': 0.0}, {}),
    'k = 4': ({}, {'k': 4.0}),
    'V_o,max assumed 1 m/s': ({}, {'v_o_max': 1.0}),
    'turn-rate limit 2 rad/s': ({'turn_rate_limit': 2.0}, {}),
}
"""Node-controller variants run on the same encounters: name -> (controller changes, law
parameter changes)."""


def _variant_run(family: str, seeds: Sequence[int], settings: CampaignSettings, law: Law,
                 name: str) -> tuple[BatchSummary, float]:
    """Variant ``name`` on the given encounters of a family, and the wall time [s] it took."""
    began = time.perf_counter()
    ctl_changes, law_changes = VARIANTS[name]
    controller = law.controller.replace(**ctl_changes)
    spec = build_spec(family, seeds, settings, law)
    variant = dataclasses.replace(spec, params=law.params.replace(**law_changes),
                                  controller=controller)
    summary = run_spec(variant, controller=controller,
                       rejoin_tolerance=settings.rejoin_tolerance)
    return summary, time.perf_counter() - began


def run_variants(result: CampaignResult, n: int, log: Log = _quiet, *, workers: int = 1,
                 chunk: int = DEFAULT_CHUNK, scheduler: str | None = None) -> dict[str, Any]:
    """Run :data:`VARIANTS` on the first ``n`` encounters of each family of a campaign.

    Rates are pooled over families, over all those encounters, over those where the theorem's
    assumptions hold for the default gains, and over those the reference avoids. ``workers``,
    ``chunk`` and ``scheduler`` as :func:`run_campaign` (the results do not depend on them).
    """
    settings = dataclasses.replace(result.settings, n=n)
    law = result.law
    tasks, keys = [], []
    applies, avoidable, baselines = [], [], []
    for run in result.runs:
        seeds = run.seeds[:n]
        applies.append(run.results['node'].theorem_applies[:n])
        none = run.results.get('none')
        baselines.append(none.take(np.arange(min(n, none.n))) if none is not None else None)
        ref = run.results.get('reference')
        avoidable.append(~ref.entered_anti_target[:n] if ref is not None
                         else np.ones(len(seeds), dtype=bool))
        for name in VARIANTS:
            for lo, hi in _chunks(len(seeds), chunk):
                tasks.append((run.family, seeds[lo:hi], settings, law, name))
                keys.append((run.family, name))
    done: dict[tuple[str, str], list[BatchSummary]] = {}
    spent: dict[tuple[str, str], float] = {}
    for key, (summary, seconds) in zip(keys, ordered_map(_variant_run, tasks, workers=workers,
                                                         scheduler=scheduler)):
        done.setdefault(key, []).append(summary)
        spent[key] = spent.get(key, 0.0) + seconds
        if sum(part.n for part in done[key]) == min(n, result.run(key[0]).n):
            log(f'  variant {key[1]:36s} {key[0]:10s} {spent[key]:5.1f} s')
    pooled = {name: [BatchSummary.concatenate(done[(run.family, name)]) for run in result.runs]
              for name in VARIANTS}
    mask_applies = np.concatenate(applies)
    mask_avoidable = np.concatenate(avoidable)
    baseline = (BatchSummary.concatenate(baselines)
                if all(b is not None for b in baselines) else None)
    rows = {}
    for name, parts in pooled.items():
        merged = BatchSummary.concatenate(parts)
        ctl_changes, law_changes = VARIANTS[name]
        rows[name] = {'controller_changes': ctl_changes, 'param_changes': law_changes,
                      'all': aggregate(merged, baseline=baseline),
                      'theorem_applies': aggregate(merged, mask_applies),
                      'avoidable': aggregate(merged, mask_avoidable),
                      'by_family': {run.family: aggregate(part, baseline=b)
                                    for run, part, b in zip(result.runs, parts, baselines)}}
    return {'n_per_family': n, 'rows': rows}
