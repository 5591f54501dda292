"""Safety campaign: measure where the avoidance guarantee holds (``campaign`` and ``report``).

``python -m loom_avoid_ros campaign --family F --n N --seed S --json OUT [--png DIR]`` samples N
encounters of a family (obstacle speed swept up to V_o,max, approach angle, miss distance and
conflict time swept), runs them through the batch simulator with four controllers -- no
avoidance, the paper's law as printed, the controller the nodes run and a full-information
reference -- and writes per-controller rates, per-encounter outcomes (each with the seed that
regenerates it), plots, and every counterexample to the theorem as a replayable scenario YAML.

``python -m loom_avoid_ros report`` runs the campaign over every family (and again through a
noisy, delayed camera) and writes ``docs/safety.md`` with its figures.

Module-level imports are stdlib only (numpy, matplotlib and the core load inside functions), so
building the command line stays cheap.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

    from .core.batch import BatchSpec
    from .core.controller import ControllerConfig
    from .core.params import AvoidanceParams
    from .core.tracking import TrackingGains

__all__ = ['FAMILIES', 'CONTROLLERS', 'CONTROLLER_TITLES', 'ANGLE_RANGES', 'NOISY_CAMERA',
           'CampaignSettings', 'Law', 'load_law_parts', 'controller_configs', 'encounter_seed',
           'sample_encounter', 'encounter_mapping_for', 'run_family', 'run_campaign_data',
           'aggregate', 'counterexamples', 'export_counterexamples', 'plot_campaign',
           'VARIANTS', 'run_variants', 'representative', 'write_json', 'CLASS_TEXT',
           'render_report', 'configure_campaign', 'run_campaign', 'configure_report',
           'run_report']

FAMILIES = ('head-on', 'crossing', 'overtaking', 'zig-zag', 'pursuit', 'random')
"""Encounter families (the same as ``core.encounters.FAMILIES``, without importing numpy)."""

CONTROLLERS = ('none', 'paper', 'node', 'reference')
"""Controllers compared on the same encounters."""

CONTROLLER_TITLES = {
    'none': 'no avoidance',
    'paper': "paper's law as printed",
    'node': 'controller the nodes run',
    'reference': 'full-information reference',
}

ANGLE_RANGES = {
    'head-on': (180.0, 180.0), 'crossing': (15.0, 165.0), 'overtaking': (0.0, 0.0),
    'zig-zag': (90.0, 180.0), 'pursuit': (0.0, 180.0), 'random': (0.0, 180.0),
}
"""Swept |approach angle| per family [deg] (pi: head-on, 90: from the side, 0: from behind);
the side (left or right) is drawn too."""

NOISY_CAMERA = {'los_noise_std': 0.01, 'los_rate_noise_std': 0.02, 'loom_noise_std': 0.05,
                'delay': 0.06, 'dropout': 0.05}
"""The realistic camera of ``paper_scenario_1_noisy`` ([rad], [rad/s], [1/s], [s], [1])."""

_IDEAL_LIMITS = {'v_max': 100.0, 'w_max': 1e6, 'a_max': 1e6, 'alpha_max': 1e9}
_IDEAL_RATE = 500.0       # [Hz] control rate of the ideal-actuator re-check
_IDEAL_TURN_LIMIT = 1e6   # [rad/s]
_OVERTAKE_MARGIN = 0.2    # [m/s] overtaking obstacles are at least this faster than the mission
_SPEED_BINS = 10
_ANGLE_BINS = 9


@dataclass(frozen=True)
class CampaignSettings:
    """What a campaign samples and runs.

    Attributes:
        seed: Campaign seed; every encounter's own seed derives from it.
        n: Encounters per family.
        families: Families to run.
        duration: Simulated time per encounter [s].
        control_rate: Control rate [Hz] (zero-order hold between steps).
        mission_speed: Speed of the virtual target along the path [m/s].
        speed_min: Lowest obstacle speed swept [m/s] (the highest is V_o,max).
        miss_max: Aim offsets are swept in [-miss_max, miss_max] [m].
        t_conflict: Range of conflict times swept [s] (how soon the obstacle would hit);
            raised where needed so the obstacle starts ``start_range_min`` away.
        start_range_min: Smallest initial range [m] (beyond the largest avoidance set).
        perception: Camera realism overrides (PerceptionConfig fields).
        params_file: Gains (ROS params file or plain mapping); None: the paper's.
        controllers: Controllers to run (subset of :data:`CONTROLLERS`).
        rejoin_tolerance: Tracking error counted as back on the mission [m].
        ideal_check: Re-run counterexamples with ideal actuators (500 Hz, no limits).
    """

    seed: int = 1
    n: int = 200
    families: tuple[str, ...] = FAMILIES
    duration: float = 30.0
    control_rate: float = 50.0
    mission_speed: float = 0.4
    speed_min: float = 0.1
    miss_max: float = 1.0
    t_conflict: tuple[float, float] = (3.0, 10.0)
    start_range_min: float = 2.5
    perception: Mapping[str, float] = field(default_factory=dict)
    params_file: str | None = None
    controllers: tuple[str, ...] = CONTROLLERS
    rejoin_tolerance: float = 0.5
    ideal_check: bool = True

    def __post_init__(self) -> None:
        from .core.errors import ParameterError

        unknown = [f for f in self.families if f not in FAMILIES] or ['(none)']
        if unknown != ['(none)'] or not self.families:
            raise ParameterError('family', f'unknown family {unknown[0]!r} '
                                           f'(known: {", ".join(FAMILIES)}, all)')
        bad = [c for c in self.controllers if c not in CONTROLLERS] or ['(none)']
        if bad != ['(none)'] or not self.controllers:
            raise ParameterError('controllers', f'unknown controller {bad[0]!r} '
                                                f'(known: {", ".join(CONTROLLERS)})')
        if not (isinstance(self.n, int) and self.n >= 1):
            raise ParameterError('n', f'must be a positive integer, got {self.n!r}')
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise ParameterError('seed', f'must be an integer >= 0, got {self.seed!r}')
        for name in ('duration', 'control_rate', 'mission_speed', 'rejoin_tolerance'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(name, f'must be positive, got {value!r}')
        if not (math.isfinite(self.speed_min) and self.speed_min >= 0.0):
            raise ParameterError('speed_min', f'must be >= 0 m/s, got {self.speed_min!r}')
        if not (math.isfinite(self.start_range_min) and self.start_range_min >= 0.0):
            raise ParameterError('start_range_min', f'must be >= 0 m, got '
                                                    f'{self.start_range_min!r}')
        if not (math.isfinite(self.miss_max) and self.miss_max >= 0.0):
            raise ParameterError('miss_max', f'must be >= 0 m, got {self.miss_max!r}')
        lo, hi = self.t_conflict
        if not (0.0 < lo <= hi < self.duration):
            raise ParameterError('t_conflict', f'need 0 < low <= high < duration, got '
                                               f'{self.t_conflict!r}')

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly copy."""
        out = dataclasses.asdict(self)
        out['perception'] = dict(self.perception)
        out['families'] = list(self.families)
        out['controllers'] = list(self.controllers)
        out['t_conflict'] = list(self.t_conflict)
        return out


@dataclass(frozen=True)
class Law:
    """The gains a campaign runs with: law parameters, node controller, tracking gains."""

    params: AvoidanceParams
    controller: ControllerConfig
    tracking: TrackingGains
    source: str


def load_law_parts(params_file: str | None) -> Law:
    """Gains from a params file (see ``core.config.load_law``), or the paper's defaults."""
    from .core.controller import ControllerConfig
    from .core.params import AvoidanceParams
    from .core.tracking import TrackingGains

    if params_file is None:
        return Law(AvoidanceParams(), ControllerConfig(), TrackingGains(), "paper's defaults")
    from .core.config import load_law

    params, controller, tracking, _ = load_law(params_file)
    return Law(params, controller, tracking, str(params_file))


def controller_configs(node: ControllerConfig) -> dict[str, ControllerConfig]:
    """The controller-layer tuning of every controller that runs the law.

    ``paper``: eq. ``ca_control`` as printed -- always on, alpha_0 = sign(psi - lambda) every
    step, no side hold, the tracking law's speed; only the robot's turn-rate saturation is kept.
    ``node``: what the avoidance node runs (its defaults, or the params file's).
    """
    paper = node.replace(engagement='always', side_rule='raw', side_fade=0.0,
                         speed_policy='tracking', release_hold=0.0)
    return {'none': node, 'paper': paper, 'node': node}


def _controller_dict(cfg: ControllerConfig) -> dict[str, Any]:
    out = {}
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        out[f.name] = value.value if hasattr(value, 'value') else value
    return out


def encounter_seed(seed: int, family: str, index: int) -> int:
    """The seed of encounter ``index`` of ``family`` in the campaign ``seed`` (a uint32)."""
    import numpy as np

    sequence = np.random.SeedSequence(seed, spawn_key=(FAMILIES.index(family), index))
    return int(sequence.generate_state(1, np.uint32)[0])


def sample_encounter(family: str, seed: int, settings: CampaignSettings,
                     v_o_max: float) -> dict[str, float]:
    """The swept parameters of one encounter, drawn from its own ``seed``.

    Returns:
        speed [m/s] in [speed_min, V_o,max], angle [rad] (signed: + from the left),
        miss [m], t_conflict [s].
    """
    import numpy as np

    u = np.random.default_rng(seed).random(5)
    lo, hi = ANGLE_RANGES[family]
    side = 1.0 if u[1] < 0.5 else -1.0
    t_lo, t_hi = settings.t_conflict
    v_lo = settings.speed_min
    if family == 'overtaking':  # an overtaking obstacle is faster than the mission
        v_lo = max(v_lo, settings.mission_speed + _OVERTAKE_MARGIN)
    speed = v_lo + u[0] * (max(v_o_max, v_lo) - v_lo)
    angle = side * math.radians(lo + u[2] * (hi - lo))
    miss = settings.miss_max * (2.0 * u[3] - 1.0)
    t_conflict = t_lo + u[4] * (t_hi - t_lo)
    # Start at least start_range_min from the robot (later conflict if needed, at most 3/4 of
    # the run): the obstacle starts at t_c (mission + V_o u) + miss (-u_y, u_x), with u the
    # unit vector toward where it comes from (see core.encounters).
    ux, uy = -math.cos(angle), math.sin(angle)
    ax, ay = settings.mission_speed + speed * ux, speed * uy
    bx, by = -miss * uy, miss * ux
    qa, qb = ax * ax + ay * ay, ax * bx + ay * by
    qc = bx * bx + by * by - settings.start_range_min ** 2
    disc = qb * qb - qa * qc
    if qa > 0.0 and disc > 0.0:
        t_conflict = max(t_conflict, (-qb + math.sqrt(disc)) / qa)
    return {'speed': float(speed), 'angle': float(angle), 'miss': float(miss),
            't_conflict': float(min(t_conflict, 0.75 * settings.duration))}


def encounter_mapping_for(family: str, seed: int, settings: CampaignSettings, law: Law,
                          controller: ControllerConfig | None = None, *,
                          control_rate: float | None = None,
                          robot_limits: Mapping[str, float] | None = None) -> dict[str, Any]:
    """The scenario mapping of a campaign encounter (what a counterexample YAML holds)."""
    from .core.encounters import encounter_mapping

    swept = sample_encounter(family, seed, settings, law.params.v_o_max)
    return encounter_mapping(
        family, speed=swept['speed'], angle=swept['angle'], miss=swept['miss'], seed=seed,
        duration=settings.duration, t_conflict=swept['t_conflict'],
        mission_speed=settings.mission_speed,
        control_rate=control_rate or settings.control_rate,
        perception=dict(settings.perception) or None, params=law.params.as_dict(),
        controller=_controller_dict(controller or law.controller),
        turn_rate=law.params.psi_dot_o_max,
        tracking={'k_heading': law.tracking.k_heading, 'k_speed': law.tracking.k_speed},
        robot_limits=dict(robot_limits) if robot_limits else None)


# Running ---------------------------------------------------------------------------------------

def _spec(family: str, seeds: Sequence[int], settings: CampaignSettings, law: Law,
          **kw: Any) -> BatchSpec:
    from .core.batch import BatchSpec
    from .core.scenario import scenario_from_mapping

    return BatchSpec.from_scenarios([
        scenario_from_mapping(encounter_mapping_for(family, s, settings, law, **kw),
                              f'{family} seed {s}') for s in seeds])


def _ideal_entered(family: str, seeds: Sequence[int], settings: CampaignSettings, law: Law,
                   controller: ControllerConfig) -> np.ndarray:
    """Whether each encounter still enters T with ideal actuators (500 Hz, no limits)."""
    from .core.batch import run_spec

    ideal = controller.replace(turn_rate_limit=_IDEAL_TURN_LIMIT)
    spec = _spec(family, seeds, settings, law, controller=ideal, control_rate=_IDEAL_RATE,
                 robot_limits=_IDEAL_LIMITS)
    summary, _ = run_spec(spec, controller=ideal, rejoin_tolerance=settings.rejoin_tolerance)
    return summary['entered_anti_target']


def run_family(family: str, settings: CampaignSettings, law: Law,
               log: Callable[[str], None] = lambda _: None) -> dict[str, Any]:
    """Run every controller on the family's encounters.

    Returns:
        ``seeds`` (list), ``swept`` (name -> array), ``results`` (controller -> metrics
        arrays), ``reference`` (the chosen escape per encounter), ``ideal`` (controller ->
        array of ideal-actuator outcomes of its counterexamples, nan elsewhere), ``timing``.
    """
    import numpy as np

    from .core.batch import run_spec
    from .core.reference import run_reference

    seeds = [encounter_seed(settings.seed, family, i) for i in range(settings.n)]
    swept_rows = [sample_encounter(family, s, settings, law.params.v_o_max) for s in seeds]
    swept = {k: np.array([row[k] for row in swept_rows]) for k in swept_rows[0]}
    spec = _spec(family, seeds, settings, law)
    configs = controller_configs(law.controller)
    results: dict[str, dict[str, np.ndarray]] = {}
    timing: dict[str, float] = {}
    reference: dict[str, Any] = {}
    for name in settings.controllers:
        start = time.perf_counter()
        if name == 'reference':
            ref = run_reference(spec, rejoin_tolerance=settings.rejoin_tolerance)
            results[name] = ref.summary
            reference = {'plan': ref.plan, 'searched': ref.searched,
                         'candidates': ref.candidates}
        else:
            results[name], _ = run_spec(spec, avoidance=name != 'none',
                                        controller=configs[name],
                                        rejoin_tolerance=settings.rejoin_tolerance)
        timing[name] = time.perf_counter() - start
        log(f'  {family:10s} {name:9s} {timing[name]:6.1f} s  '
            f'T entered {np.mean(results[name]["entered_anti_target"]):6.1%}')
    ideal: dict[str, np.ndarray] = {}
    if settings.ideal_check:
        for name in ('paper', 'node'):
            if name not in results:
                continue
            r = results[name]
            bad = np.flatnonzero(r['theorem_applies'] & r['entered_anti_target'])
            out = np.full(settings.n, np.nan)
            if bad.size:
                start = time.perf_counter()
                out[bad] = _ideal_entered(family, [seeds[i] for i in bad], settings, law,
                                          configs[name])
                timing[f'ideal_{name}'] = time.perf_counter() - start
            ideal[name] = out
    return {'family': family, 'seeds': seeds, 'swept': swept, 'results': results,
            'reference': reference, 'ideal': ideal, 'timing': timing}


# Aggregates and JSON -------------------------------------------------------------------------

def _num(value: Any, digits: int = 6) -> Any:
    """JSON-safe number: non-finite -> None, floats to ``digits`` significant digits."""
    if isinstance(value, (bool, int)) or value is None:
        return value
    value = float(value)
    if not math.isfinite(value):
        return None
    return float(f'{value:.{digits}g}')


def _wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson interval of a rate k/n."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def _quantiles(values: np.ndarray) -> dict[str, Any]:
    import numpy as np

    if len(values) == 0:
        return {'p50': None, 'p99': None, 'max': None}
    return {'p50': _num(np.median(values)), 'p99': _num(np.percentile(values, 99)),
            'max': _num(np.max(values))}


def aggregate(summary: Mapping[str, np.ndarray], mask: np.ndarray | None = None,
              reference: Mapping[str, np.ndarray] | None = None) -> dict[str, Any]:
    """Rates and quantiles of one controller over (a subset of) encounters.

    Args:
        summary: The controller's per-encounter metrics.
        mask: Encounters to include (default all).
        reference: The reference's metrics, to also report the rate over avoidable encounters.
    """
    import numpy as np

    n_all = len(summary['rho_min'])
    mask = np.ones(n_all, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    n = int(np.count_nonzero(mask))
    if n == 0:
        return {'n': 0}

    def rate(key: str, sub: np.ndarray = mask) -> float:
        return float(np.count_nonzero(summary[key] & sub)) / max(int(np.count_nonzero(sub)), 1)

    rho = summary['rho_min'][mask]
    applies = mask & summary['theorem_applies']
    t_hits = int(np.count_nonzero(summary['entered_anti_target'] & mask))
    rejoin = summary['rejoin_time'][mask]
    rejoined = np.isfinite(rejoin)
    out: dict[str, Any] = {
        'n': n,
        'collision_rate': rate('collided'),
        'anti_target_rate': rate('entered_anti_target'),
        'anti_target_ci95': [_num(x) for x in _wilson(t_hits, n)],
        'rho_min': {f'p{q}': _num(np.percentile(rho, q)) for q in (1, 5, 50)},
        'tau_min_p50': _num(np.median(summary['tau_min'][mask])),
        'max_abs_u_ca': {'p50': _num(np.median(summary['max_abs_u_ca'][mask])),
                         'p99': _num(np.percentile(summary['max_abs_u_ca'][mask], 99)),
                         'max': _num(np.max(summary['max_abs_u_ca'][mask]))},
        'max_abs_u_ca_outside_T': _quantiles(summary['max_abs_u_ca'][
            mask & ~summary['entered_anti_target']]),
        'saturated_time_fraction_mean': _num(np.mean(summary['saturated_time_fraction'][mask])),
        'saturated_fraction_engaged_mean': _num(np.mean(summary['saturated_fraction'][mask])),
        'max_tracking_error_p50': _num(np.median(summary['max_tracking_error'][mask])),
        'rejoined_fraction': _num(np.mean(rejoined)),
        'rejoin_time_p50': _num(np.median(rejoin[rejoined])) if rejoined.any() else None,
        'theorem_applies_n': int(np.count_nonzero(applies)),
    }
    if out['theorem_applies_n']:
        k = int(np.count_nonzero(summary['entered_anti_target'] & applies))
        out['theorem_applies_anti_target_rate'] = k / out['theorem_applies_n']
        out['theorem_applies_anti_target_ci95'] = [_num(x) for x in
                                                   _wilson(k, out['theorem_applies_n'])]
        out['theorem_applies_collision_rate'] = rate('collided', applies)
    if reference is not None:
        avoidable = mask & ~reference['entered_anti_target']
        out['avoidable_n'] = int(np.count_nonzero(avoidable))
        if out['avoidable_n']:
            out['avoidable_anti_target_rate'] = rate('entered_anti_target', avoidable)
            both = avoidable & applies
            out['avoidable_theorem_applies_n'] = int(np.count_nonzero(both))
            if out['avoidable_theorem_applies_n']:
                out['avoidable_theorem_applies_anti_target_rate'] = rate(
                    'entered_anti_target', both)
    return out


def _classify(family_run: Mapping[str, Any], name: str, i: int) -> str:
    ref = family_run['results'].get('reference')
    if ref is not None and bool(ref['entered_anti_target'][i]):
        return 'unavoidable'
    ideal = family_run['ideal'].get(name)
    if ideal is not None and not math.isnan(float(ideal[i])):
        return 'law' if bool(ideal[i]) else 'actuator limits'
    return 'avoidable' if ref is not None else 'unclassified'


CLASS_TEXT = {
    'unavoidable': 'the full-information reference also enters T',
    'law': 'avoidable, and the law still enters T with ideal actuators (500 Hz, no limits)',
    'actuator limits': 'avoidable; with ideal actuators the law stays out of T',
    'avoidable': 'avoidable (no ideal-actuator re-check)',
    'unclassified': 'not classified (no reference run)',
}
"""What each counterexample class means."""


def counterexamples(runs: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Every encounter where the theorem's assumptions hold and the law entered T.

    Covers the paper's law and the node's controller; each record carries its class
    (:data:`CLASS_TEXT`).
    """
    import numpy as np

    out = []
    for run in runs:
        for name in ('paper', 'node'):
            r = run['results'].get(name)
            if r is None:
                continue
            for i in np.flatnonzero(r['theorem_applies'] & r['entered_anti_target']):
                i = int(i)
                out.append({
                    'family': run['family'], 'index': i, 'seed': run['seeds'][i],
                    'controller': name, 'class': _classify(run, name, i),
                    'speed': _num(run['swept']['speed'][i]),
                    'angle_deg': _num(math.degrees(run['swept']['angle'][i])),
                    'miss': _num(run['swept']['miss'][i]),
                    't_conflict': _num(run['swept']['t_conflict'][i]),
                    'rho_min': _num(r['rho_min'][i]), 'tau_min': _num(r['tau_min'][i]),
                    't_enter': _num(r['t_enter'][i]), 'collided': bool(r['collided'][i]),
                    'max_abs_u_ca': _num(r['max_abs_u_ca'][i])})
    return out


_RESULT_KEYS = {'rho_min': 'rho_min', 'tau_min': 'tau_min', 'anti_target': 'entered_anti_target',
                'collided': 'collided', 'max_abs_u_ca': 'max_abs_u_ca',
                'saturated_fraction': 'saturated_fraction',
                'saturated_time_fraction': 'saturated_time_fraction',
                'max_tracking_error': 'max_tracking_error', 'rejoin_time': 'rejoin_time',
                't_enter': 't_enter', 'min_margin': 'min_margin',
                'theorem_applies': 'theorem_applies',
                'obstacle_within_bounds': 'obstacle_within_bounds',
                'robot_speed_within_bounds': 'robot_speed_within_bounds'}


def _encounter_records(run: Mapping[str, Any]) -> list[dict[str, Any]]:
    records = []
    ref = run['reference']
    for i, seed in enumerate(run['seeds']):
        results = {}
        for name, r in run['results'].items():
            row = {k: (bool(r[v][i]) if r[v].dtype == bool else _num(r[v][i]))
                   for k, v in _RESULT_KEYS.items()}
            if name == 'reference' and ref:
                row['manoeuvre'] = ref['plan'].describe(i)
                for k in ('max_abs_u_ca', 'saturated_fraction', 'saturated_time_fraction'):
                    row.pop(k)
            results[name] = row
        first = next(iter(run['results'].values()))
        records.append({
            'family': run['family'], 'index': i, 'seed': seed,
            'speed': _num(run['swept']['speed'][i]),
            'angle_deg': _num(math.degrees(run['swept']['angle'][i])),
            'miss': _num(run['swept']['miss'][i]),
            't_conflict': _num(run['swept']['t_conflict'][i]),
            'outside_A': bool(first['outside_avoidance_set'][i]),
            'results': results})
    return records


def run_campaign_data(settings: CampaignSettings,
                      log: Callable[[str], None] = lambda _: None) -> dict[str, Any]:
    """Run a campaign and return its JSON document (see :func:`run_campaign`).

    The per-family arrays stay under the key ``_runs`` and the gains under ``_law`` (neither
    is serialised).
    """
    import numpy as np

    from .core.reference import EscapeGrid

    law = load_law_parts(settings.params_file)
    started = time.perf_counter()
    runs = []
    for family in settings.families:
        runs.append(run_family(family, settings, law, log))
    configs = controller_configs(law.controller)
    ref_all = ({k: np.concatenate([r['results']['reference'][k] for r in runs])
                for k in runs[0]['results']['reference']}
               if 'reference' in settings.controllers else None)
    overall, by_family = {}, {}
    for name in settings.controllers:
        pooled = {k: np.concatenate([r['results'][name][k] for r in runs])
                  for k in runs[0]['results'][name]}
        overall[name] = aggregate(pooled, reference=ref_all)
    for run in runs:
        ref = run['results'].get('reference')
        by_family[run['family']] = {name: aggregate(r, reference=ref)
                                    for name, r in run['results'].items()}
    grid = EscapeGrid()
    kinds = {}
    if 'reference' in settings.controllers:
        from .core.reference import DODGE, TRACK, TURN_AND_RUN

        plans = np.concatenate([r['reference']['plan'].kind for r in runs])
        kinds = {'tracking only': int(np.count_nonzero(plans == TRACK)),
                 'turn-and-run': int(np.count_nonzero(plans == TURN_AND_RUN)),
                 'dodge': int(np.count_nonzero(plans == DODGE))}
    doc = {
        'tool': 'python -m loom_avoid_ros campaign', 'format': 1,
        'created': datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
        'seed': settings.seed, 'families': list(settings.families), 'n_per_family': settings.n,
        'settings': settings.as_dict(),
        'gains': {'source': law.source, 'params': law.params.as_dict(),
                  'conditions': [c.describe() for c in law.params.conditions()],
                  'conditions_hold': not law.params.violations(),
                  'u_bound_as_printed': _num(law.params.u_max_bound()),
                  'tracking': dataclasses.asdict(law.tracking)},
        'controller_configs': {name: ({'description': CONTROLLER_TITLES[name],
                                       'config': _controller_dict(configs[name]),
                                       'avoidance': name != 'none'}
                                      if name in configs else
                                      {'description': CONTROLLER_TITLES[name]})
                               for name in settings.controllers},
        'reference': {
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
            'candidates': grid.size, 'chosen': kinds},
        'controllers': overall,
        'by_family': by_family,
        'counterexamples': counterexamples(runs),
        'timing': {r['family']: {k: round(v, 2) for k, v in r['timing'].items()} for r in runs},
        'wall_time': round(time.perf_counter() - started, 1),
        'encounters': [rec for run in runs for rec in _encounter_records(run)],
    }
    doc['_runs'] = runs
    doc['_law'] = law
    return doc


def _json_ready(doc: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in doc.items() if not k.startswith('_')}


def write_json(doc: Mapping[str, Any], path: Path) -> Path:
    """Write the campaign document (without its in-memory arrays)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_json_ready(doc), indent=1, allow_nan=False) + '\n',
                    encoding='utf-8')
    return path


# Counterexample files ------------------------------------------------------------------------

def _counterexample_name(cx: Mapping[str, Any]) -> str:
    return f'cx_{cx["controller"]}_{cx["family"].replace("-", "")}_s{cx["seed"]}'


def export_counterexamples(doc: Mapping[str, Any], folder: Path,
                           chosen: Sequence[Mapping[str, Any]] | None = None) -> list[Path]:
    """Write counterexamples as scenario YAMLs that ``simulate`` and ``demo`` replay.

    Each file holds the encounter, the gains and the controller tuning that failed, so the
    pure-core sim and the ROS loop run exactly that controller.

    Args:
        doc: The campaign document (with its settings and gains).
        folder: Output folder.
        chosen: Counterexamples to write (default: all of ``doc['counterexamples']``).

    Returns:
        The files written; each counterexample record gets its ``file``.
    """
    import yaml

    settings = _settings_from_doc(doc)
    law = doc.get('_law') or load_law_parts(settings.params_file)
    configs = controller_configs(law.controller)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for cx in (doc['counterexamples'] if chosen is None else chosen):
        mapping = encounter_mapping_for(cx['family'], cx['seed'], settings, law,
                                        configs[cx['controller']])
        mapping['name'] = _counterexample_name(cx)
        mapping['description'] = (
            f'Counterexample ({CONTROLLER_TITLES[cx["controller"]]}): {cx["family"]} '
            f'obstacle at {cx["speed"]:.2f} m/s from {cx["angle_deg"] + 0.0:.0f} deg, aimed '
            f'{cx["miss"]:+.2f} m off, conflict at {cx["t_conflict"]:.1f} s. The theorem\'s '
            f'assumptions hold (starts outside A, obstacle within V_o,max / psi_dot_o,max / '
            f'a_o,max, robot speed in [V_r,min, V_r,max]), yet the robot enters T at '
            f't = {cx["t_enter"]:.2f} s (rho_min {cx["rho_min"]:.3f} m). Class: '
            f'{CLASS_TEXT[cx["class"]]}. Found by campaign seed {doc["seed"]} '
            f'(encounter seed {cx["seed"]}).')
        path = folder / f'{mapping["name"]}.yaml'
        path.write_text(yaml.safe_dump(mapping, sort_keys=False, width=99), encoding='utf-8')
        paths.append(path)
    return paths


def _settings_from_doc(doc: Mapping[str, Any]) -> CampaignSettings:
    raw = dict(doc['settings'])
    raw['families'] = tuple(raw['families'])
    raw['controllers'] = tuple(raw['controllers'])
    raw['t_conflict'] = tuple(raw['t_conflict'])
    return CampaignSettings(**raw)


_QUOTAS = ((('law', 'node'), 2), (('law', 'paper'), 2), (('actuator limits', 'node'), 1),
           (('actuator limits', 'paper'), 1), (('unavoidable', 'node'), 1),
           (('avoidable', 'node'), 2), (('avoidable', 'paper'), 2))


def representative(cxs: Sequence[Mapping[str, Any]], v_r_max: float = math.inf
                   ) -> list[dict[str, Any]]:
    """A handful of counterexamples: per (class, controller) a quota, the worst first.

    At most one per family within a group and one per encounter overall. A pursuer faster
    than ``v_r_max`` [m/s] is avoidable only because the run ends (the robot flees), so it
    represents only the unavoidable class.
    """
    picked: list[dict[str, Any]] = []
    seeds: set[int] = set()
    for (klass, ctl), quota in _QUOTAS:
        group = sorted((c for c in cxs if c['class'] == klass and c['controller'] == ctl
                        and (klass == 'unavoidable' or c['family'] != 'pursuit'
                             or c['speed'] <= v_r_max)),
                       key=lambda c: (c['rho_min'] if c['rho_min'] is not None else 0.0))
        families: set[str] = set()
        for cx in group:
            if len(families) >= quota:
                break
            if cx['family'] in families or cx['seed'] in seeds:
                continue
            families.add(cx['family'])
            seeds.add(cx['seed'])
            picked.append(dict(cx))
    return picked


# Plots ---------------------------------------------------------------------------------------

_COLOURS = {'none': '#7f7f7f', 'paper': '#d62728', 'node': '#1f77b4', 'reference': '#2ca02c'}


def _family_panels(plt: Any, n: int) -> tuple[Any, Any]:
    """A figure with one panel per family, three to a row, sharing the y axis."""
    cols = min(3, n)
    rows = math.ceil(n / cols)
    return plt.subplots(rows, cols, figsize=(4.2 * cols, 3.3 * rows), squeeze=False,
                        sharey=True)


def _finish_panels(fig: Any, axes: Any, n: int, ylabel: str) -> None:
    """Hide the unused panels, label the rows, put the legend in the first panel."""
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel(ylabel)
    axes.flat[0].legend(fontsize=7, loc='upper left')
    fig.tight_layout()


def _binned_rate(x: np.ndarray, hit: np.ndarray, edges: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    import numpy as np

    idx = np.clip(np.digitize(x, edges) - 1, 0, len(edges) - 2)
    counts = np.bincount(idx, minlength=len(edges) - 1)
    hits = np.bincount(idx, weights=hit.astype(float), minlength=len(edges) - 1)
    with np.errstate(invalid='ignore', divide='ignore'):
        rate = np.where(counts > 0, hits / np.maximum(counts, 1), np.nan)
    return 0.5 * (edges[:-1] + edges[1:]), rate


def plot_campaign(doc: Mapping[str, Any], folder: Path, prefix: str = '') -> dict[str, Path]:
    """Write the campaign's figures (PNG); returns name -> path.

    ``headline``: collision rate against obstacle speed, all families pooled;
    ``collision_vs_speed`` and ``anti_target_vs_speed``: per family;
    ``collision_vs_angle``: per family with a swept angle; ``rho_min``: distributions.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    folder.mkdir(parents=True, exist_ok=True)
    runs = doc['_runs']
    params = doc['gains']['params']
    names = [c for c in CONTROLLERS if c in runs[0]['results']]
    settings = doc['settings']
    edges_v = np.linspace(settings['speed_min'], max(params['v_o_max'], settings['speed_min']
                                                     + 1e-6), _SPEED_BINS + 1)
    out: dict[str, Path] = {}

    def save(fig: Any, name: str) -> None:
        path = folder / f'{prefix}{name}.png'
        fig.savefig(path, dpi=110)
        plt.close(fig)
        out[name] = path

    def speed_axes(ax: Any) -> None:
        ax.axvline(params['v_r_max'], color='k', lw=0.8, ls=':')
        ax.set_xlabel('obstacle speed [m/s]')
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)

    # Headline: all families pooled.
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.0), sharey=True)
    for ax, key, title in ((axes[0], 'collided', 'collision (rho <= r)'),
                           (axes[1], 'entered_anti_target', 'entered T')):
        for name in names:
            x = np.concatenate([r['swept']['speed'] for r in runs])
            hit = np.concatenate([r['results'][name][key] for r in runs])
            centres, rate = _binned_rate(x, hit, edges_v)
            ax.plot(centres, rate, 'o-', color=_COLOURS[name], label=CONTROLLER_TITLES[name])
        speed_axes(ax)
        ax.set_title(f'{title}, all families ({sum(len(r["seeds"]) for r in runs)} encounters)',
                     fontsize=10)
    axes[0].set_ylabel('rate')
    axes[1].legend(fontsize=8, loc='upper right')
    for ax in axes:
        ax.text(params['v_r_max'], 0.97, ' V_r,max', fontsize=8, va='top')
    fig.tight_layout()
    save(fig, 'headline')

    for key, name_png, label in (('collided', 'collision_vs_speed', 'collision rate'),
                                 ('entered_anti_target', 'anti_target_vs_speed',
                                  'rate of entering T')):
        fig, axes = _family_panels(plt, len(runs))
        for ax, run in zip(axes.flat, runs):
            for name in names:
                centres, rate = _binned_rate(run['swept']['speed'],
                                             run['results'][name][key], edges_v)
                ax.plot(centres, rate, 'o-', ms=3, color=_COLOURS[name],
                        label=CONTROLLER_TITLES[name])
            speed_axes(ax)
            ax.set_title(f'{run["family"]} (n = {len(run["seeds"])})', fontsize=10)
        _finish_panels(fig, axes, len(runs), label)
        save(fig, name_png)

    angled = [r for r in runs if ANGLE_RANGES[r['family']][0] != ANGLE_RANGES[r['family']][1]]
    if angled:
        edges_a = np.linspace(0.0, 180.0, _ANGLE_BINS + 1)
        fig, axes = plt.subplots(1, len(angled), figsize=(4.2 * len(angled), 3.3),
                                 squeeze=False, sharey=True)
        for ax, run in zip(axes.flat, angled):
            angle = np.abs(np.degrees(run['swept']['angle']))
            for name in names:
                centres, rate = _binned_rate(angle, run['results'][name]['collided'], edges_a)
                ax.plot(centres, rate, 'o-', ms=3, color=_COLOURS[name],
                        label=CONTROLLER_TITLES[name])
            ax.set_xlabel('approach angle |theta| [deg] (180: head-on, 0: from behind)')
            ax.set_title(f'{run["family"]} (n = {len(run["seeds"])})', fontsize=10)
            ax.set_ylim(-0.03, 1.03)
            ax.grid(alpha=0.3)
        axes[0, 0].set_ylabel('collision rate')
        axes[0, 0].legend(fontsize=7, loc='upper left')
        fig.tight_layout()
        save(fig, 'collision_vs_angle')

    fig, axes = _family_panels(plt, len(runs))
    for ax, run in zip(axes.flat, runs):
        for name in names:
            rho = np.sort(np.maximum(run['results'][name]['rho_min'], 1e-4))
            ax.step(rho, np.arange(1, len(rho) + 1) / len(rho), where='post',
                    color=_COLOURS[name], label=CONTROLLER_TITLES[name])
        ax.axvline(params['r'], color='k', lw=0.8, ls=':')
        ax.set_xscale('log')
        ax.set_xlim(1e-3, 20.0)
        ax.set_xlabel('rho_min [m] (dotted: r)')
        ax.set_title(f'{run["family"]}', fontsize=10)
        ax.grid(alpha=0.3)
    _finish_panels(fig, axes, len(runs), 'fraction of encounters <= x')
    save(fig, 'rho_min')
    return out


# Variants: what the gains and the controller layer change ----------------------------------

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


def run_variants(doc: Mapping[str, Any], n: int,
                 log: Callable[[str], None] = lambda _: None) -> dict[str, Any]:
    """Run :data:`VARIANTS` on the first ``n`` encounters of each family of a campaign.

    Rates are pooled over families, over all those encounters, over those where the theorem's
    assumptions hold for the default gains, and over those the reference avoids.
    """
    import numpy as np

    from .core.batch import run_spec

    settings = dataclasses.replace(_settings_from_doc(doc), n=n)
    law = doc.get('_law') or load_law_parts(settings.params_file)
    pooled: dict[str, list[dict[str, np.ndarray]]] = {name: [] for name in VARIANTS}
    applies, avoidable = [], []
    for run in doc['_runs']:
        family = run['family']
        spec = _spec(family, run['seeds'][:n], settings, law)
        applies.append(run['results']['node']['theorem_applies'][:n])
        ref = run['results'].get('reference')
        avoidable.append(~ref['entered_anti_target'][:n] if ref is not None
                         else np.ones(len(spec.seeds), dtype=bool))
        for name, (ctl_changes, law_changes) in VARIANTS.items():
            start = time.perf_counter()
            controller = law.controller.replace(**ctl_changes)
            variant = dataclasses.replace(spec, params=law.params.replace(**law_changes),
                                          controller=controller)
            summary, _ = run_spec(variant, controller=controller,
                                  rejoin_tolerance=settings.rejoin_tolerance)
            pooled[name].append(summary)
            log(f'  variant {name:36s} {family:10s} {time.perf_counter() - start:5.1f} s')
    mask_applies = np.concatenate(applies)
    mask_avoidable = np.concatenate(avoidable)
    rows = {}
    for name, parts in pooled.items():
        merged = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        ctl_changes, law_changes = VARIANTS[name]
        rows[name] = {'controller_changes': ctl_changes, 'param_changes': law_changes,
                      'all': aggregate(merged),
                      'theorem_applies': aggregate(merged, mask_applies),
                      'avoidable': aggregate(merged, mask_avoidable),
                      'by_family': {run['family']: aggregate(part)
                                    for run, part in zip(doc['_runs'], parts)}}
    return {'n_per_family': n, 'rows': rows}


# Command line: campaign ----------------------------------------------------------------------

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
    return CampaignSettings(
        seed=args.seed, n=n, families=families, duration=args.duration,
        control_rate=args.control_rate,
        perception=dict(NOISY_CAMERA) if args.camera == 'noisy' else {},
        params_file=args.params_file, controllers=controllers,
        ideal_check=not args.no_ideal_check)


def _print_table(doc: Mapping[str, Any]) -> None:
    print(f'{"controller":28s} {"n":>6s} {"collide":>8s} {"enter T":>8s} {"rho p1":>7s} '
          f'{"p5":>6s} {"p50":>6s}   theorem applies: n, enter T')
    for name, agg in doc['controllers'].items():
        rho = agg['rho_min']
        applies = agg.get('theorem_applies_anti_target_rate')
        print(f'{CONTROLLER_TITLES[name]:28s} {agg["n"]:6d} {agg["collision_rate"]:8.1%} '
              f'{agg["anti_target_rate"]:8.1%} {rho["p1"]:7.3f} {rho["p5"]:6.3f} '
              f'{rho["p50"]:6.3f}   {agg["theorem_applies_n"]:6d}, '
              + (f'{applies:.1%}' if applies is not None else 'n/a'))


def run_campaign(args: argparse.Namespace) -> int:
    """Run ``campaign``; returns the exit status (0; 2 on bad input via LoomAvoidError)."""
    controllers = tuple(c.strip() for c in args.controllers.split(',') if c.strip())
    settings = _settings(args, _families(args.family), args.n, controllers)
    doc = run_campaign_data(settings, log=lambda text: print(text, file=sys.stderr))
    folder = args.counterexamples or args.json.parent / 'counterexamples'
    cxs = doc['counterexamples']
    if cxs:
        for cx, path in zip(cxs, export_counterexamples(doc, folder)):
            cx['file'] = str(path)
    write_json(doc, args.json)
    if args.png:
        plot_campaign(doc, args.png)
    _print_table(doc)
    print(f'{len(cxs)} counterexample(s) (theorem applies, T entered)'
          + (f' written to {folder}' if cxs else '') + f'; results in {args.json}')
    return 0


# Command line: report ------------------------------------------------------------------------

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
    _common_arguments(parser)


def _rebuild_runs(doc: dict[str, Any]) -> None:
    """Per-family arrays from a saved document's encounter records (for --from-json)."""
    import numpy as np

    runs = []
    for family in doc['families']:
        recs = [e for e in doc['encounters'] if e['family'] == family]
        if not recs:
            continue
        swept = {'speed': np.array([e['speed'] for e in recs]),
                 'angle': np.radians([e['angle_deg'] for e in recs]),
                 'miss': np.array([e['miss'] for e in recs]),
                 't_conflict': np.array([e['t_conflict'] for e in recs])}
        results = {}
        for name in recs[0]['results']:
            results[name] = {}
            for short, key in _RESULT_KEYS.items():
                if short not in recs[0]['results'][name]:
                    continue
                values = [e['results'][name][short] for e in recs]
                if isinstance(values[0], bool):
                    results[name][key] = np.array(values, dtype=bool)
                else:
                    results[name][key] = np.array([np.nan if v is None else v
                                                   for v in values], dtype=float)
        runs.append({'family': family, 'seeds': [e['seed'] for e in recs], 'swept': swept,
                     'results': results})
    doc['_runs'] = runs


def run_report(args: argparse.Namespace) -> int:
    """Run ``report``: campaign over every family, figures, counterexamples, ``safety.md``."""
    import yaml  # noqa: F401 - fail early if missing

    def log(text: str) -> None:
        print(text, file=sys.stderr)

    if args.from_json:
        doc = json.loads(args.from_json.read_text(encoding='utf-8'))
        _rebuild_runs(doc)
        noisy = doc.pop('noisy_camera', None)
        if noisy is not None:
            _rebuild_runs(noisy)
        variants = doc.pop('variants', None)
    else:
        settings = _settings(args, FAMILIES, args.n)
        log(f'campaign: {len(FAMILIES)} families x {args.n} encounters, seed {args.seed}')
        doc = run_campaign_data(settings, log)
        noisy = None
        if args.noisy_n > 0:
            noisy_settings = dataclasses.replace(
                settings, n=min(args.noisy_n, args.n), perception=dict(NOISY_CAMERA),
                controllers=('paper', 'node'), ideal_check=False)
            log(f'noisy camera: {len(FAMILIES)} families x {noisy_settings.n} encounters')
            noisy = run_campaign_data(noisy_settings, log)
        variants = None
        if args.variants_n > 0:
            log(f'variants: {len(VARIANTS)} x {len(FAMILIES)} families x '
                f'{min(args.variants_n, args.n)} encounters')
            variants = run_variants(doc, min(args.variants_n, args.n), log)
    figures = plot_campaign(doc, args.figures)
    chosen = representative(doc['counterexamples'], doc['gains']['params']['v_r_max'])
    if args.counterexamples.exists():
        for old in args.counterexamples.glob('cx_*.yaml'):
            old.unlink()
    files = export_counterexamples(doc, args.counterexamples, chosen) if chosen else []
    for cx, path in zip(chosen, files):
        cx['file'] = str(path)
    if args.json and not args.from_json:
        saved = dict(_json_ready(doc))
        if noisy is not None:
            saved['noisy_camera'] = _json_ready(noisy)
        if variants is not None:
            saved['variants'] = variants
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(saved, indent=1, allow_nan=False) + '\n',
                             encoding='utf-8')
    summary = {k: v for k, v in _json_ready(doc).items()
               if k not in ('encounters', 'counterexamples')}
    summary['counterexample_count'] = len(doc['counterexamples'])
    summary['exported_counterexamples'] = chosen
    if noisy is not None:
        summary['noisy_camera'] = {k: v for k, v in _json_ready(noisy).items()
                                   if k in ('controllers', 'by_family', 'n_per_family')}
    if variants is not None:
        summary['variants'] = variants
    (args.figures / 'safety_summary.json').write_text(
        json.dumps(summary, indent=1, allow_nan=False) + '\n', encoding='utf-8')
    _write_counterexample_csv(doc['counterexamples'], args.figures / 'counterexamples.csv')
    text = render_report(doc, noisy, variants, figures, chosen, args)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text, encoding='utf-8')
    print(f'wrote {args.out}, {len(figures)} figures in {args.figures}, '
          f'{len(files)} counterexample YAMLs in {args.counterexamples}')
    return 0


def _write_counterexample_csv(cxs: Sequence[Mapping[str, Any]], path: Path) -> None:
    import csv

    keys = ('controller', 'family', 'seed', 'class', 'speed', 'angle_deg', 'miss',
            't_conflict', 'rho_min', 'tau_min', 't_enter', 'collided', 'max_abs_u_ca')
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open('w', newline='', encoding='utf-8') as fh:
        writer = csv.writer(fh)
        writer.writerow(keys)
        for cx in cxs:
            writer.writerow(['' if cx.get(k) is None else
                             f'{cx[k]:.4g}' if isinstance(cx.get(k), float) else cx[k]
                             for k in keys])


# The report text ----------------------------------------------------------------------------

def _pct(x: float | None, digits: int = 1) -> str:
    return 'n/a' if x is None else f'{100.0 * x:.{digits}f} %'


def _f(x: float | None, fmt: str = '.3f') -> str:
    return 'n/a' if x is None else format(x, fmt)


def _table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ['| ' + ' | '.join(headers) + ' |',
             '|' + '|'.join('---' if i == 0 else '---:' for i in range(len(headers))) + '|']
    lines += ['| ' + ' | '.join(row) + ' |' for row in rows]
    return '\n'.join(lines)


def _rel(path: Path, start: Path) -> str:
    import os

    return os.path.relpath(path, start.parent).replace(os.sep, '/')


def _rate_ci(agg: Mapping[str, Any], key: str = 'anti_target') -> str:
    """'12.3 % [11.0, 13.6]' from an aggregate's rate and its Wilson interval."""
    prefix = '' if key == 'anti_target' else key + '_'
    rate = agg.get(f'{prefix}anti_target_rate')
    ci = agg.get(f'{prefix}anti_target_ci95')
    if rate is None:
        return 'n/a'
    if not ci or ci[0] is None:
        return _pct(rate)
    return f'{_pct(rate)} [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]'


def _noisy_comparison(doc: Mapping[str, Any], noisy: Mapping[str, Any]) -> list[list[str]]:
    """Rows (controller, family) comparing ideal and noisy cameras on the same encounters."""
    import numpy as np

    rows = []
    n = noisy['n_per_family']
    ideal_runs = {r['family']: r for r in doc['_runs']}
    for name in ('paper', 'node'):
        for run in noisy['_runs']:
            ideal = ideal_runs[run['family']]['results'][name]
            hit_i = np.asarray(ideal['entered_anti_target'][:n], dtype=bool)
            hit_n = np.asarray(run['results'][name]['entered_anti_target'], dtype=bool)
            rows.append([CONTROLLER_TITLES[name], run['family'], str(len(hit_n)),
                         _pct(float(np.mean(hit_i))), _pct(float(np.mean(hit_n))),
                         str(int(np.count_nonzero(hit_n & ~hit_i))),
                         str(int(np.count_nonzero(hit_i & ~hit_n)))])
    return rows


def render_report(doc: Mapping[str, Any], noisy: Mapping[str, Any] | None,
                  variants: Mapping[str, Any] | None, figures: Mapping[str, Path],
                  chosen: Sequence[Mapping[str, Any]], args: argparse.Namespace) -> str:
    """The Markdown of ``docs/safety.md``, written for someone choosing gains for a robot."""
    import collections

    fig = {k: _rel(v, args.out) for k, v in figures.items()}
    g = doc['gains']
    p = g['params']
    ctl = doc['controllers']
    fam = doc['by_family']
    n_fam, families = doc['n_per_family'], doc['families']
    total = n_fam * len(families)
    node_cfg = doc['controller_configs']['node']['config']
    cxs = doc['counterexamples']
    by_class = collections.Counter((c['controller'], c['class']) for c in cxs)
    by_fam = collections.Counter((c['controller'], c['family']) for c in cxs)
    ref = ctl.get('reference', {})
    applies_n = ctl['node']['theorem_applies_n']
    cmd = (f'python -m loom_avoid_ros report --n {n_fam} --seed {doc["seed"]}'
           + (f' --params {doc["settings"]["params_file"]}' if doc['settings']['params_file']
              else '')
           + (f' --noisy-n {noisy["n_per_family"]}' if noisy else ' --noisy-n 0')
           + (f' --variants-n {variants["n_per_family"]}' if variants else ' --variants-n 0'))
    out: list[str] = []
    w = out.append

    def ref_applies(family: str | None = None) -> Mapping[str, Any]:
        source = ctl if family is None else fam[family]
        return source.get('reference', {})

    w('# Safety campaign: where the avoidance guarantee holds\n')
    w(f'*Generated by `{cmd}` on {doc["created"][:10]} ({doc["wall_time"]:.0f} s on the '
      'project machine). Do not edit by hand: change the code in `loom_avoid_ros/campaign.py` '
      'and re-run the command. Every number below is measured, on the same encounters for '
      'every controller.*\n')

    # In short ------------------------------------------------------------------------------
    w('## In short\n')
    w("The paper's theorem says: if the robot starts outside the avoidance set A and the "
      'obstacle respects the assumed bounds (speed <= V_o,max, turn rate <= psi_dot_o,max, '
      "acceleration <= a_o,max) while the robot's speed stays in [V_r,min, V_r,max], the law "
      'keeps the robot out of the anti-target set T = {rho <= r} U {TTC <= tau_safe}. '
      f'We sampled {total} encounters ({n_fam} per family, {len(families)} families) with the '
      f"gains of the paper's experiment on a Jackal-like robot; in {applies_n} of them "
      f'({_pct(applies_n / total)}) the assumptions hold.\n')
    node_a = ctl['node']
    paper_a = ctl['paper']
    none_a = ctl['none']
    w(f'* **Where the theorem applies, the robot still enters T** in '
      f'{_rate_ci(none_a, "theorem_applies")} of the encounters without avoidance, '
      f'{_rate_ci(paper_a, "theorem_applies")} with the law as printed, and '
      f'{_rate_ci(node_a, "theorem_applies")} with the controller the nodes run '
      '(95 % Wilson intervals in brackets).')
    if ref:
        unavoid = applies_n - ref.get('avoidable_theorem_applies_n', 0)
        w(f'* **Many of those are unavoidable for any controller on this robot.** The '
          f"full-information reference (an oracle that knows the obstacle's future and "
          f'searches {doc["reference"]["candidates"]} escape manoeuvres under the robot\'s '
          f'limits) cannot keep {unavoid} of the {applies_n} ({_pct(unavoid / applies_n)}) out '
          f"of T. They are the theorem's assumptions failing to imply its conclusion, not "
          f'the law failing: {_unavoidable_story(cxs, fam)}')
        a_node = node_a.get('avoidable_theorem_applies_anti_target_rate')
        a_paper = paper_a.get('avoidable_theorem_applies_anti_target_rate')
        w(f'* **Where avoidance was possible and the theorem applies** '
          f'({ref.get("avoidable_theorem_applies_n", 0)} encounters), the node\'s controller '
          f'still enters T in {_pct(a_node, 2)} and the law as printed in {_pct(a_paper, 2)}.')
    n_node = sum(1 for c in cxs if c['controller'] == 'node')
    w(f"* **{n_node} counterexamples for the node's controller and {len(cxs) - n_node} for the "
      'law as printed** (theorem applies, T entered): '
      + ', '.join(f'{by_class[(c, k)]} {k} ({c})' for c in ('node', 'paper')
                  for k in CLASS_TEXT if by_class[(c, k)]) + '. Classes are explained under '
      '[Counterexamples](#counterexamples); a handful are replayable scenario files in '
      f'`{args.counterexamples}/`.')
    safe_u = paper_a['max_abs_u_ca_outside_T']
    w(f"* The law's turn-rate demand is far above what a Jackal can do: in the encounters it "
      f'keeps out of T, the peak |u_ca| of the law as printed has median '
      f'{_f(safe_u["p50"], ".1f")} rad/s and p99 {_f(safe_u["p99"], ".0f")} rad/s, against a '
      f'{node_cfg["turn_rate_limit"]:g} rad/s limit (near a collision it grows without bound, '
      f"as the loom does); the paper's own bound (eq. u_bound, as printed) is "
      f'{_f(g["u_bound_as_printed"], ".0f")} rad/s.\n')
    if 'headline' in fig:
        w(f'![Collision and T-entry rates against obstacle speed]({fig["headline"]})\n')
        w('*Headline: rate of collision (rho <= r, left) and of entering T (right) against the '
          f"obstacle's speed, all {total} encounters pooled. Dotted: the robot's top speed "
          f'V_r,max = {p["v_r_max"]:g} m/s.*\n')

    # What was run -----------------------------------------------------------------------
    w('## What was run\n')
    w('**Robot.** A unicycle with the Clearpath J100 limits of `RobotLimits` (|v| <= 2 m/s, '
      '|omega| <= 4 rad/s, 2 m/s^2, 4 rad/s^2) under a zero-order hold at '
      f'{doc["settings"]["control_rate"]:g} Hz, following a straight mission at '
      f'{doc["settings"]["mission_speed"]:g} m/s with the paper\'s tracking law. These limits '
      "and the controller's 4 rad/s saturation are part of the real system but not of the "
      'theorem, which assumes u = u_tr + u_ca is applied exactly; the '
      '"ideal actuators" re-check below separates the two.\n')
    w(f'**Gains** ({g["source"]}): ' + ', '.join(f'{k} = {v:g}' for k, v in p.items())
      + ". The theorem's sufficient conditions: "
      + '; '.join(c.split(': ', 1)[1] if ': ' in c else c for c in g['conditions']) + '.\n')
    w('**Controllers**, all on the same encounters:\n')
    w('* *no avoidance*: the tracking controller alone;')
    w("* *the paper's law as printed*: eq. ca_control always on, alpha_0 = sign(psi - lambda) "
      "every step, no hysteresis, the tracking law's speed; only the robot's "
      f'{node_cfg["turn_rate_limit"]:g} rad/s saturation is added;')
    w(f'* *the controller the nodes run*: engagement {node_cfg["engagement"]} (on at TTC <= '
      f'{node_cfg["engage_ttc"]:g} s, off at TTC > {node_cfg["release_ttc"]:g} s held '
      f'{node_cfg["release_hold"]:g} s), side rule {node_cfg["side_rule"]} (fade '
      f'{node_cfg["side_fade"]:g} rad), speed policy {node_cfg["speed_policy"]}, saturation '
      f'{node_cfg["turn_rate_limit"]:g} rad/s;')
    if ref:
        chosen_kinds = doc['reference'].get('chosen', {})
        w('* *the full-information reference* (`core/reference.py`): an oracle that uses the '
          "true range and the obstacle's position and velocity, and -- because every "
          'candidate is simulated against the true obstacle model -- its future. Where '
          'tracking alone enters T it searches '
          f'{doc["reference"]["candidates"] - 1} escape manoeuvres flown through the same '
          'robot limits: *turn-and-run* (track the mission until t_s in '
          f'{doc["reference"]["grid"]["start_times"]} s, then turn as fast as the limits allow '
          f'to one of {doc["reference"]["grid"]["headings"]} world headings and hold it at '
          'V_r,min or V_r,max) and *dodge* (within a trigger range in '
          f'{doc["reference"]["grid"]["dodge_triggers"]} m, run at V_r,max perpendicular to the '
          "obstacle's velocity -- left, right or away from its course -- else track or flee); "
          'it keeps the best by (no collision, outside T, margin). Chosen: '
          + ', '.join(f'{v} {k}' for k, v in chosen_kinds.items())
          + '. It is never worse than no avoidance (a test checks it). An encounter it keeps '
          'outside T is avoidable; one it cannot is unavoidable *within that class* -- an '
          'estimate from below of what a robot with these limits could do.\n')
    st = doc['settings']
    w(f"**Encounters.** Each family samples, from each encounter's own seed: obstacle speed "
      f'uniform in [{st["speed_min"]:g}, V_o,max = {p["v_o_max"]:g}] m/s (overtaking: from '
      f'{st["mission_speed"] + _OVERTAKE_MARGIN:g} m/s), the side it comes from, the approach '
      'angle (head-on 180 deg, overtaking 0 deg, crossing 15-165 deg, zig-zag 90-180 deg, '
      'pursuit and random 0-180 deg), an aim offset in '
      f'[-{st["miss_max"]:g}, {st["miss_max"]:g}] m and a conflict time in '
      f'[{st["t_conflict"][0]:g}, {st["t_conflict"][1]:g}] s (later where needed to start '
      f'{st["start_range_min"]:g} m away); {st["duration"]:g} s per encounter. Zig-zag, '
      f'pursuit and random obstacles turn at up to psi_dot_o,max = {p["psi_dot_o_max"]:g} '
      "rad/s. The campaign seed fixes everything; the JSON gives each encounter's seed.\n")
    w('**"The theorem applies"** to an encounter when its true initial state is outside A '
      '(`regions.in_avoidance_set`), the simulated obstacle stays within V_o,max, '
      "psi_dot_o,max and a_o,max at every step, and the robot's speed stays in "
      f'[V_r,min, V_r,max]. With a_o,max = {p["a_o_max"]:g} m/s^2 (the largest value eq. '
      'kgain admits with k = 1 is 0.0027) any accelerating obstacle breaks the assumptions: '
      'the random family (which accelerates at 0.5 m/s^2) never qualifies; the constant-speed '
      'families (head-on, crossing, overtaking, zig-zag, pursuit) do whenever they start '
      'outside A.\n')

    # Results -----------------------------------------------------------------------------
    w('## Results\n')
    w('### All encounters\n')
    rows = []
    for family in families:
        for name, agg in fam[family].items():
            is_ref = name == 'reference'
            rows.append([
                family, CONTROLLER_TITLES[name], str(agg['n']),
                str(agg['theorem_applies_n']), _pct(agg['collision_rate']),
                _rate_ci(agg), _f(agg['rho_min']['p1']), _f(agg['rho_min']['p5']),
                _f(agg['rho_min']['p50'], '.2f'),
                '-' if is_ref else _f(agg['max_abs_u_ca']['p50'], '.1f'),
                '-' if is_ref else _pct(agg['saturated_time_fraction_mean']),
                '-' if is_ref else _f(agg['max_tracking_error_p50'], '.2f'),
                '-' if is_ref else _pct(agg['rejoined_fraction'], 0) + (
                    f' ({agg["rejoin_time_p50"]:.1f} s)' if agg['rejoin_time_p50'] is not None
                    else '')])
    w(_table(['family', 'controller', 'n', 'theorem applies', 'collision', 'enters T [95 % CI]',
              'rho_min p1 [m]', 'p5', 'p50', 'peak abs(u_ca) p50 [rad/s]',
              'time saturated', 'max tracking error p50 [m]', 'rejoined (median time)'],
             rows) + '\n')
    w('*Time saturated: mean fraction of the run with |u_tr + u_ca| above the turn-rate '
      'limit. Max tracking error: distance to the virtual target. Rejoined: the tracking error '
      f'is back within {st["rejoin_tolerance"]:g} m for good by the end of the run (median '
      'time after the closest approach); the robot has only V_r,max - mission speed = '
      f'{p["v_r_max"] - st["mission_speed"]:.1f} m/s to catch up with.*\n')
    w("### Where the theorem's assumptions hold\n")
    rows = []
    for family in families:
        r = ref_applies(family)
        for name in ('none', 'paper', 'node'):
            agg = fam[family][name]
            if not agg.get('theorem_applies_n'):
                continue
            rows.append([family, CONTROLLER_TITLES[name], str(agg['theorem_applies_n']),
                         _pct(agg.get('theorem_applies_collision_rate')),
                         _rate_ci(agg, 'theorem_applies'),
                         str(r.get('avoidable_theorem_applies_n', 'n/a')),
                         _pct(agg.get('avoidable_theorem_applies_anti_target_rate'), 2)])
        if fam[family]['node'].get('theorem_applies_n') and r:
            rows.append([family, CONTROLLER_TITLES['reference'],
                         str(r['theorem_applies_n']),
                         _pct(r.get('theorem_applies_collision_rate')),
                         _rate_ci(r, 'theorem_applies'), str(r.get('avoidable_theorem_applies_n')),
                         _pct(0.0, 2)])
    w(_table(['family', 'controller', 'n (theorem applies)', 'collision', 'enters T [95 % CI]',
              'of which avoidable', 'enters T where avoidable'], rows) + '\n')
    w('### Figures\n')
    for key, caption in (
            ('collision_vs_speed', 'Collision rate against obstacle speed, per family.'),
            ('anti_target_vs_speed', 'Rate of entering T against obstacle speed, per family.'),
            ('collision_vs_angle', 'Collision rate against approach angle (families with a '
                                   'swept angle).'),
            ('rho_min', 'Distribution of rho_min (cumulative, log scale; dotted: r).')):
        if key in fig:
            w(f'![{caption}]({fig[key]})\n')
            w(f'*{caption}*\n')

    # Counterexamples ---------------------------------------------------------------------
    w('## Counterexamples\n')
    w("Every encounter where the theorem's assumptions hold and the robot still entered T is "
      'a counterexample to the claim as a statement about this robot. Each is classified:\n')
    for klass, text in CLASS_TEXT.items():
        if any(c['class'] == klass for c in cxs):
            w(f'* **{klass}** -- {text};')
    w('')
    rows = []
    for name in ('paper', 'node'):
        for family in families:
            if by_fam[(name, family)]:
                counts = collections.Counter(c['class'] for c in cxs
                                             if c['controller'] == name
                                             and c['family'] == family)
                rows.append([CONTROLLER_TITLES[name], family, str(by_fam[(name, family)])]
                            + [str(counts.get(k, 0)) for k in ('unavoidable', 'law',
                                                               'actuator limits')])
    if rows:
        w(_table(['controller', 'family', 'counterexamples', 'unavoidable', 'law',
                  'actuator limits'], rows) + '\n')
    w(f'All {len(cxs)} are listed, with their seeds, in [`counterexamples.csv`]'
      f'({_rel(args.figures / "counterexamples.csv", args.out)}); '
      '`python -m loom_avoid_ros campaign --family F --n N --seed S --json OUT` writes every '
      'one of a campaign as a scenario YAML. These representative ones are in the '
      'repository:\n')
    rows = []
    for cx in chosen:
        rows.append([f'`{Path(cx["file"]).name}`' if cx.get('file') else '-',
                     CONTROLLER_TITLES[cx['controller']], cx['family'], cx['class'],
                     f'{cx["speed"]:.2f}', f'{cx["angle_deg"] + 0.0:.0f}', f'{cx["miss"]:+.2f}',
                     f'{cx["rho_min"]:.3f}', f'{cx["t_enter"]:.2f}',
                     'collision' if cx['collided'] else 'TTC <= tau_safe'])
    if rows:
        w(_table(['file', 'controller', 'family', 'class', 'V_o [m/s]', 'angle [deg]',
                  'miss [m]', 'rho_min [m]', 't enter T [s]', 'how'], rows) + '\n')
        example = f'{args.counterexamples}/{Path(chosen[0]["file"]).name}' if chosen[0].get(
            'file') else '<file>'
        w('Replay one through the pure-core loop (the numbers above, digit for digit) or '
          'the three ROS 2 nodes over DDS (each file carries the gains and the controller '
          'tuning that failed; the ROS loop goes through messages and node boundaries, so its '
          'rho_min can differ slightly from the pure-core one -- compare outcomes):\n')
        w(f'```\npython -m loom_avoid_ros simulate --scenario {example}\n'
          f'python -m loom_avoid_ros demo --scenario {example} --out demo_out\n```\n')

    # Noisy camera ------------------------------------------------------------------------
    if noisy:
        w('## Through a noisy, delayed camera\n')
        nc = NOISY_CAMERA
        w(f'The first {noisy["n_per_family"]} encounters of each family again, through the '
          f'camera of `paper_scenario_1_noisy` (noise {nc["los_noise_std"]:g} rad on the LOS '
          f'angle, {nc["los_rate_noise_std"]:g} rad/s on its rate, {nc["loom_noise_std"]:g} '
          f'1/s on the expansion rate, {1000 * nc["delay"]:.0f} ms delay, '
          f'{100 * nc["dropout"]:.0f} % dropped frames). Each encounter draws its own noise '
          'from its seed, so the scalar replay of any of them sees the same noise.\n')
        w(_table(['controller', 'family', 'n', 'enters T (ideal camera)', 'enters T (noisy)',
                  'newly enters T', 'no longer enters T'], _noisy_comparison(doc, noisy))
          + '\n')

    # Variants ----------------------------------------------------------------------------
    if variants:
        w('## What the gains and the controller layer change\n')
        w(f"The node's controller with one change at a time, on the first "
          f'{variants["n_per_family"]} encounters of each family (all families pooled; '
          '"theorem applies" and "avoidable" are the default gains\' sets):\n')
        rows = []
        for name, row in variants['rows'].items():
            rows.append([name, _rate_ci(row['all']), _pct(row['all']['collision_rate']),
                         _pct(row['theorem_applies'].get('anti_target_rate')),
                         _pct(row['avoidable'].get('anti_target_rate'), 2),
                         _f(row['all']['rho_min']['p5']),
                         _f(row['all']['max_tracking_error_p50'], '.2f'),
                         _pct(row['all']['rejoined_fraction'], 0)])
        w(_table(['variant', 'enters T [95 % CI]', 'collision', 'enters T (theorem applies)',
                  'enters T (avoidable)', 'rho_min p5 [m]', 'max tracking error p50 [m]',
                  'rejoined'], rows) + '\n')

    # Advice ------------------------------------------------------------------------------
    w('## What this means when you choose gains for your robot\n')
    for line in _advice(doc, noisy, variants):
        w(f'* {line}')
    w('')
    w('## How this was measured, and its limits\n')
    w('* One vectorised closed loop (`core/batch.py`) runs every encounter through the same '
      '`controller_step`, `tracking_command`, `robot_step`, obstacle `step` and '
      '`PerceptionModel` code as the nodes and the scalar `simulate()`, so any encounter '
      'replays exactly (tests check batch = scalar, noise included). '
      '`bench/batch_vs_scalar.py` measures its speed.')
    w('* Ideal-actuator re-check: counterexamples are re-run at 500 Hz with the turn-rate '
      'saturation and every robot limit lifted (|omega| up to 10^6 rad/s); "law" means the '
      "law still enters T there, so the failure is not the Jackal's limits.")
    w('* The reference searches a finite class of manoeuvres, so "unavoidable" is an '
      'estimate; the reference never uses the camera and is not a controller a robot could '
      'run.')
    w("* Single obstacle, flat ground, straight mission, perfect odometry; the robot's "
      'speed is held in [V_r,min, V_r,max] (it never stops, as the theorem assumes).')
    w(f'* Machine-readable numbers: [`safety_summary.json`]'
      f'({_rel(args.figures / "safety_summary.json", args.out)}).\n')
    return '\n'.join(out)


def _unavoidable_story(cxs: Sequence[Mapping[str, Any]],
                       fam: Mapping[str, Mapping[str, Any]]) -> str:
    """One sentence on where the unavoidable counterexamples come from."""
    import collections

    counts = collections.Counter(c['family'] for c in cxs
                                 if c['class'] == 'unavoidable' and c['controller'] == 'node')
    if not counts:
        return 'none of the counterexamples is unavoidable.'
    top, k = counts.most_common(1)[0]
    speeds = sorted(c['speed'] for c in cxs if c['class'] == 'unavoidable'
                    and c['controller'] == 'node' and c['family'] == top)
    slowest = speeds[0] if speeds else float('nan')
    share = (f'all {k}' if k == sum(counts.values()) else
             f"{k} of the node controller's {sum(counts.values())}")
    return (f'{share} unavoidable ones are '
            f'{top} encounters (the slowest at {slowest:.2f} m/s) -- an obstacle faster than '
            'the robot that keeps turning toward it cannot be escaped by a robot limited to '
            'V_r,max, yet eq. kgain lets V_o,max exceed V_r,max.')


def _significant(a: Mapping[str, Any], b: Mapping[str, Any]) -> int:
    """-1 / +1 when a's T-entry rate is below / above b's with disjoint 95 % intervals."""
    ca, cb = a.get('anti_target_ci95'), b.get('anti_target_ci95')
    if not ca or not cb or None in ca or None in cb:
        return 0
    if ca[1] < cb[0]:
        return -1
    if ca[0] > cb[1]:
        return 1
    return 0


def _advice(doc: Mapping[str, Any], noisy: Mapping[str, Any] | None,
            variants: Mapping[str, Any] | None) -> list[str]:
    """Data-driven advice lines for the report (every number computed here)."""
    import collections

    import numpy as np

    p = doc['gains']['params']
    fam = doc['by_family']
    runs = {r['family']: r for r in doc['_runs']}
    cxs = doc['counterexamples']
    lines = []
    pursuit = runs.get('pursuit')
    if pursuit is not None and 'reference' in pursuit['results']:
        fast = pursuit['swept']['speed'] > p['v_r_max']

        def rate(name: str, sub: np.ndarray) -> str:
            hit = np.asarray(pursuit['results'][name]['entered_anti_target'], dtype=bool)
            return _pct(float(np.mean(hit[sub]))) if sub.any() else 'n/a'

        lines.append(
            '**Do not count on the guarantee against obstacles faster than your robot that '
            f'keep coming.** Against the {int(fast.sum())} pursuers faster than V_r,max = '
            f'{p["v_r_max"]:g} m/s, even the full-information reference enters T in '
            f'{rate("reference", fast)} (the node\'s controller: {rate("node", fast)}); '
            f'against the {int((~fast).sum())} slower ones, {rate("reference", ~fast)} '
            f'(node: {rate("node", ~fast)}). The sufficient conditions hold with V_o,max = '
            f'{p["v_o_max"]:g} m/s > V_r,max, but a robot that slow cannot stay out of T '
            'when a faster obstacle turns toward it at psi_dot_o,max: read the theorem as '
            'needing V_o,max <= V_r,max, or an obstacle that does not pursue. (A pursuer only '
            'slightly faster is "avoidable" here because the run is finite: fleeing delays '
            'the catch beyond the end of the run.)')
    node_cx = collections.Counter(c['class'] for c in cxs if c['controller'] == 'node')
    paper_cx = collections.Counter(c['class'] for c in cxs if c['controller'] == 'paper')
    node_fams = collections.Counter(c['family'] for c in cxs if c['controller'] == 'node'
                                    and c['class'] in ('law', 'actuator limits'))
    if node_cx:
        worst = ', '.join(f'{f} ({k})' for f, k in node_fams.most_common())
        lines.append(
            f"**Where the node's controller fails although escape was possible** "
            f'({node_cx["law"] + node_cx["actuator limits"]} encounters: {worst or "none"}), '
            f'{node_cx["law"]} still fail with ideal actuators -- the law and its controller '
            f'layer, not the Jackal, are the limit there -- and {node_cx["actuator limits"]} '
            'are rescued by ideal actuators (turn-rate saturation and acceleration limits). For '
            f'the law as printed the split is {paper_cx["law"]} / {paper_cx["actuator limits"]}.'
            ' Replay the files in `config/counterexamples/` to see how.')
    made_worse = {}
    for name in ('node', 'paper'):
        made_worse[name] = collections.Counter()
        for family, run in runs.items():
            hit = np.asarray(run['results'][name]['entered_anti_target'], dtype=bool)
            base = np.asarray(run['results']['none']['entered_anti_target'], dtype=bool)
            if np.any(hit & ~base):
                made_worse[name][family] = int(np.count_nonzero(hit & ~base))
    if made_worse['node'] or made_worse['paper']:
        lines.append(
            '**Avoidance can cause the conflict.** In '
            f'{sum(made_worse["node"].values())} encounters the node\'s controller enters T '
            'where no avoidance at all would not have ('
            + (', '.join(f'{f} {k}' for f, k in made_worse['node'].most_common()) or 'none')
            + f'); the law as printed in {sum(made_worse["paper"].values())} ('
            + (', '.join(f'{f} {k}' for f, k in made_worse['paper'].most_common()) or 'none')
            + '): the manoeuvre takes the robot into the path of an obstacle that would have '
            "missed it. The campaign JSON (`--json`) has every encounter's outcome under "
            'every controller, to find them.')
    node_agg, paper_agg = doc['controllers']['node'], doc['controllers']['paper']
    lines.append(
        '**Budget for saturation.** In the encounters it keeps out of T the law as printed '
        f'peaks at a median {_f(paper_agg["max_abs_u_ca_outside_T"]["p50"], ".1f")} rad/s '
        f'(p99 {_f(paper_agg["max_abs_u_ca_outside_T"]["p99"], ".0f")} rad/s) and the node\'s '
        f'controller at {_f(node_agg["max_abs_u_ca_outside_T"]["p50"], ".1f")} rad/s (p99 '
        f'{_f(node_agg["max_abs_u_ca_outside_T"]["p99"], ".0f")} rad/s); the Jackal turns at '
        '4 rad/s. The theorem assumes the full command is applied; on your robot it is '
        'clipped, so check how much of the engaged time is saturated (table) before trusting '
        'small margins.')
    better = [f for f in doc['families'] if _significant(fam[f]['node'], fam[f]['paper']) < 0]
    worse = [f for f in doc['families'] if _significant(fam[f]['node'], fam[f]['paper']) > 0]
    lines.append(
        '**Do not run the law as printed.** Always on, with the raw sign of psi - lambda and '
        "the tracking law's speed, it enters T in "
        f'{_pct(paper_agg["anti_target_rate"])} of all encounters against '
        f'{_pct(node_agg["anti_target_rate"])} for the node\'s controller (hysteresis '
        "engagement on the loom, held side, flee at V_r,max); the node's controller is"
        + (f' significantly better in all {len(better)} families' if len(better) == len(
            doc['families']) else f' significantly better in {len(better)} of '
            f'{len(doc["families"])} families' + (f' ({", ".join(better)})' if better else ''))
        + (f' and significantly worse in {", ".join(worse)}' if worse else '')
        + ' (disjoint 95 % intervals). It also leaves the mission alone when nothing '
        'approaches, which the always-on law does not (tracking error in the table).')
    if variants:
        rows = variants['rows']
        base = rows.get('node controller (default)')
        if base:
            sig = {name: _significant(row['all'], base['all']) for name, row in rows.items()
                   if row is not base}
            helps = [n for n, v in sig.items() if v < 0]
            hurts = [n for n, v in sig.items() if v > 0]
            flat = [n for n, v in sig.items() if v == 0]
            lines.append(
                '**Controller layer and gains.** Against the default '
                f'({_pct(base["all"]["anti_target_rate"])} entering T on these '
                f'{base["all"]["n"]} encounters), '
                + ('; '.join(f'"{n}" {_pct(rows[n]["all"]["anti_target_rate"])}'
                             for n in hurts) + ' do significantly worse' if hurts
                   else 'no variant does significantly worse')
                + ('; ' + '; '.join(f'"{n}" {_pct(rows[n]["all"]["anti_target_rate"])}'
                                    for n in helps) + ' do significantly better' if helps
                   else '; none does significantly better')
                + (f'; the others ({", ".join(flat)}) are within the noise of this sample'
                   if flat else '') + '.'
                + (" Keep the flee-at-V_r,max speed policy: slowing down as the paper's "
                   'tracking law does while pushed off the path costs safety.'
                   if "speed: the tracking law's" in hurts else '')
                + ' A smaller assumed V_o,max shrinks the set of obstacles the theorem '
                'covers; it does not make the robot safer against faster ones.')
    if noisy:
        node_noisy = noisy['controllers']['node']['anti_target_rate']
        lines.append(
            "**Test with your camera.** Through the noisy, delayed camera the node's "
            f'controller enters T in {_pct(node_noisy)} of the re-run encounters (table '
            'above, same encounters through the ideal camera alongside); measure your own '
            'noise, delay and dropout rate and re-run the campaign with them.')
    lines.append(
        '**Re-run this for your robot.** Put your gains in a params file (as '
        '`config/jackal.yaml`) and run `python -m loom_avoid_ros campaign --family all --n 500 '
        '--params my_robot.yaml --json out/campaign.json --png out/` (a few minutes), or this '
        'whole report with `python -m loom_avoid_ros report --params my_robot.yaml --out '
        'my_safety.md --figures my_figures/ --counterexamples my_counterexamples/`. '
        "`python -m loom_avoid_ros check-params my_robot.yaml` checks the theorem's "
        'sufficient conditions -- necessary for the guarantee, and, as measured here, not '
        'sufficient for your robot.')
    return lines
