"""The reference's shared open-loop paths, split dodge groups and vectorised random track.

Each shortcut must give the exhaustive search's choices and metrics bit for bit
(``assert_fast_is_exhaustive``) and its intermediate arrays must be those of the stepped code.
"""

import dataclasses

import numpy as np
import pytest

from loom_avoid_ros.core import reference_shared
from loom_avoid_ros.core.reference import TURN_AND_RUN, EscapeGrid, _Track, run_reference
from loom_avoid_ros.core.reference_lean import fly, targets_of, track_columns
from loom_avoid_ros.core.reference_shared import fly_paths, start_classes
from loom_avoid_ros.core.reference_track import random_columns
from loom_avoid_ros.core.unicycle import UnicycleState

from test_reference_search import (assert_fast_is_exhaustive,
                                   assert_same_reference, family_spec)


def with_starts(spec, yaw):
    """``spec`` with the robots' initial headings ``yaw`` (one start class per value)."""
    start = spec.robot_start
    robot = UnicycleState(start.x, start.y, np.asarray(yaw, dtype=float), start.v, start.w)
    return dataclasses.replace(spec, robot_start=robot)


@pytest.mark.parametrize('floats', [True, False])
def test_shared_paths_are_the_stepped_flights(monkeypatch, floats):
    # Tracking only and every turn-and-run flown once per start class (tracking only on floats,
    # checked, or on arrays; turn-and-runs stopped at their fixed point) equal the flights of
    # each candidate on its own encounter, bit for bit.
    if not floats:
        monkeypatch.setattr(reference_shared, '_FLOATS', 0)
    spec = with_starts(family_spec('crossing', 4, duration=12.0), [0.0, 0.3, 0.0, -0.0])
    first, of = start_classes(spec)
    assert first.size == 3   # 0.0 and -0.0 are different starts
    candidates = EscapeGrid(start_times=(0.0, 1.3), headings=5).plan(spec.params)
    tnr = np.flatnonzero(candidates.kind == TURN_AND_RUN)
    paths = fly_paths(spec, first, candidates.take(tnr), targets_of(spec))
    track = _Track.of(spec)
    for j, plan in enumerate([None] + [candidates.take(np.full(spec.n, c)) for c in tnr]):
        flight = fly(spec, track, plan)
        got = paths.flight(paths.column(of, j))
        for k in ('x', 'y', 'yaw', 'v'):
            assert flight[k].tobytes() == got[k].tobytes(), (j, k)


def test_a_tracking_path_on_floats_that_differs_is_not_used(monkeypatch):
    # The float path is checked against the array path at every step: one that is off by one
    # unit in the last place is thrown away and the arrays give the path.
    spec = family_spec('head-on', 2, duration=12.0)
    first, _ = start_classes(spec)
    original = reference_shared.scalar_tracking

    def off(*args, **kwargs):
        u, v = original(*args, **kwargs)
        return u, np.nextafter(v, np.inf)
    assert reference_shared._tracking_paths(spec, first, targets_of(spec)) is not None
    monkeypatch.setattr(reference_shared, 'scalar_tracking', off)
    assert reference_shared._tracking_paths(spec, first, targets_of(spec)) is None


@pytest.mark.parametrize('yaw', ['same', 'two', 'each'])
def test_fast_is_exhaustive_with_shared_or_own_paths(monkeypatch, yaw):
    # One start class (shared paths), two (shared, several classes) and one per encounter (the
    # per-encounter turn-and-run ranking): the exhaustive choices and metrics.
    from loom_avoid_ros.core import reference
    monkeypatch.setattr(reference_shared, 'SHARE', 1 if yaw == 'two' else reference_shared.SHARE)
    ranked = []   # the shared-path ranking must run where it should (else this proves nothing)
    original = reference.rank_paths
    monkeypatch.setattr(reference, 'rank_paths',
                        lambda *a, **k: ranked.append(1) or original(*a, **k))
    spec = family_spec('head-on', 8, duration=15.0, seed=7)
    starts = {'same': np.zeros(8), 'two': np.r_[np.zeros(4), np.full(4, 0.2)],
              'each': np.linspace(-0.3, 0.3, 8)}[yaw]
    fast = assert_fast_is_exhaustive(with_starts(spec, starts))
    assert np.any(fast.plan.kind != 0)
    assert bool(ranked) == (yaw != 'each'), ranked


def test_shared_paths_stay_within_their_memory_budget():
    from loom_avoid_ros.core.reference_shared import SHARE_BYTES, shared_pays

    assert shared_pays(1, 1000, 49, 1500)            # a campaign batch: one start class
    assert not shared_pays(64, 1024, 49, 1500)       # 64 classes x 49 paths: 263 MB
    width_steps = SHARE_BYTES // (7 * 8)
    assert shared_pays(1, 16, 1, width_steps) and not shared_pays(1, 16, 1, width_steps + 1)
    assert not shared_pays(2, 16, 1, 10)             # classes must be at most 1/SHARE


@pytest.mark.slow
@pytest.mark.parametrize('family', ['head-on', 'crossing', 'random', 'zig-zag'])
def test_fast_is_exhaustive_on_more_encounters_and_the_whole_grid(family):
    # 40 encounters, every one searched, the default grid (four triggers, so the dodge groups
    # split in several steps): same manoeuvres, same metrics.
    spec = family_spec(family, 40, duration=20.0, seed=11)
    search = np.ones(spec.n, dtype=bool)
    slow = run_reference(spec, search=search, exhaustive=True)
    fast = run_reference(spec, search=search)
    assert_same_reference(fast, slow, family)
    assert np.any(fast.plan.kind == 2) or family != 'head-on'


def test_the_vectorised_random_track_is_the_stepped_one():
    spec = family_spec('random', 5, duration=12.0, seed=9)
    stepped = track_columns(spec, spec.obstacle_start, spec.obstacle)
    fast = random_columns(spec.steps, spec.n, spec.dt, spec.obstacle_start, spec.obstacle)
    for a, b in zip(stepped, fast):
        assert a.tobytes() == b.tobytes()
    assert fast[8].tobytes() == np.cos(stepped[2]).tobytes()
    assert fast[9].tobytes() == np.sin(stepped[2]).tobytes()
