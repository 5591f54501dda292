"""The combined escape heading of several threats (core.multi_escape) and its two callers."""

import dataclasses
import math

import numpy as np
import pytest

from loom_avoid_ros.campaign.sampling import build_spec, encounter_mapping_for, encounter_seed
from loom_avoid_ros.campaign.settings import CampaignSettings, load_law_parts
from loom_avoid_ros.core.batch import run_spec
from loom_avoid_ros.core.controller import ControllerConfig
from loom_avoid_ros.core.metrics import SUMMARY_KEYS
from loom_avoid_ros.core.multi_escape import arc_distance, combined_goal, other_threats
from loom_avoid_ros.core.multi_threat import SelectionConfig
from loom_avoid_ros.core.scenario import scenario_from_mapping
from loom_avoid_ros.core.simulate import simulate

HI = 0.5 * math.pi + 0.3   # the default escape heading's angle off the LOS [rad]


def test_arc_distance_is_zero_on_the_arc_and_grows_off_both_ends():
    # LOS 0, side +1: the arc runs counter-clockwise from HI to pi.
    on = np.array([HI, 2.5, math.pi, -math.pi])
    assert np.all(arc_distance(on, 0.0, 1.0, HI) <= 1e-12)   # -pi: one rounding off pi
    assert arc_distance(HI - 0.2, 0.0, 1.0, HI) == pytest.approx(0.2)
    assert arc_distance(-math.pi + 0.1, 0.0, 1.0, HI) == pytest.approx(0.1)   # past pi
    assert arc_distance(0.0, 0.0, 1.0, HI) == pytest.approx(HI)               # at the LOS
    # side -1 mirrors it
    assert arc_distance(-HI + 0.2, 0.0, -1.0, HI) == pytest.approx(0.2)
    assert arc_distance(HI, 0.0, -1.0, HI) == pytest.approx(math.pi - HI)


def test_the_escape_heading_is_kept_bit_for_bit_when_no_other_threat_objects():
    rng = np.random.default_rng(3)
    goal = rng.uniform(-7.0, 7.0, 200)          # unwrapped on purpose
    los = goal - HI                              # the obstacle acted on, side +1
    # one other obstacle of weight 0 (not a threat) and one whose arc holds the goal
    o_los = np.stack([rng.uniform(-3, 3, 200), goal + HI], axis=1)
    o_side = np.stack([np.ones(200), -np.ones(200)], axis=1)
    out, moved = combined_goal(
        goal, np.concatenate([los[:, None], o_los], axis=1),
        np.concatenate([np.ones((200, 1)), o_side], axis=1),
        np.stack([np.ones(200), np.zeros(200), np.full(200, 2.0)], axis=1), HI)
    assert not moved.any()
    assert np.array_equal(out, goal)


def test_a_heading_into_another_threat_moves_to_one_both_accept():
    # Acted on: LOS +60 deg, side +1: it accepts 167 .. 240 deg (counter-clockwise), and its
    # escape heading is 167 deg. Another threat at LOS 0, side -1, accepts 253 .. 180 deg
    # (clockwise): 167 deg is 13 deg off it (HI is 107.2 deg), 180 .. 240 deg suits both.
    los = np.radians([60.0, 0.0])
    side = np.array([1.0, -1.0])
    goal = np.asarray(los[0] + HI)
    out, moved = combined_goal(goal, los, side, np.array([1.0, 1.0]), HI)
    assert moved
    assert arc_distance(goal, los[1], side[1], HI) == pytest.approx(math.pi - goal)
    for a, s in zip(los, side):
        assert arc_distance(out, a, s, HI) == 0.0
    # Arcs that do not meet (the other threat at LOS 170 deg, side -1: 63 .. -10 deg): the
    # end point of least urgency-weighted distance; twice as urgent, the other one's arc wins.
    los = np.radians([60.0, 170.0])
    out, moved = combined_goal(goal, los, side, np.array([1.0, 2.0]), HI)
    assert moved
    assert out == pytest.approx(los[1] - HI)
    candidates = np.linspace(-math.pi, math.pi, 3601)
    cost = sum(w * arc_distance(candidates, a, s, HI) for a, s, w in zip(los, side, (1, 2)))
    assert float(1.0 * arc_distance(out, los[0], side[0], HI)) == pytest.approx(
        float(cost.min()), abs=1e-3)


def test_only_fresh_threatening_obstacles_other_than_the_one_acted_on_weigh():
    c = ControllerConfig()
    # heading 0, speed 0.5; obstacle 0 dead ahead closing fast (a threat), 1 the same but
    # acted on, 2 the same but stale, 3 receding.
    loom = np.array([-0.5, -0.5, -0.5, 0.0])
    los = np.zeros(4)
    rate = np.zeros(4)
    valid = np.array([True, True, False, True])
    acted = np.array([False, True, False, False])
    _, side, weight = other_threats(c, loom=loom, los=los, los_rate=rate, valid=valid,
                                    acted=acted, heading=np.asarray(0.0),
                                    speed=np.asarray(0.5))
    assert weight[0] > 0.0 and np.all(weight[1:] == 0.0)
    assert side[0] == -1.0   # psi = lambda exactly: starboard


def _pair(n, seed, combine):
    settings = CampaignSettings(n=n, seed=seed, families=('pair',), duration=14.0)
    law = load_law_parts(None)
    seeds = [encounter_seed(seed, 'pair', i) for i in range(n)]
    spec = build_spec('pair', seeds, settings, law)
    spec = dataclasses.replace(spec, selection=SelectionConfig(combine_escape=combine))
    return settings, law, seeds, run_spec(spec)


def test_batch_equals_scalar_where_the_combined_heading_acts():
    """Pair encounters where the combined heading changes the run (against
    ``combine_escape: false``): the batch and the one-robot loop still agree number for
    number (the scalar loop runs the array path on those steps, the fast path elsewhere)."""
    settings, law, seeds, on = _pair(24, 1, True)
    _, _, _, off = _pair(24, 1, False)
    changed = [i for i in range(len(seeds)) if on.rho_min[i] != off.rho_min[i]]
    assert len(changed) >= 3
    for i in changed[:3]:
        mapping = encounter_mapping_for('pair', seeds[i], settings, law)
        scalar = simulate(scenario_from_mapping(mapping, f'pair {seeds[i]}'))
        for key in SUMMARY_KEYS:
            assert on.encounter_summary(i)[key] == scalar.summary[key], key
