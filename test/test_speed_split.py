"""Outcomes split by the obstacle's top speed (campaign.speed_split, bench/harm_by_speed.py)."""

import numpy as np
import pytest

from loom_avoid_ros.campaign.sampling import build_spec, encounter_seed
from loom_avoid_ros.campaign.settings import CampaignSettings, load_law_parts
from loom_avoid_ros.campaign.speed_split import no_avoidance_top_speed, speed_bin
from loom_avoid_ros.core import LoomAvoidError
from loom_avoid_ros.core.batch import run_spec


def spec_of(family, n, duration=6.0):
    settings = CampaignSettings(seed=5, n=n, duration=duration, t_conflict=(3.0, 3.0))
    seeds = [encounter_seed(5, family, i) for i in range(n)]
    return build_spec(family, seeds, settings, load_law_parts(None)), settings


def test_top_speed_is_the_constant_speed_of_a_head_on_obstacle_in_any_chunks():
    spec, settings = spec_of('head-on', 3)
    entered, top = no_avoidance_top_speed(spec, settings.rejoin_tolerance)
    # A head-on obstacle keeps its speed: the top speed is the one it starts with.
    np.testing.assert_allclose(top, np.asarray(spec.obstacle_start.speed), rtol=0, atol=1e-12)
    plain = run_spec(spec, avoidance=False, rejoin_tolerance=settings.rejoin_tolerance)
    assert entered.tolist() == plain.entered_anti_target.tolist()
    chunked = no_avoidance_top_speed(spec, settings.rejoin_tolerance, chunk=1)
    assert chunked[0].tolist() == entered.tolist() and chunked[1].tolist() == top.tolist()


def test_a_random_walker_s_top_speed_is_at_least_its_start_speed():
    spec, settings = spec_of('random', 4)
    _, top = no_avoidance_top_speed(spec, settings.rejoin_tolerance)
    assert np.all(top >= np.asarray(spec.obstacle_start.speed))
    assert np.all(top <= load_law_parts(None).params.v_o_max + 1e-9)


def test_no_encounters_give_empty_outcomes_and_bad_input_is_refused():
    spec, settings = spec_of('head-on', 1)
    entered, top = no_avoidance_top_speed(spec.take(np.zeros(0, dtype=int)),
                                          settings.rejoin_tolerance)
    assert entered.shape == top.shape == (0,)
    for chunk in (0, -1, 1.5, True):
        with pytest.raises(LoomAvoidError):
            no_avoidance_top_speed(spec, settings.rejoin_tolerance, chunk=chunk)
    crowd, settings = spec_of('crowd', 1)
    with pytest.raises(LoomAvoidError):
        no_avoidance_top_speed(crowd, settings.rejoin_tolerance)


def test_speed_bins_and_their_validation():
    # Bins are [lo, hi) in units of V_r,max; beyond the last edge: the last bin.
    assert speed_bin([0.0, 0.5, 0.51, 1.0, 5.0, 99.0], 0.5, [0, 1, 2, 3]).tolist() == [
        0, 1, 1, 2, 2, 2]
    for edges in ([1.0], [0.0, 0.0], [0.0, 2.0, 1.0], [-1.0, 1.0]):
        with pytest.raises(LoomAvoidError):
            speed_bin([0.1], 0.5, edges)
    with pytest.raises(LoomAvoidError):
        speed_bin([0.1], 0.0, [0.0, 1.0])
