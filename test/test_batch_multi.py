"""Batch simulator with several obstacles against the scalar pure-core loop (``simulate``)."""

import copy
import dataclasses

import numpy as np
import pytest

from loom_avoid_ros.campaign.sampling import build_spec, encounter_mapping_for, encounter_seed
from loom_avoid_ros.campaign.settings import CampaignSettings, load_law_parts
from loom_avoid_ros.core.batch import BatchSpec, run_spec, simulate_batch
from loom_avoid_ros.core.metrics import SUMMARY_KEYS
from loom_avoid_ros.core.reference import run_reference
from loom_avoid_ros.core.scenario import load_scenario, scenario_from_mapping
from loom_avoid_ros.core.simulate import simulate

SHIPPED = ('crowd_crossing', 'two_converging', 'parked_plus_oncoming')


def _shorter(name, duration, **changes):
    """A shipped multi-obstacle scenario cut to ``duration`` [s], with mapping changes."""
    raw = copy.deepcopy(dict(load_scenario(f'config/scenarios/{name}.yaml').raw))
    raw['duration'] = duration
    raw.update(changes)
    return scenario_from_mapping(raw, f'{name} ({duration:g} s)')


def _assert_same(scalar, batch, i):
    for key in SUMMARY_KEYS:
        assert batch.encounter_summary(i)[key] == scalar.summary[key], key
    per = scalar.summary['per_obstacle']
    assert batch.per_obstacle['rho_min'].shape[1] >= len(per)
    for j, o in enumerate(per):
        assert batch.per_obstacle['rho_min'][i, j] == o['rho_min']
        assert batch.per_obstacle['tau_min'][i, j] == o['tau_min']
        assert bool(batch.per_obstacle['entered_anti_target'][i, j]) == o['entered_anti_target']
    assert not batch.theorem_applies[i]


def test_batch_equals_scalar_on_multi_obstacle_scenarios():
    """2 and 3 obstacles, ideal and noisy camera (obstacle k > 0 has its own streams), batched
    together (grouped by obstacle count): every summary number equals ``simulate``'s."""
    noisy = {'los_noise_std': 0.01, 'los_rate_noise_std': 0.02, 'loom_noise_std': 0.05,
             'delay': 0.06, 'dropout': 0.05}
    # 10 s (CI time): every scenario switches obstacle and engages 3-4 times by then
    scenarios = [_shorter('crowd_crossing', 10.0), _shorter('two_converging', 10.0),
                 _shorter('two_converging', 10.0, perception=noisy, seed=5),
                 _shorter('crowd_crossing', 10.0, perception=noisy, seed=9)]
    batch = simulate_batch(scenarios)
    switches = 0
    for i, s in enumerate(scenarios):
        scalar = simulate(s)
        switches += scalar.summary['switches']
        _assert_same(scalar, batch, i)
    assert switches > 0   # the selection switched obstacles: the switch path was compared


def test_single_obstacle_spec_is_unchanged():
    """One obstacle: no extra tracks, per-obstacle metrics are the totals."""
    settings = CampaignSettings(n=4, seed=3)
    law = load_law_parts(None)
    spec = build_spec('crossing', [encounter_seed(3, 'crossing', i) for i in range(4)],
                      settings, law)
    assert spec.n_obstacles == 1 and spec.more_obstacles == ()
    out = run_spec(spec)
    assert np.array_equal(out.per_obstacle['rho_min'][:, 0], out.rho_min)


@pytest.mark.parametrize('family', ['crowd', 'pair'])
def test_campaign_family_batch_equals_scalar(family):
    """Campaign encounters of the multi-obstacle families, in the one batch the campaign runs
    (crowd: different obstacle counts, padded with absent obstacles): batch == simulate."""
    n = 3 if family == 'crowd' else 2
    settings = CampaignSettings(n=n, seed=7, families=(family,), duration=16.0)
    law = load_law_parts(None)
    seeds = [encounter_seed(7, family, i) for i in range(n)]
    spec = build_spec(family, seeds, settings, law)
    batch = run_spec(spec)
    counts = set()
    for i, seed in enumerate(seeds):
        scenario = scenario_from_mapping(encounter_mapping_for(family, seed, settings, law),
                                         f'{family} {seed}')
        counts.add(len(scenario.obstacles))
        _assert_same(simulate(scenario), batch, i)
    assert min(counts) >= 2
    if family == 'crowd':
        assert len(counts) > 1   # padded: the absent-obstacle path was compared


def test_reference_multi_obstacle_keeps_out_of_t_of_every_obstacle():
    """The reference on N obstacles: never worse than no avoidance, and a manoeuvre it calls
    avoidable stays outside T with respect to every obstacle (per-obstacle metrics)."""
    settings = CampaignSettings(n=3, seed=7, families=('pair',), duration=16.0)
    law = load_law_parts(None)
    spec = build_spec('pair', [encounter_seed(7, 'pair', i) for i in range(3)], settings, law)
    ref = run_reference(spec, search=np.ones(spec.n, dtype=bool))
    none = run_spec(spec, avoidance=False)
    assert np.all(ref.summary.collided <= none.collided)
    assert np.all(~ref.summary.entered_anti_target <= ~none.entered_anti_target
                  | ref.searched)
    # the chosen manoeuvre re-run in full gives the per-obstacle picture
    chosen = run_spec(spec, avoidance=False, tracking_only=True, override=ref.plan)
    ok = ~ref.summary.entered_anti_target
    assert np.array_equal(chosen.entered_anti_target, ref.summary.entered_anti_target)
    assert not chosen.per_obstacle['entered_anti_target'][ok].any()


def test_spec_take_keeps_every_obstacle():
    scenarios = [_shorter('crowd_crossing', 2.0), _shorter('crowd_crossing', 2.0, seed=4)]
    spec = BatchSpec.from_scenarios(scenarios)
    sub = spec.take(np.array([1, 1, 0]))
    assert sub.n == 3 and sub.n_obstacles == 3
    assert np.array_equal(sub.more_obstacles[0].start.x,
                          np.asarray(spec.more_obstacles[0].start.x)[[1, 1, 0]])
    assert dataclasses.replace(spec, more_obstacles=()).n_obstacles == 1


@pytest.mark.parametrize('family', ['pair', 'crowd'])
def test_reference_fast_search_matches_exhaustive_on_several_obstacles(family):
    """The fast ranking over N obstacle tracks (reference_multi) chooses the manoeuvres the
    exhaustive search chooses, with the same metrics (crowd: padded, absent obstacles)."""
    settings = CampaignSettings(n=5, seed=7, families=(family,), duration=16.0)
    law = load_law_parts(None)
    spec = build_spec(family, [encounter_seed(7, family, i) for i in range(5)], settings, law)
    fast, slow = run_reference(spec), run_reference(spec, exhaustive=True)
    assert fast.searched.any()
    for f in dataclasses.fields(fast.plan):
        assert np.array_equal(getattr(fast.plan, f.name), getattr(slow.plan, f.name)), f.name
    for key, value in slow.summary.metrics().items():
        assert np.array_equal(getattr(fast.summary, key), value, equal_nan=True), key
    if family == 'crowd':
        assert any(o.present is not None for o in spec.tracks())
