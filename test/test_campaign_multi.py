"""Campaign families with several obstacles: sampling, a tiny campaign, its report section."""

import math

import numpy as np
import pytest

from loom_avoid_ros import campaign
from loom_avoid_ros.campaign.multi_families import CROWD_SIZE, PAIR_ANGLES, sample_obstacles
from loom_avoid_ros.campaign.report_multi import multi_obstacle_section
from loom_avoid_ros.campaign.results import CampaignResult
from loom_avoid_ros.campaign.run import run_campaign
from loom_avoid_ros.campaign.sampling import encounter_mapping_for, encounter_seed
from loom_avoid_ros.campaign.settings import CampaignSettings, load_law_parts
from loom_avoid_ros.core.errors import ParameterError
from loom_avoid_ros.core.scenario import scenario_from_mapping


def test_multi_families_are_registered_after_the_single_ones():
    assert campaign.ALL_FAMILIES[:len(campaign.FAMILIES)] == campaign.FAMILIES
    assert set(campaign.MULTI_FAMILIES) == {'crowd', 'pair'}
    CampaignSettings(families=('crowd', 'pair'))
    with pytest.raises(ParameterError):
        CampaignSettings(families=('crowds',))


def test_sampled_obstacles_follow_the_family_definitions():
    settings = CampaignSettings()
    law = load_law_parts(None)
    sizes = set()
    for i in range(60):
        crowd = sample_obstacles('crowd', encounter_seed(1, 'crowd', i), settings, law.params)
        sizes.add(len(crowd))
        pair = sample_obstacles('pair', encounter_seed(1, 'pair', i), settings, law.params)
        assert len(pair) == 2
        lo, hi = (math.radians(a) for a in PAIR_ANGLES)
        assert lo <= pair[0].angle <= hi and -hi <= pair[1].angle <= -lo   # opposite sides
        assert abs(pair[0].t_conflict - pair[1].t_conflict) <= 0.5 + 1e-9   # simultaneous
        for s in crowd + pair:
            assert settings.speed_min <= s.speed <= law.params.v_o_max
            assert abs(s.miss) <= settings.miss_max
    assert sizes == set(range(CROWD_SIZE[0], CROWD_SIZE[1] + 1))


def test_multi_encounter_scenarios_start_every_obstacle_far_enough():
    settings = CampaignSettings()
    law = load_law_parts(None)
    for family in campaign.MULTI_FAMILIES:
        for i in range(10):
            seed = encounter_seed(1, family, i)
            scenario = scenario_from_mapping(encounter_mapping_for(family, seed, settings, law),
                                             'x')
            assert len(scenario.obstacles) >= 2
            for o in scenario.obstacles:
                rho = math.hypot(o.start.x - scenario.robot_start.x,
                                 o.start.y - scenario.robot_start.y)
                assert rho >= settings.start_range_min - 1e-6


def test_tiny_multi_campaign_and_its_report_section():
    settings = CampaignSettings(n=2, seed=7, families=('pair', 'crowd'), duration=12.0,
                                controllers=('none', 'node', 'reference'), ideal_check=False)
    result = run_campaign(settings)
    again = CampaignResult.from_json(result.to_json())   # the document round-trips
    for family in settings.families:
        ref = result.run(family).results['reference']
        none = result.run(family).results['none']
        assert np.all(ref.entered_anti_target <= none.entered_anti_target)
        assert not result.run(family).results['node'].theorem_applies.any()
        assert np.allclose(again.run(family).results['node'].rho_min,   # 6 digits in JSON
                           result.run(family).results['node'].rho_min, rtol=1e-5)
    lines = multi_obstacle_section(again, again.to_dict(encounters=False))
    text = '\n'.join(lines)
    assert text.startswith('## Several obstacles at once')
    for family in settings.families:
        assert f'| {family} | full-information reference | 2 |' in text
        assert f'| {family} | controller the nodes run | 2 |' in text
    assert 'pair: 2 encounters with 2 obstacles' in text
    single = CampaignSettings(n=1, families=('head-on',), controllers=('none',),
                              ideal_check=False, duration=12.0)
    plain = run_campaign(single)
    assert multi_obstacle_section(plain, plain.to_dict(encounters=False)) == []
