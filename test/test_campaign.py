"""Safety campaign: sampling, JSON, counterexample files that replay, the report."""

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from loom_avoid_ros import campaign
from loom_avoid_ros.campaign import cli, sampling
from loom_avoid_ros.campaign.settings import CampaignSettings, controller_configs, load_law_parts
from loom_avoid_ros.core import LoomAvoidError, load_scenario, simulate
from loom_avoid_ros.core.batch import simulate_batch
from loom_avoid_ros.core.encounters import FAMILIES
from loom_avoid_ros.launcher import node_parameters

RESULT_KEYS = ('rho_min', 'tau_min', 'anti_target', 'collided', 'max_tracking_error',
               'rejoin_time', 'theorem_applies')


def parse(configure, argv):
    parser = argparse.ArgumentParser()
    configure(parser)
    return parser.parse_args(argv)


@pytest.fixture(scope='module')
def small(tmp_path_factory):
    out = tmp_path_factory.mktemp('campaign')
    args = parse(cli.configure_campaign, [
        '--family', 'head-on,pursuit', '--n', '5', '--seed', '7', '--duration', '12',
        '--json', str(out / 'c.json'), '--png', str(out / 'png')])
    assert cli.run_campaign(args) == 0
    return json.loads((out / 'c.json').read_text()), out


def test_families_are_the_cores_and_the_command_line_does_not_import_numpy():
    assert campaign.FAMILIES == FAMILIES
    code = ('import sys, loom_avoid_ros.campaign.cli; '
            'print("numpy" in sys.modules, "matplotlib" in sys.modules)')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == 'False False'
    help_run = subprocess.run([sys.executable, '-m', 'loom_avoid_ros', 'report', '--help'],
                              capture_output=True, text=True, check=True)
    assert '--from-json' in help_run.stdout


def test_encounters_are_sampled_within_the_sweep_from_their_own_seed():
    settings = CampaignSettings()
    law = load_law_parts(None)
    v_o_max = law.params.v_o_max
    seen = set()
    for family in FAMILIES:
        lo, hi = sampling.ANGLE_RANGES[family]
        for i in range(150):
            seed = sampling.encounter_seed(1, family, i)
            assert seed == sampling.encounter_seed(1, family, i)
            seen.add(seed)
            s = sampling.sample_encounter(family, seed, settings, v_o_max)
            assert s == sampling.sample_encounter(family, seed, settings, v_o_max)
            low = 0.6 if family == 'overtaking' else 0.1
            assert low - 1e-12 <= s.speed <= v_o_max + 1e-12
            assert lo - 1e-9 <= abs(math.degrees(s.angle)) <= hi + 1e-9
            assert abs(s.miss) <= 1.0
            assert 3.0 <= s.t_conflict <= 0.75 * settings.duration
            if family in ('head-on', 'crossing', 'overtaking', 'zig-zag'):
                start = sampling.encounter_mapping_for(family, seed, settings,
                                                       law)['obstacle']['start']
                assert math.hypot(start['x'], start['y']) >= 2.5 - 1e-9
    assert len(seen) == 150 * len(FAMILIES)


def test_settings_are_validated():
    with pytest.raises(LoomAvoidError):
        CampaignSettings(families=('sideways',))
    with pytest.raises(LoomAvoidError):
        CampaignSettings(controllers=('psychic',))
    with pytest.raises(LoomAvoidError):
        CampaignSettings(n=0)


def test_campaign_json_has_rates_quantiles_and_seeds(small):
    doc, out = small
    assert doc['seed'] == 7 and doc['n_per_family'] == 5
    for name in campaign.CONTROLLERS:
        agg = doc['controllers'][name]
        assert agg['n'] == 10
        assert 0.0 <= agg['collision_rate'] <= agg['anti_target_rate'] <= 1.0
        assert agg['rho_min']['p1'] <= agg['rho_min']['p5'] <= agg['rho_min']['p50']
    assert len(doc['encounters']) == 10
    settings = CampaignSettings(seed=7, n=5, duration=12.0)
    for e in doc['encounters']:
        swept = sampling.sample_encounter(e['family'], e['seed'], settings, 2.0)
        assert e['speed'] == pytest.approx(swept.speed, rel=1e-5)
        assert set(e['results']) == set(campaign.CONTROLLERS)
        for r in e['results'].values():
            assert set(RESULT_KEYS) <= set(r)
    for name in ('headline', 'collision_vs_speed', 'collision_vs_angle', 'rho_min'):
        assert (out / 'png' / f'{name}.png').stat().st_size > 10000


def test_full_information_reference_is_never_worse_per_encounter(small):
    doc, _ = small
    for e in doc['encounters']:
        ref, none = e['results']['reference'], e['results']['none']
        assert ref['collided'] <= none['collided']
        assert ref['anti_target'] <= none['anti_target']
        if none['collided']:
            assert ref['rho_min'] >= none['rho_min']


def test_campaign_is_deterministic_for_a_seed(small, tmp_path):
    doc, _ = small
    args = parse(cli.configure_campaign, [
        '--family', 'head-on,pursuit', '--n', '5', '--seed', '7', '--duration', '12',
        '--no-ideal-check', '--json', str(tmp_path / 'again.json')])
    assert cli.run_campaign(args) == 0
    again = json.loads((tmp_path / 'again.json').read_text())
    assert again['encounters'] == doc['encounters']
    assert again['controllers'] == doc['controllers']


def test_counterexamples_replay_through_the_pure_core_sim_with_the_same_outcome(small):
    doc, _ = small
    cxs = doc['counterexamples']
    assert cxs, 'seed 7 has fast pursuers: expected counterexamples'
    configs = controller_configs(load_law_parts(None).controller)
    for cx in {c['controller']: c for c in cxs}.values():   # one per controller
        scenario = load_scenario(cx['file'])
        assert scenario.controller == configs[cx['controller']]
        summary = simulate(scenario).summary
        assert summary['entered_anti_target']
        assert summary['collided'] == cx['collided']
        assert summary['rho_min'] == pytest.approx(cx['rho_min'], rel=1e-5, abs=1e-9)
        assert bool(simulate_batch([scenario]).theorem_applies[0])
        # The ROS loop accepts it: the demo turns it into node parameters.
        params = node_parameters(scenario, cx['file'])
        assert params['avoidance']['engagement'] == scenario.controller.engagement.value


def test_report_renders_from_saved_results(small, tmp_path):
    doc, out = small
    args = parse(cli.configure_report, [
        '--from-json', str(out / 'c.json'), '--out', str(tmp_path / 'safety.md'),
        '--figures', str(tmp_path / 'figures'),
        '--counterexamples', str(tmp_path / 'cx')])
    assert cli.run_report(args) == 0
    text = (tmp_path / 'safety.md').read_text()
    for heading in ('## In short', '## Results', '## Counterexamples',
                    '## What this means when you choose gains for your robot'):
        assert heading in text
    assert '(figures/headline.png)' in text
    written = sorted((tmp_path / 'cx').glob('cx_*.yaml'))
    assert 1 <= len(written) <= 8
    assert all(p.name in text for p in written)
    summary = json.loads((tmp_path / 'figures' / 'safety_summary.json').read_text())
    assert summary['counterexample_count'] == len(doc['counterexamples'])


# Known limits found by the campaign (docs/safety.md): the shipped counterexamples still fail.
CX = Path(__file__).resolve().parents[1] / 'config' / 'counterexamples'


@pytest.mark.xfail(strict=True, reason=(
    'known limit (report seed 1, encounter seed 600034329): an obstacle overtaking from '
    'straight behind at 1.31 m/s; the theorem applies (outside A, constant speed). The node '
    'controller engages at t = 0 but keeps the heading straight away from it (|psi - lambda| = '
    'pi is the safest state for the law: Delta_t = 0, alpha_0 faded), runs at V_r,max = 0.5 '
    'm/s and is caught: rho_min 0.006 m, T entered at 2.90 s; the same with ideal actuators. '
    'The reference avoids it by turning aside.'))
def test_node_controller_escapes_an_obstacle_overtaking_from_behind():
    summary = simulate(load_scenario(CX / 'cx_node_overtaking_s600034329.yaml')).summary
    assert not summary['entered_anti_target'], summary


@pytest.mark.xfail(strict=True, reason=(
    'known limit (report seed 1, encounter seed 312880956): the law as printed against a '
    'pursuer at 0.28 m/s, slower than V_r,max = 0.5 m/s; the theorem applies. The paper leaves '
    'the speed to the tracking law, which holds V_r,min = 0.2 m/s for 95 % of the run while '
    'pushed off the path, so the slower pursuer catches the robot: rho_min 8e-6 m at 15.6 s. '
    'With no avoidance at all the robot tracks at 0.4 m/s and stays out of T (rho_min 0.61 m).'))
def test_law_as_printed_escapes_a_pursuer_slower_than_the_robot():
    summary = simulate(load_scenario(CX / 'cx_paper_pursuit_s312880956.yaml')).summary
    assert not summary['entered_anti_target'], summary
