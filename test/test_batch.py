"""Batch simulator (core.batch) against the scalar pure-core loop, and the reference."""

import math

import numpy as np
import pytest

from loom_avoid_ros.core import (BoundedRandom, ObstacleState, ParameterError, load_scenario,
                                 scenario_from_mapping, simulate)
from loom_avoid_ros.core.batch import (BATCH_SUMMARY_KEYS, BatchSpec, BatchSummary,
                                       group_scenarios, run_spec, simulate_batch)
from loom_avoid_ros.core.encounters import FAMILIES, encounter_mapping
from loom_avoid_ros.core.geometry import los_geometry
from loom_avoid_ros.core.metrics import SUMMARY_KEYS
from loom_avoid_ros.core.obstacles import ConstantVelocity, stack_models, stack_states
from loom_avoid_ros.core.reference import TRACK, EscapeGrid, run_reference
from loom_avoid_ros.core.regions import in_avoidance_set
from loom_avoid_ros.core.scenario import builtin_scenarios

NOISY = {'los_noise_std': 0.01, 'los_rate_noise_std': 0.02, 'loom_noise_std': 0.05,
         'delay': 0.06, 'dropout': 0.05}


def encounters(perception=None, duration=9.0, per_family=1, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for family in FAMILIES:
        for _ in range(per_family):
            out.append(scenario_from_mapping(encounter_mapping(
                family, speed=float(rng.uniform(0.3, 1.6)), angle=float(rng.uniform(0.5, 3.0)),
                miss=float(rng.uniform(-0.5, 0.5)), seed=int(rng.integers(1 << 30)),
                duration=duration, t_conflict=float(rng.uniform(3.0, 6.0)),
                perception=perception)))
    return out


def assert_same_outcome(scalar, batch, tol):
    for key in SUMMARY_KEYS:
        a, b = scalar[key], batch[key]
        if isinstance(a, bool):
            assert a == b, (key, a, b)
        else:
            assert b == pytest.approx(a, rel=tol, abs=tol), (key, a, b)


def test_noise_free_batch_equals_scalar_runs():
    # paper_scenario_2 has a polynomial mission: a batch of its own, merged back in order.
    shipped = [load_scenario(builtin_scenarios()['paper_scenario_2'])]
    scenarios = encounters() + shipped + encounters(seed=7)[:2]
    batch = simulate_batch(scenarios)
    for i, scenario in enumerate(scenarios):
        scalar = simulate(scenario).summary
        # Same code on arrays: equal to rounding (in practice bit for bit).
        assert_same_outcome(scalar, batch.encounter_summary(i), 1e-9)


def test_noisy_delayed_camera_batch_sees_each_scenarios_own_noise():
    # Per-encounter streams: encounter i of the batch draws what its scalar run draws.
    shipped = load_scenario(builtin_scenarios()['paper_scenario_1_noisy']).with_changes(
        duration=10.0)
    scenarios = encounters(NOISY, seed=1) + [shipped]
    batch = simulate_batch(scenarios)
    for i, scenario in enumerate(scenarios):
        assert_same_outcome(simulate(scenario).summary, batch.encounter_summary(i), 1e-9)
    # ... and the noise does matter: the ideal camera gives other numbers.
    ideal = simulate(shipped.with_changes(perception={})).summary
    assert ideal['rho_min'] != pytest.approx(batch.rho_min[-1], abs=1e-6)


def test_recorded_columns_match_the_scalar_record():
    scenario = encounters()[1]
    scalar = simulate(scenario).columns
    batch = simulate_batch([scenario, scenario], record=True).columns
    for name in ('robot_x', 'robot_y', 'robot_yaw', 'robot_v', 'rho', 'u_ca', 'w_cmd',
                 'engaged'):
        np.testing.assert_allclose(batch[name][1], scalar[name], rtol=0, atol=1e-9,
                                   err_msg=name)


def test_no_avoidance_baseline_matches_and_tracking_only_shortcut_is_identical():
    scenarios = encounters(seed=2)
    batch = simulate_batch(scenarios, avoidance=False)
    for i, scenario in enumerate(scenarios):
        assert_same_outcome(simulate(scenario, avoidance=False).summary,
                            batch.encounter_summary(i), 1e-9)
    spec = BatchSpec.from_scenarios(scenarios[:3])   # head-on, crossing, overtaking
    full = run_spec(spec, avoidance=False)
    fast = run_spec(spec, avoidance=False, tracking_only=True)
    np.testing.assert_array_equal(full.rho_min, fast.rho_min)
    np.testing.assert_array_equal(full.max_tracking_error, fast.max_tracking_error)


def test_summary_keys_and_chunking_do_not_change_results():
    scenarios = encounters(seed=3)[:3]
    spec = BatchSpec.from_scenarios(scenarios)
    whole = run_spec(spec)
    pieces = run_spec(spec, chunk_size=2)
    assert tuple(whole.metrics()) == BATCH_SUMMARY_KEYS
    for key in BATCH_SUMMARY_KEYS:
        np.testing.assert_array_equal(getattr(whole, key), getattr(pieces, key), err_msg=key)
    again = BatchSummary.concatenate([whole.take([2]), whole.take([0, 1])])
    for key, value in again.metrics().items():
        np.testing.assert_array_equal(value, getattr(whole, key)[[2, 0, 1]], err_msg=key)


def test_bounded_random_stacks_element_by_element():
    models = [BoundedRandom(0.3, 1.1, turn_rate=0.5, accel=0.5, segment=1.5, duration=d,
                            seed=s) for d, s in ((10.0, 4), (6.0, 9), (10.0, 11))]
    states = [ObstacleState(0.0, 0.0, 0.3 * k, 0.5) for k in range(3)]
    batch_model, batch_state = stack_models(models), stack_states(states)
    for step in range(500):
        t = step * 0.02
        batch_state = batch_model.step(batch_state, t, 0.02, np.zeros((3, 2)))
        states = [m.step(s, t, 0.02, np.zeros(2)) for m, s in zip(models, states)]
    for k, s in enumerate(states):
        assert (batch_state.x[k], batch_state.y[k], batch_state.speed[k]) == (s.x, s.y, s.speed)


def test_stacking_refuses_mixed_models_and_grouping_splits_them():
    with pytest.raises(ParameterError):
        stack_models([ConstantVelocity(1.0), BoundedRandom(0.1, 0.2, 0.5, 0.5, 1.0, 5.0, 1)])
    scenarios = encounters()
    groups = group_scenarios(scenarios)
    # head-on, crossing, overtaking, near-miss and passing share the constant-velocity model
    # and run together
    assert sorted(len(idx) for idx, _ in groups) == [1, 1, 1, 5]
    with pytest.raises(ParameterError):
        BatchSpec.from_scenarios(scenarios)


def test_theorem_assumption_flags():
    scenarios = encounters(seed=4)
    summary = simulate_batch(scenarios)
    family = [s.name.split('_')[0] for s in scenarios]
    # The random family accelerates (0.5 m/s^2) but the default a_o,max is 0.
    for i, name in enumerate(family):
        accelerates = name == 'random'
        assert summary.obstacle_within_bounds[i] == (not accelerates), name
        s = scenarios[i]
        geo = los_geometry(s.robot_start.position_xy(), s.robot_start.velocity_xy(),
                           s.obstacle_start.position_xy(), s.obstacle_start.velocity_xy())
        inside = in_avoidance_set(s.params, rho=geo.rho, loom=geo.loom,
                                  heading=s.robot_start.yaw, los=geo.los,
                                  speed=s.robot_start.v)
        assert summary.outside_avoidance_set[i] == (not inside)
        assert summary.theorem_applies[i] == (
            (not inside) and not accelerates and summary.robot_speed_within_bounds[i])


def test_rejoin_time_and_anti_target_margin_are_consistent():
    summary = simulate_batch(encounters(per_family=2, seed=5, duration=30.0))
    entered = summary.entered_anti_target
    assert entered.any() and (~entered).any()
    np.testing.assert_array_equal(summary.min_margin <= 0.0, entered)
    np.testing.assert_array_equal(np.isnan(summary.t_enter), ~entered)
    rejoin = summary.rejoin_time
    assert np.all((rejoin >= 0.0) | np.isinf(rejoin))
    assert np.isfinite(rejoin).any()


def test_reference_is_never_worse_than_no_avoidance():
    scenarios = [s for s in encounters(per_family=3, seed=6, duration=15.0)
                 if s.name.startswith(('head-on', 'crossing', 'overtaking'))]
    spec = BatchSpec.from_scenarios(scenarios)
    none = run_spec(spec, avoidance=False)    # the campaign's baseline (full path)
    grid = EscapeGrid(start_times=(0.0,), headings=8, triggers=(1.5,))
    ref = run_reference(spec, grid, search=np.ones(spec.n, dtype=bool))
    r = ref.summary
    assert not np.any(r.collided & ~none.collided)
    assert not np.any(r.entered_anti_target & ~none.entered_anti_target)
    hit = none.collided
    assert np.all(r.rho_min[hit] >= none.rho_min[hit])
    safe = ~none.entered_anti_target
    assert np.all(r.min_margin[safe] >= none.min_margin[safe])
    # It does better where it can: some encounter no-avoidance loses is avoided.
    assert np.any(none.entered_anti_target & ~r.entered_anti_target)
    # Where it kept "tracking only" its numbers are the baseline's, exactly.
    kept = ref.plan.kind == TRACK
    np.testing.assert_array_equal(r.rho_min[kept], none.rho_min[kept])


def test_escape_grid_validates():
    with pytest.raises(ParameterError):
        EscapeGrid(start_times=(-1.0,))
    with pytest.raises(ParameterError):
        EscapeGrid(speed_fractions=(1.5,))
    assert EscapeGrid(start_times=(0.0,), headings=4, speed_fractions=(1.0,),
                      triggers=(1.0,)).size == 1 + 4 + 6
    assert math.isfinite(EscapeGrid().size)
