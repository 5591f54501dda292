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
from ..core.reference import run_reference
from .results import CampaignResult, FamilyRun, counterexamples
from .sampling import build_spec, encounter_seed, sample_encounter
from .settings import CampaignSettings, Law, controller_configs, load_law_parts
from .stats import aggregate

__all__ = ['IDEAL_LIMITS', 'IDEAL_RATE', 'VARIANTS', 'run_family', 'run_campaign',
           'run_variants']

Log = Callable[[str], None]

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


def run_family(family: str, settings: CampaignSettings, law: Law,
               log: Log = _quiet) -> FamilyRun:
    """Run every controller of the settings on the family's encounters.

    Counterexamples of the paper's law and the node's controller (theorem applies, T
    entered) are re-run with ideal actuators when ``settings.ideal_check``.
    """
    seeds = tuple(encounter_seed(settings.seed, family, i) for i in range(settings.n))
    swept = tuple(sample_encounter(family, s, settings, law.params) for s in seeds)
    spec = build_spec(family, seeds, settings, law)
    configs = controller_configs(law.controller)
    run = FamilyRun(family, seeds, swept, {})
    for name in settings.controllers:
        start = time.perf_counter()
        if name == 'reference':
            ref = run_reference(spec, rejoin_tolerance=settings.rejoin_tolerance)
            run.results[name] = ref.summary
            run.manoeuvres = tuple(ref.plan.describe(i) for i in range(spec.n))
        else:
            run.results[name] = run_spec(spec, avoidance=name != 'none',
                                         controller=configs[name],
                                         rejoin_tolerance=settings.rejoin_tolerance)
        run.timing[name] = time.perf_counter() - start
        log(f'  {family:10s} {name:9s} {run.timing[name]:6.1f} s  '
            f'T entered {np.mean(run.results[name].entered_anti_target):6.1%}')
    if settings.ideal_check:
        for name in ('paper', 'node'):
            r = run.results.get(name)
            if r is None:
                continue
            bad = np.flatnonzero(r.theorem_applies & r.entered_anti_target)
            out = np.full(settings.n, np.nan)
            if bad.size:
                start = time.perf_counter()
                out[bad] = _ideal_entered(family, [seeds[i] for i in bad], settings, law,
                                          configs[name])
                run.timing[f'ideal_{name}'] = time.perf_counter() - start
            run.ideal[name] = out
    return run


def run_campaign(settings: CampaignSettings, log: Log = _quiet) -> CampaignResult:
    """Run a campaign: every family, every controller, aggregates and counterexamples."""
    law = load_law_parts(settings.params_file)
    created = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds')
    started = time.perf_counter()
    runs = [run_family(family, settings, law, log) for family in settings.families]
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


def run_variants(result: CampaignResult, n: int, log: Log = _quiet) -> dict[str, Any]:
    """Run :data:`VARIANTS` on the first ``n`` encounters of each family of a campaign.

    Rates are pooled over families, over all those encounters, over those where the theorem's
    assumptions hold for the default gains, and over those the reference avoids.
    """
    settings = dataclasses.replace(result.settings, n=n)
    law = result.law
    pooled: dict[str, list[BatchSummary]] = {name: [] for name in VARIANTS}
    applies, avoidable, baselines = [], [], []
    for run in result.runs:
        spec = build_spec(run.family, run.seeds[:n], settings, law)
        applies.append(run.results['node'].theorem_applies[:n])
        none = run.results.get('none')
        baselines.append(none.take(np.arange(min(n, none.n))) if none is not None else None)
        ref = run.results.get('reference')
        avoidable.append(~ref.entered_anti_target[:n] if ref is not None
                         else np.ones(spec.n, dtype=bool))
        for name, (ctl_changes, law_changes) in VARIANTS.items():
            start = time.perf_counter()
            controller = law.controller.replace(**ctl_changes)
            variant = dataclasses.replace(spec, params=law.params.replace(**law_changes),
                                          controller=controller)
            pooled[name].append(run_spec(variant, controller=controller,
                                         rejoin_tolerance=settings.rejoin_tolerance))
            log(f'  variant {name:36s} {run.family:10s} {time.perf_counter() - start:5.1f} s')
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
