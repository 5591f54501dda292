"""Safety campaign: sampling, JSON, counterexample files that replay, the report."""

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import KnownLimitError, known_limit
from test_closed_loop import caught_fleeing
from loom_avoid_ros import campaign
from loom_avoid_ros.campaign import cli, sampling
from loom_avoid_ros.campaign.settings import (CampaignSettings, controller_configs,
                                             controller_dict, load_law_parts)
from loom_avoid_ros.core import ControllerConfig, LoomAvoidError, load_scenario, simulate
from loom_avoid_ros.core.batch import run_spec, simulate_batch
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
        # the ideal-actuator re-check (500 Hz) is covered by test_campaign_results.py and
        # test_campaign_workers.py; here it would be most of the fixture's time
        '--no-ideal-check', '--json', str(out / 'c.json'), '--png', str(out / 'png')])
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
            s = sampling.sample_encounter(family, seed, settings, law.params)
            assert s == sampling.sample_encounter(family, seed, settings, law.params)
            low = 0.6 if family == 'overtaking' else 0.1
            assert low - 1e-12 <= s.speed <= v_o_max + 1e-12
            assert lo - 1e-9 <= abs(math.degrees(s.angle)) <= hi + 1e-9
            if family in campaign.HARMLESS_FAMILIES:
                m_lo, m_hi = sampling.MISS_RANGES[family]
                assert m_lo <= abs(s.miss) <= m_hi   # the guard never raises the paper's
            else:
                assert abs(s.miss) <= 1.0
            if family == 'passing':
                assert s.angle in (0.0, math.pi)
            assert 3.0 <= s.t_conflict <= 0.75 * settings.duration
            if family != 'pursuit' and family != 'random':
                start = sampling.encounter_mapping_for(family, seed, settings,
                                                       law)['obstacle']['start']
                at_least = (min(2.5, abs(s.miss)) if family in campaign.HARMLESS_FAMILIES
                            else 2.5)
                assert math.hypot(start['x'], start['y']) >= at_least - 1e-9
    assert len(seen) == 150 * len(FAMILIES)


def test_harmless_families_stay_outside_t_without_avoidance():
    # By construction (core.encounters): a straight relative path with closest approach
    # >= 0.8 m at <= 2.4 m/s peaks at loom 1.5 1/s < 1/tau_safe = 2 1/s. Checked here on the
    # sampled encounters; docs/safety.md reports the rate on the report's 2,000 per family.
    settings = CampaignSettings(n=120, duration=20.0)
    law = load_law_parts(None)
    for family in campaign.HARMLESS_FAMILIES:
        seeds = [sampling.encounter_seed(3, family, i) for i in range(settings.n)]
        none = run_spec(sampling.build_spec(family, seeds, settings, law), avoidance=False)
        assert not none.entered_anti_target.any(), family
        assert none.min_margin.min() > 0.1, family
        assert none.max_tracking_error.max() <= sampling.TRACKING_LAG, family
        miss = np.array([abs(sampling.sample_encounter(family, s, settings, law.params).miss)
                         for s in seeds])
        # The closest approach is the aim offset, up to the robot's lag behind its target.
        assert np.all(np.abs(none.rho_min - miss) <= sampling.TRACKING_LAG), family


def test_harmless_miss_tightens_the_sampling_where_the_gains_need_it():
    law = load_law_parts(None)
    settings = CampaignSettings()
    # tau_safe 2 s: a 2 m/s obstacle head-on needs 1.25 * 2.4 * 2 / 2 = 3 m, beyond the sweep.
    slow_camera = law.params.replace(tau_safe=2.0)
    seed = next(s for s in (sampling.encounter_seed(1, 'passing', i) for i in range(200))
                if sampling.sample_encounter('passing', s, settings, law.params).angle
                == math.pi and sampling.sample_encounter(
                    'passing', s, settings, law.params).speed > 1.9)
    s = sampling.sample_encounter('passing', seed, settings, slow_camera)
    w = s.speed + settings.mission_speed
    assert abs(s.miss) == pytest.approx(1.25 * 0.5 * w * 2.0)
    assert abs(s.miss) > sampling.MISS_RANGES['passing'][1]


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
    law = load_law_parts(None)
    for e in doc['encounters']:
        swept = sampling.sample_encounter(e['family'], e['seed'], settings, law.params)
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
    # one family of the two again: an encounter depends on (seed, family, index) only, so
    # it is the same encounter with the same results whatever else the campaign runs
    doc, _ = small
    args = parse(cli.configure_campaign, [
        '--family', 'pursuit', '--n', '5', '--seed', '7', '--duration', '12',
        '--no-ideal-check', '--json', str(tmp_path / 'again.json')])
    assert cli.run_campaign(args) == 0
    again = json.loads((tmp_path / 'again.json').read_text())
    pursuit = [e for e in doc['encounters'] if e['family'] == 'pursuit']
    assert len(pursuit) == 5 and again['encounters'] == pursuit
    assert again['by_family']['pursuit'] == doc['by_family']['pursuit']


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


def test_report_renders_from_saved_results(small, tmp_path, monkeypatch):
    doc, out = small
    from loom_avoid_ros.campaign import camera_section

    def one_per_family(families, n, seed, duration, columns, ideal, workers):
        # the camera campaign's records, as run_campaign gives them (test_camera_ideal.py runs
        # it); faked here so the report's test stays fast
        cell = {'collided': False, 'entered': False, 'rho_min': 1.0, 'unseen': False}
        assert n == 1 and ideal and seed == 1
        return [{'family': f, 'index': 0, 'seed': 0, 'none': dict(cell),
                 **{c: dict(cell) for c in columns}} for f in families]

    monkeypatch.setattr(camera_section, 'run_campaign', one_per_family)
    args = parse(cli.configure_report, [
        '--from-json', str(out / 'c.json'), '--out', str(tmp_path / 'safety.md'),
        '--figures', str(tmp_path / 'figures'),
        '--counterexamples', str(tmp_path / 'cx'), '--camera-n', '1'])
    assert cli.run_report(args) == 0
    text = (tmp_path / 'safety.md').read_text()
    for heading in ('## In short', '## Results', '## Counterexamples',
                    '## What this means when you choose gains for your robot',
                    '## Through a monocular camera: field of view'):
        assert heading in text
    # the camera section: one row per family (n = 1) and every field of view
    assert '| head-on | 1 |' in text and '| all but pursuit | 7 |' in text
    assert '| 120 coll. / harm [%] |' in text and '| ring 360 coll. / harm [%] |' in text
    assert '(figures/headline.png)' in text
    written = sorted((tmp_path / 'cx').glob('cx_*.yaml'))
    assert 1 <= len(written) <= 8
    assert all(p.name in text for p in written)
    summary = json.loads((tmp_path / 'figures' / 'safety_summary.json').read_text())
    assert summary['counterexample_count'] == len(doc['counterexamples'])


# Known limits found by the campaign (docs/safety.md): the shipped counterexamples still fail.
# pinned copies: the report rewrites config/counterexamples/
CX = Path(__file__).resolve().parents[1] / 'config' / 'known_limits'


@pytest.mark.xfail(strict=True, raises=KnownLimitError, reason=(
    'known limit (report seed 1, encounter seed 600034329): an obstacle overtaking from '
    'straight behind at 1.31 m/s; the theorem applies (outside A, constant speed). The node '
    'controller engages at t = 0 but keeps the heading straight away from it (|psi - lambda| = '
    'pi is the safest state for the law: Delta_t = 0, alpha_0 faded), runs at V_r,max = 0.5 '
    'm/s and is caught: rho_min 0.006 m, T entered at 2.90 s; the same with ideal actuators. '
    'The reference avoids it by turning aside.'))
def test_node_controller_escapes_an_obstacle_overtaking_from_behind():
    result = simulate(load_scenario(CX / 'cx_hysteresis_overtaking_s600034329.yaml'))
    summary, c = result.summary, result.columns
    # the limit, pinned: inside the assumptions, engaged from the start, caught by 3 s
    assert summary['theorem_applies'], summary['theorem_violations']
    assert c['engaged'][0] and summary['rho_min'] < 0.01, summary
    t_hit, rel = caught_fleeing(result)     # caught running straight away, |psi - lambda| = pi
    assert 2.5 < t_hit < 3.2 and rel > 3.0, (t_hit, rel)
    known_limit(not summary['entered_anti_target'], summary)


@pytest.mark.xfail(strict=True, raises=KnownLimitError, reason=(
    'known limit (report seed 1, encounter seed 312880956): the law as printed against a '
    'pursuer at 0.28 m/s, slower than V_r,max = 0.5 m/s but faster than V_r,min = 0.2 m/s. '
    "It breaks none of the theorem's stated assumptions (Assumptions 1-4 over the whole run, "
    'eqs. omega, kgain, track_bound, accel_bound, start outside A: test_paper_reading.py). The '
    'paper leaves the speed to the tracking law, which holds V_r,min for 72 % of the run while '
    'pushed off the path; fleeing straight away (|psi - lambda| ~ pi) the law has no authority '
    'left and the robot enters A at 15.52 s closing slowly (loom -0.157 1/s, TTC 6.4 s), then '
    'T at 15.56 s (rho_min 8e-6 m). It never is in the conflict region Omega_A as printed '
    '(x1 <= -beta/gamma = -1.0 1/s), the only set on which the proof shows V-dot >= 0, and '
    'that printed Omega_A does not enclose A (core/regions.py): a gap in the theorem, not an '
    'assumption the encounter breaks. With no avoidance at all the robot tracks at 0.4 m/s '
    'and stays out of T (rho_min 0.61 m).'))
def test_law_as_printed_escapes_a_pursuer_slower_than_the_robot():
    scenario = load_scenario(CX / 'cx_paper_pursuit_s312880956.yaml')
    result = simulate(scenario)
    summary, c = result.summary, result.columns
    # the limit, pinned: inside the assumptions, held at V_r,min, caught; safe without the law
    assert summary['theorem_applies'], summary['theorem_violations']
    assert np.mean(np.abs(c['robot_v'] - scenario.params.v_r_min) < 1e-6) > 0.6
    assert summary['rho_min'] < 1e-3, summary
    alone = simulate(scenario, avoidance=False).summary
    assert not alone['entered_anti_target'] and alone['rho_min'] > 0.5, alone
    known_limit(not summary['entered_anti_target'], summary)


@pytest.fixture(scope='module')
def harmless(tmp_path_factory):
    out = tmp_path_factory.mktemp('harmless')
    args = parse(cli.configure_campaign, [
        '--family', 'near-miss,passing,head-on', '--n', '6', '--seed', '4', '--duration', '14',
        '--no-ideal-check', '--json', str(out / 'c.json')])
    assert cli.run_campaign(args) == 0
    return json.loads((out / 'c.json').read_text()), out


def test_harm_is_t_entry_where_no_avoidance_stays_out(harmless):
    doc, _ = harmless
    hysteresis = doc['controller_configs']['hysteresis']['config']
    assert hysteresis == controller_dict(ControllerConfig.preset('hysteresis'))
    assert {k: hysteresis[k] for k in (
        'engagement', 'engage_ttc', 'release_ttc', 'release_hold', 'side_rule', 'side_fade',
        'speed_policy', 'turn_rate_limit', 'perception_timeout', 'odometry_timeout')} == {
        'engagement': 'hysteresis', 'engage_ttc': 8.0, 'release_ttc': 16.0,
        'release_hold': 1.0, 'side_rule': 'hold', 'side_fade': 0.3, 'speed_policy': 'max',
        'turn_rate_limit': 4.0, 'perception_timeout': 0.3, 'odometry_timeout': 0.3}
    for family in ('near-miss', 'passing', 'head-on'):
        recs = [e for e in doc['encounters'] if e['family'] == family]
        safe = [not e['results']['none']['anti_target'] for e in recs]
        if family != 'head-on':
            assert all(safe), family   # harmless by construction
        for name, agg in doc['by_family'][family].items():
            entered = [e['results'][name]['anti_target'] for e in recs]
            k = sum(s and t for s, t in zip(safe, entered))
            assert agg['harm_n'] == k and agg['none_safe_n'] == sum(safe), (family, name)
            assert agg['harm_rate'] == pytest.approx(k / len(recs))
            lo, hi = agg['harm_ci95']
            assert lo <= agg['harm_rate'] <= hi
            dev = agg['deviation']
            assert dev['none_safe']['n'] + dev['none_unsafe']['n'] == len(recs)
            errors = [e['results'][name]['max_tracking_error'] for e, s in zip(recs, safe) if s]
            assert dev['none_safe']['max'] == pytest.approx(max(errors), rel=1e-5)
    assert doc['controllers']['none']['harm_n'] == 0
    assert doc['controllers']['reference']['harm_n'] == 0   # never worse than no avoidance


def test_report_shows_harm_and_the_new_families(harmless, tmp_path):
    _, out = harmless
    args = parse(cli.configure_report, [
        '--from-json', str(out / 'c.json'), '--out', str(tmp_path / 'safety.md'),
        '--figures', str(tmp_path / 'figures'), '--counterexamples', str(tmp_path / 'cx'),
        '--camera-n', '0'])
    assert cli.run_report(args) == 0
    text = (tmp_path / 'safety.md').read_text()
    assert 'Avoidance can cause the conflict (harm)' in text
    assert 'monocular camera' not in text
    assert '### Harm: what the avoidance itself causes' in text
    assert 'harm [95 % CI] (count)' in text
    assert '**Harmless families.**' in text and '*the hysteresis controller*' in text
    for family in ('near-miss', 'passing'):
        assert f'| {family} | hysteresis controller (fixed) |' in text
    readme = (tmp_path / 'figures' / 'readme_table.md').read_text()
    assert readme.splitlines()[-1].startswith('| harm: enters T where no avoidance stays out')
