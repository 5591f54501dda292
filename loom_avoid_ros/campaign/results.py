"""What a campaign produced: per-family runs and :class:`CampaignResult` (its JSON document).

The JSON document (``format`` 1) holds the settings, the gains, per-controller aggregates
(overall and per family), every counterexample and every encounter's outcome under every
controller. :meth:`CampaignResult.from_json` rebuilds the per-family arrays from the encounter
records, so a saved campaign re-renders its report and figures without simulating again.
"""

from __future__ import annotations

import collections
import json
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.batch import BATCH_SUMMARY_KEYS, BatchSummary
from ..core.reference import EscapeGrid
from . import CONTROLLER_TITLES
from .sampling import Swept
from .settings import CampaignSettings, Law, controller_configs, controller_dict
from .stats import num

__all__ = ['CLASS_TEXT', 'RESULT_KEYS', 'SweptColumns', 'FamilyRun', 'CampaignResult',
           'classify', 'counterexamples', 'manoeuvre_counts']

CLASS_TEXT = {
    'unavoidable': 'the full-information reference also enters T',
    'law': 'avoidable, and the law still enters T with ideal actuators (500 Hz, no limits)',
    'actuator limits': 'avoidable; with ideal actuators the law stays out of T',
    'avoidable': 'avoidable (no ideal-actuator re-check)',
    'unclassified': 'not classified (no reference run)',
}
"""What each counterexample class means."""

RESULT_KEYS = {'rho_min': 'rho_min', 'tau_min': 'tau_min', 'anti_target': 'entered_anti_target',
               'collided': 'collided', 'max_abs_u_ca': 'max_abs_u_ca',
               'saturated_fraction': 'saturated_fraction',
               'saturated_time_fraction': 'saturated_time_fraction',
               'max_tracking_error': 'max_tracking_error', 'rejoin_time': 'rejoin_time',
               't_enter': 't_enter', 'min_margin': 'min_margin',
               'theorem_applies': 'theorem_applies',
               'obstacle_within_bounds': 'obstacle_within_bounds',
               'robot_speed_within_bounds': 'robot_speed_within_bounds'}
"""Per-encounter record key -> :class:`~loom_avoid_ros.core.batch.BatchSummary` field."""

_NOT_FOR_REFERENCE = ('max_abs_u_ca', 'saturated_fraction', 'saturated_time_fraction')
"""Record keys the reference has no use for (it sends commands, not u_ca)."""

_MANOEUVRE_KINDS = ('tracking only', 'turn-and-run', 'dodge')


class SweptColumns(Sequence[Swept]):
    """The swept parameters of many encounters as four float arrays (32 bytes an encounter).

    A sequence of :class:`~.sampling.Swept` (element i is rebuilt on access, exactly the
    floats it was made of); a campaign of 10⁶ encounters keeps these, not 10⁶ objects.

    Attributes:
        columns: Field of :class:`~.sampling.Swept` -> float array (n,).
    """

    __slots__ = ('columns',)
    FIELDS = ('speed', 'angle', 'miss', 't_conflict')

    def __init__(self, columns: Mapping[str, np.ndarray]) -> None:
        self.columns = {k: np.asarray(columns[k], dtype=float) for k in self.FIELDS}

    @classmethod
    def of(cls, swept: Sequence[Swept]) -> SweptColumns:
        """The columns of a sequence of :class:`~.sampling.Swept` (itself if it is one)."""
        if isinstance(swept, SweptColumns):
            return swept
        return cls({k: np.array([getattr(s, k) for s in swept], dtype=float)
                    for k in cls.FIELDS})

    @classmethod
    def concatenate(cls, parts: Sequence[Sequence[Swept]]) -> SweptColumns:
        """One sequence from consecutive parts."""
        cols = [cls.of(p).columns for p in parts]
        return cls({k: np.concatenate([c[k] for c in cols]) for k in cls.FIELDS})

    def __len__(self) -> int:
        return len(self.columns['speed'])

    def __getitem__(self, index: Any) -> Any:
        if isinstance(index, slice):
            return SweptColumns({k: v[index] for k, v in self.columns.items()})
        return Swept(*(float(self.columns[k][index]) for k in self.FIELDS))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Sequence) or len(other) != len(self):
            return False
        theirs = SweptColumns.of(other).columns  # type: ignore[arg-type]
        return all(np.array_equal(self.columns[k], theirs[k]) for k in self.FIELDS)

    __hash__ = None  # type: ignore[assignment]


@dataclass
class FamilyRun:
    """Every controller's outcome on one family's encounters.

    Attributes:
        family: The family.
        seeds: Encounter seeds, in order.
        swept: Swept parameters per encounter (kept as :class:`SweptColumns`).
        results: Controller name -> per-encounter metrics.
        manoeuvres: The reference's chosen manoeuvre per encounter (empty without reference).
        ideal: Controller -> ideal-actuator outcome of its counterexamples (1.0: still enters
            T, 0.0: does not, nan: not re-run); not saved in the JSON.
        timing: Wall time per controller run [s].
    """

    family: str
    seeds: tuple[int, ...]
    swept: Sequence[Swept]
    results: dict[str, BatchSummary]
    manoeuvres: tuple[str, ...] = ()
    ideal: dict[str, np.ndarray] = field(default_factory=dict)
    timing: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.swept = SweptColumns.of(self.swept)

    @property
    def n(self) -> int:
        """Number of encounters."""
        return len(self.seeds)

    def column(self, name: str) -> np.ndarray:
        """One swept parameter of every encounter (a field of :class:`Swept`)."""
        return SweptColumns.of(self.swept).columns[name].copy()

    def records(self) -> list[dict[str, Any]]:
        """The per-encounter JSON records."""
        return list(self.iter_records())

    def iter_records(self) -> Iterator[dict[str, Any]]:
        """The per-encounter JSON records, one at a time."""
        first = next(iter(self.results.values()))
        for i, (seed, swept) in enumerate(zip(self.seeds, self.swept)):
            results = {}
            for name, r in self.results.items():
                row = {}
                for short, key in RESULT_KEYS.items():
                    if name == 'reference' and short in _NOT_FOR_REFERENCE:
                        continue
                    value = getattr(r, key)[i]
                    row[short] = bool(value) if value.dtype == bool else num(value)
                if name == 'reference' and self.manoeuvres:
                    row['manoeuvre'] = self.manoeuvres[i]
                results[name] = row
            yield {
                'family': self.family, 'index': i, 'seed': seed, 'speed': num(swept.speed),
                'angle_deg': num(math.degrees(swept.angle)), 'miss': num(swept.miss),
                't_conflict': num(swept.t_conflict),
                'outside_A': bool(first.outside_avoidance_set[i]), 'results': results}

    @classmethod
    def concatenate(cls, parts: Sequence[FamilyRun]) -> FamilyRun:
        """One run from consecutive chunks of the same family (timings add up)."""
        first = parts[0]
        timing: dict[str, float] = {}
        for part in parts:
            for key, value in part.timing.items():
                timing[key] = timing.get(key, 0.0) + value
        return cls(first.family, tuple(s for p in parts for s in p.seeds),
                   SweptColumns.concatenate([p.swept for p in parts]),
                   {name: BatchSummary.concatenate([p.results[name] for p in parts])
                    for name in first.results},
                   tuple(m for p in parts for m in p.manoeuvres),
                   {name: np.concatenate([p.ideal[name] for p in parts]) for name in first.ideal},
                   timing)

    @classmethod
    def from_records(cls, family: str, records: Sequence[Mapping[str, Any]],
                     timing: Mapping[str, float] | None = None) -> FamilyRun:
        """Inverse of :meth:`records`; metrics the records do not hold are nan (-1, False)."""
        n = len(records)
        results: dict[str, BatchSummary] = {}
        outside = np.array([bool(e['outside_A']) for e in records])
        for name in records[0]['results']:
            metrics: dict[str, np.ndarray] = {'outside_avoidance_set': outside}
            for short, key in RESULT_KEYS.items():
                if short not in records[0]['results'][name]:
                    continue
                values = [e['results'][name][short] for e in records]
                metrics[key] = (np.array(values, dtype=bool) if isinstance(values[0], bool)
                                else np.array([np.nan if v is None else v for v in values]))
            for key in BATCH_SUMMARY_KEYS:
                if key not in metrics:
                    metrics[key] = (np.full(n, -1) if key == 'engagements' else
                                    np.zeros(n, dtype=bool) if key.endswith('bounds')
                                    else np.full(n, np.nan))
            results[name] = BatchSummary.from_metrics(metrics)
        manoeuvres = tuple(e['results']['reference']['manoeuvre'] for e in records
                           if 'manoeuvre' in e['results'].get('reference', {}))
        swept = tuple(Swept(e['speed'], math.radians(e['angle_deg']), e['miss'],
                            e['t_conflict']) for e in records)
        return cls(family, tuple(int(e['seed']) for e in records), swept, results,
                   manoeuvres if len(manoeuvres) == n else (), {}, dict(timing or {}))


def classify(run: FamilyRun, name: str, i: int) -> str:
    """The class (:data:`CLASS_TEXT`) of encounter ``i`` entering T under controller ``name``."""
    ref = run.results.get('reference')
    if ref is not None and bool(ref.entered_anti_target[i]):
        return 'unavoidable'
    ideal = run.ideal.get(name)
    if ideal is not None and not math.isnan(float(ideal[i])):
        return 'law' if bool(ideal[i]) else 'actuator limits'
    return 'avoidable' if ref is not None else 'unclassified'


def counterexamples(runs: Sequence[FamilyRun]) -> list[dict[str, Any]]:
    """Every encounter where the theorem's assumptions hold and the law entered T.

    Covers the paper's law and the node's controller; each record carries its class
    (:data:`CLASS_TEXT`).
    """
    out = []
    for run in runs:
        for name in ('paper', 'node'):
            r = run.results.get(name)
            if r is None:
                continue
            for i in np.flatnonzero(r.theorem_applies & r.entered_anti_target):
                i = int(i)
                s = run.swept[i]
                out.append({
                    'family': run.family, 'index': i, 'seed': run.seeds[i],
                    'controller': name, 'class': classify(run, name, i),
                    'speed': num(s.speed), 'angle_deg': num(math.degrees(s.angle)),
                    'miss': num(s.miss), 't_conflict': num(s.t_conflict),
                    'rho_min': num(r.rho_min[i]), 'tau_min': num(r.tau_min[i]),
                    't_enter': num(r.t_enter[i]), 'collided': bool(r.collided[i]),
                    'max_abs_u_ca': num(r.max_abs_u_ca[i])})
    return out


def manoeuvre_counts(runs: Sequence[FamilyRun]) -> dict[str, int]:
    """How often the reference chose each kind of manoeuvre ({} without reference)."""
    if not all(run.manoeuvres for run in runs):
        return {}
    counts = collections.Counter(text.split(':')[0] for run in runs for text in run.manoeuvres)
    return {kind: counts.get(kind, 0) for kind in _MANOEUVRE_KINDS}


def _reference_description(chosen: Mapping[str, int]) -> dict[str, Any]:
    grid = EscapeGrid()
    return {
        'description': 'oracle (true states, true obstacle model) searching turn-and-run '
                       'escapes (track the mission until t_s, turn at the robot limits to '
                       'a fixed heading, hold it at a fixed speed) and range-triggered '
                       'dodges (perpendicular to the obstacle velocity within a trigger '
                       'range, else track or flee); best of tracking only and every '
                       'candidate by (no collision, outside T, margin); searched only '
                       'where tracking alone enters T',
        'grid': {'start_times': list(grid.start_times), 'headings': grid.headings,
                 'speed_fractions': list(grid.speed_fractions),
                 'dodge_triggers': list(grid.triggers)},
        'candidates': grid.size, 'chosen': dict(chosen)}


@dataclass
class CampaignResult:
    """A campaign's outcome: the runs, and the aggregates computed from them once.

    Attributes:
        settings: What was sampled and run.
        law: The gains.
        runs: One :class:`FamilyRun` per family, in order.
        controllers: Controller -> aggregate over all families (``stats.aggregate``).
        by_family: Family -> controller -> aggregate.
        counterexamples: See :func:`counterexamples` (``file`` added once exported).
        created: ISO time of the run (UTC).
        wall_time: Wall time of the whole campaign [s].
    """

    settings: CampaignSettings
    law: Law
    runs: list[FamilyRun]
    controllers: dict[str, dict[str, Any]]
    by_family: dict[str, dict[str, dict[str, Any]]]
    counterexamples: list[dict[str, Any]]
    created: str
    wall_time: float

    def run(self, family: str) -> FamilyRun:
        """The run of ``family``."""
        return next(r for r in self.runs if r.family == family)

    def pooled(self, name: str) -> BatchSummary:
        """Controller ``name``'s metrics over every family, in order."""
        return BatchSummary.concatenate([r.results[name] for r in self.runs])

    def controller_configs(self) -> dict[str, dict[str, Any]]:
        """The document's ``controller_configs``: description and tuning of each controller."""
        configs = controller_configs(self.law.controller)
        return {name: ({'description': CONTROLLER_TITLES[name],
                        'config': controller_dict(configs[name]),
                        'avoidance': name != 'none'} if name in configs else
                       {'description': CONTROLLER_TITLES[name]})
                for name in self.settings.controllers}

    def reference(self) -> dict[str, Any]:
        """The document's ``reference``: what the reference searched and what it chose."""
        return _reference_description(manoeuvre_counts(self.runs))

    def to_dict(self, encounters: bool = True) -> dict[str, Any]:
        """The JSON document (``format`` 1); ``encounters=False`` leaves out the records."""
        s = self.settings
        doc = {
            'tool': 'python -m loom_avoid_ros campaign', 'format': 1, 'created': self.created,
            'seed': s.seed, 'families': list(s.families), 'n_per_family': s.n,
            'settings': s.as_dict(), 'gains': self.law.as_dict(),
            'controller_configs': self.controller_configs(),
            'reference': self.reference(),
            'controllers': self.controllers, 'by_family': self.by_family,
            'counterexamples': self.counterexamples,
            'timing': {r.family: {k: round(v, 2) for k, v in r.timing.items()}
                       for r in self.runs},
            'wall_time': round(self.wall_time, 1),
        }
        if encounters:
            doc['encounters'] = [rec for run in self.runs for rec in run.records()]
        return doc

    def to_json(self) -> str:
        """The JSON document as text (strict JSON: no NaN)."""
        return json.dumps(self.to_dict(), indent=1, allow_nan=False) + '\n'

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> CampaignResult:
        """Inverse of :meth:`to_dict` (keys it does not know are ignored)."""
        settings = CampaignSettings.from_dict(doc['settings'])
        by_family: dict[str, list[Mapping[str, Any]]] = {f: [] for f in doc['families']}
        for record in doc['encounters']:
            by_family[record['family']].append(record)
        runs = [FamilyRun.from_records(f, recs, doc.get('timing', {}).get(f))
                for f, recs in by_family.items() if recs]
        gains = dict(doc['gains'])
        if 'controller' not in gains:  # written before the gains carried it
            gains['controller'] = doc['controller_configs'].get('node', {}).get('config', {})
        return cls(settings, Law.from_dict(gains), runs, dict(doc['controllers']),
                   dict(doc['by_family']), [dict(c) for c in doc['counterexamples']],
                   str(doc['created']), float(doc['wall_time']))

    @classmethod
    def from_json(cls, text: str) -> CampaignResult:
        """Inverse of :meth:`to_json`."""
        return cls.from_dict(json.loads(text))
