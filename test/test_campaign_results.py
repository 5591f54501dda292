"""The campaign package gives the single-module campaign's results, and its JSON round-trips.

``test/data/campaign_before_*.json`` were written by the campaign before it became a package
(commit 235bfe3, ``python -m loom_avoid_ros campaign --family all --n 3 --seed 5 --duration 12``
and ``--family head-on,crossing,zig-zag --n 3 --seed 11 --duration 12 --camera noisy``), with
the run-time fields (created, wall_time, timing, counterexample file paths) removed.
"""

import dataclasses
import json
from pathlib import Path

import pytest

from loom_avoid_ros.campaign.results import CampaignResult
from loom_avoid_ros.campaign import run
from loom_avoid_ros.campaign.settings import CampaignSettings, load_law_parts
from loom_avoid_ros.core import ControllerConfig

DATA = Path(__file__).resolve().parent / 'data'


def assert_contains(before, after, path=''):
    """Every value of ``before`` is in ``after``, equal (``after`` may have more keys)."""
    if isinstance(before, dict):
        assert isinstance(after, dict), path
        for key, value in before.items():
            assert key in after, f'{path}/{key} missing'
            assert_contains(value, after[key], f'{path}/{key}')
    elif isinstance(before, list):
        assert isinstance(after, list) and len(after) == len(before), path
        for i, (a, b) in enumerate(zip(before, after)):
            assert_contains(a, b, f'{path}[{i}]')
    else:
        assert before == after, (path, before, after)


@pytest.fixture(scope='module', params=['ideal', 'noisy'])
def before_after(request):
    before = json.loads((DATA / f'campaign_before_{request.param}.json').read_text())
    # the single module's `node` ran the nodes' default of then, the hysteresis preset; the
    # nodes' default is the threat controller now, so the comparison pins `node` to that preset
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(run, 'load_law_parts', lambda params_file: dataclasses.replace(
            load_law_parts(params_file), controller=ControllerConfig.preset('hysteresis')))
        result = run.run_campaign(CampaignSettings.from_dict(before['settings']))
    return before, result


def test_campaign_json_is_the_single_module_campaigns(before_after):
    before, result = before_after
    after = result.to_dict()
    assert before['encounters'], 'the fixture has encounters to compare'
    assert before['counterexamples'], 'and counterexamples'
    assert_contains(before, after)


def test_campaign_result_round_trips_through_json(before_after):
    _, result = before_after
    text = result.to_json()
    again = CampaignResult.from_json(text)
    assert again.to_json() == text
    assert again.settings == result.settings and again.law == result.law
    for a, b in zip(again.runs, result.runs):
        assert a.family == b.family and a.seeds == b.seeds
        assert set(a.results) == set(b.results)
        for name in b.results:
            assert (a.results[name].entered_anti_target.tolist()
                    == b.results[name].entered_anti_target.tolist())
