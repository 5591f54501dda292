"""The fast escape search chooses what the exhaustive one chooses, with the same metrics."""

import numpy as np
import pytest

from loom_avoid_ros.campaign.sampling import build_spec, encounter_seed
from loom_avoid_ros.campaign.settings import CampaignSettings, load_law_parts
from loom_avoid_ros.core.batch import run_spec
from loom_avoid_ros.core.reference import (EscapeGrid, _search_fast, reference_key,
                                           run_reference)

PLAN_FIELDS = ('kind', 'start', 'heading', 'speed', 'trigger', 'side', 'flee')


def family_spec(family, n, duration=20.0, seed=1):
    settings = CampaignSettings(n=n, duration=duration)
    seeds = [encounter_seed(seed, family, i) for i in range(n)]
    return build_spec(family, seeds, settings, load_law_parts(None))


def assert_same_reference(fast, slow, label=''):
    """Two reference results chose the same manoeuvres and measured the same metrics."""
    for name in PLAN_FIELDS:
        np.testing.assert_array_equal(getattr(fast.plan, name), getattr(slow.plan, name),
                                      err_msg=f'{label} {name}')
    for key, value in slow.summary.metrics().items():
        np.testing.assert_array_equal(getattr(fast.summary, key), value,
                                      err_msg=f'{label} {key}')


def assert_fast_is_exhaustive(spec):
    """The fast search's choices and metrics on every encounter are the exhaustive one's."""
    search = np.ones(spec.n, dtype=bool)   # search every encounter, not only the lost ones
    # 1.3 s: a start between the open-loop ranking's checks (every 25 steps), 2 s: on one
    grid = EscapeGrid(start_times=(0.0, 1.3, 2.0), headings=6, triggers=(1.0, 2.5))
    slow = run_reference(spec, grid, search=search, exhaustive=True)
    fast = run_reference(spec, grid, search=search)
    assert_same_reference(fast, slow)
    return fast


@pytest.mark.slow
@pytest.mark.parametrize('family', ['head-on', 'crossing', 'overtaking', 'zig-zag', 'pursuit',
                                    'random', 'near-miss'])
def test_fast_search_makes_the_exhaustive_choices(family):
    fast = assert_fast_is_exhaustive(family_spec(family, 8))
    assert np.any(fast.plan.kind != 0) or family == 'near-miss'


def test_every_candidate_key_bounds_the_full_runs_and_the_best_is_exact():
    # Head-on: straight obstacles, so settled candidates retire; pursuit: they cannot. A
    # candidate that cannot be chosen may keep an upper bound of its key.
    for family in ('head-on', 'pursuit'):
        spec = family_spec(family, 3, duration=15.0, seed=4)
        candidates = EscapeGrid(headings=4, triggers=(1.5,)).plan(spec.params)
        which = np.arange(spec.n)
        m = len(candidates.kind) - 1
        base = run_spec(spec, avoidance=False, tracking_only=True)
        floor = reference_key(base)
        full = run_spec(spec.take(np.repeat(which, m)), avoidance=False, tracking_only=True,
                        override=candidates.take(np.tile(np.arange(1, m + 1), spec.n)))
        exact = np.column_stack([floor, reference_key(full).reshape(spec.n, m)])
        fast = np.column_stack([floor, _search_fast(spec, which, candidates, floor)])
        assert np.all(fast >= exact), family
        np.testing.assert_array_equal(np.argmax(fast, axis=1), np.argmax(exact, axis=1))
        np.testing.assert_array_equal(fast.max(axis=1), exact.max(axis=1))
        assert np.any(fast != exact), f'{family}: expected some candidates to be dropped'


def test_lean_runs_equal_run_spec():
    # The reference's full runs without the batch loop (core/reference_lean.py): tracking only
    # and a mix of every manoeuvre kind, all metrics bit for bit.
    from loom_avoid_ros.core.reference import _Track
    from loom_avoid_ros.core.reference_lean import run_lean
    for family in ('crossing', 'zig-zag', 'random'):
        spec = family_spec(family, 4, duration=12.0, seed=3)
        track = _Track.of(spec)
        candidates = EscapeGrid(headings=4, triggers=(1.5, 4.0)).plan(spec.params)
        pick = np.arange(spec.n * 5) % len(candidates.kind)
        tiled = spec.take(np.repeat(np.arange(spec.n), 5))
        for plan, part, part_track in ((None, spec, track),
                                       (candidates.take(pick), tiled,
                                        track.take(np.repeat(np.arange(spec.n), 5)))):
            lean = run_lean(part, part_track, plan)
            full = run_spec(part, avoidance=False, tracking_only=True, override=plan)
            for key, value in full.metrics().items():
                np.testing.assert_array_equal(getattr(lean, key), value,
                                              err_msg=f'{family} {key}')
            for key, value in full.per_obstacle.items():
                np.testing.assert_array_equal(lean.per_obstacle[key], value)


@pytest.mark.slow
def test_fast_reference_equals_the_exhaustive_one_on_75_encounters():
    # 15 encounters of each of five single-obstacle families, every encounter searched: same
    # manoeuvre, same metrics (more encounters of some families: test_reference_shared.py;
    # crowd and pair, several obstacles: test_batch_multi.py).
    for family in ('head-on', 'crossing', 'overtaking', 'zig-zag', 'random'):
        spec = family_spec(family, 15, duration=15.0, seed=2)
        search = np.ones(spec.n, dtype=bool)
        slow = run_reference(spec, search=search, exhaustive=True)
        fast = run_reference(spec, search=search)
        assert_same_reference(fast, slow, family)
        assert np.any(fast.plan.kind != 0), family


def test_a_batch_split_in_parts_gives_the_same_result(monkeypatch):
    from loom_avoid_ros.core import reference_lean
    spec = family_spec('crossing', 9, duration=12.0, seed=5)
    whole = run_reference(spec)
    monkeypatch.setattr(reference_lean, 'ENCOUNTERS', 4)
    import loom_avoid_ros.core.reference as reference
    monkeypatch.setattr(reference, 'ENCOUNTERS', 4)
    parts = run_reference(spec)
    for name in PLAN_FIELDS:
        np.testing.assert_array_equal(getattr(parts.plan, name), getattr(whole.plan, name))
    for key, value in whole.summary.metrics().items():
        np.testing.assert_array_equal(getattr(parts.summary, key), value, err_msg=key)
    np.testing.assert_array_equal(parts.searched, whole.searched)
    assert whole.searched.any()


def test_a_settled_constant_velocity_track_equals_the_stepped_one():
    # Staggered starts and a finite ramp: each encounter settles at its own step, and the rest
    # of the track (its fixed point and the running sums) is the stepped model's, bit for bit.
    from loom_avoid_ros.core.obstacles import ConstantVelocity, ObstacleState
    from loom_avoid_ros.core.reference_lean import track_columns
    spec = family_spec('crossing', 6, duration=12.0)
    model = ConstantVelocity(speed=np.array([0.3, 0.7, 1.1, 0.0, 1.5, 0.9]),
                             start_time=np.array([0.0, 0.5, 1.3, 0.0, 2.0, 0.02]),
                             accel=np.array([np.inf, 0.8, 2.0, 1.0, np.inf, 0.5]))
    start = ObstacleState(np.linspace(-3.0, 4.0, 6), np.linspace(5.0, -2.0, 6),
                          np.linspace(-3.1, 3.1, 6), np.zeros(6))
    fast = track_columns(spec, start, model)
    state, robot_xy = start, spec.robot_start.position_xy()
    for i in range(spec.steps):
        vxy = state.velocity_xy()
        for col, value in zip(fast, (state.x, state.y, state.heading, state.speed, vxy[..., 0],
                                     vxy[..., 1], state.turn_rate, state.accel)):
            np.testing.assert_array_equal(col[i], np.broadcast_to(value, (6,)), err_msg=str(i))
        state = model.step(state, i * spec.dt, spec.dt, robot_xy)


@pytest.mark.parametrize('budget', [0.0, 2e5])
def test_the_winners_flown_again_when_the_recording_is_over_budget(monkeypatch, budget):
    # The dodge block records the robot's states within a memory budget (400 MB); a campaign
    # chunk of 1,000 encounters can exceed it, and then the chosen candidates are flown again.
    # No budget at all and one that runs out mid-run give the exhaustive choices too.
    from loom_avoid_ros.core import reference_lean
    monkeypatch.setattr(reference_lean, '_RECORD_BYTES', budget)
    fast = assert_fast_is_exhaustive(family_spec('crossing', 8))
    assert np.any(fast.plan.kind != 0)
