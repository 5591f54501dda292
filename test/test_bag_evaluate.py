"""evaluate: the offline re-run on the committed bags reproduces the recorded run."""

import json
from pathlib import Path

import pytest

from loom_avoid_ros.cli import main
from loom_avoid_ros.bag.data import RunData, run_parameters
from loom_avoid_ros.bag.evaluate import compare_summaries, evaluate_run
from loom_avoid_ros.bag.read import open_bag
from loom_avoid_ros.core.errors import BagError, ParameterError
from loom_avoid_ros.core.metrics import SUMMARY_KEYS

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / 'bags'
SCENARIOS = ['paper_scenario_1', 'paper_scenario_2']


@pytest.fixture(scope='module')
def bags():
    return {name: open_bag(BAGS / name) for name in SCENARIOS}


@pytest.mark.parametrize('name', SCENARIOS)
def test_evaluate_reproduces_the_recorded_summary_and_commands(bags, name):
    recorded = json.loads((BAGS / f'{name}.summary.json').read_text())
    bag = bags[name]
    params = run_parameters(bag)
    assert params.scenario == name and params.lockstep
    result = evaluate_run(RunData(bag), params)
    assert result.steps == recorded['steps'] == 1000
    assert compare_summaries(result.summary, recorded) == []
    assert compare_summaries(result.recorded_summary, recorded) == []
    assert set(SUMMARY_KEYS) <= set(result.summary)
    gap = result.agreement
    assert gap['compared_steps'] == 1000 and gap['only_recorded'] == gap['only_recomputed'] == 0
    # same inputs, same code: bit-identical commands and debug outputs
    for key in ('omega', 'v', 'u_ca', 'u_tr'):
        assert gap[key]['max'] == 0.0, (key, gap[key])
    assert gap['engaged_mismatches'] == 0
    assert result.frames == 1000 and result.measurements == 1000 and not result.rejected
    assert recorded['engaged_time'] > 0  # the comparison covers avoidance, not only tracking


def test_evaluate_really_recomputes_with_overridden_parameters(bags):
    bag = bags['paper_scenario_1']
    baseline = evaluate_run(RunData(bag), run_parameters(bag))
    late = evaluate_run(RunData(bag), run_parameters(bag, overrides={'engagement': 'conflict'}))
    # the conflict-region rule engages later and less on the same recorded motion...
    assert late.summary['engaged_time'] < baseline.summary['engaged_time']
    assert late.agreement['omega']['max'] > 0.1
    assert late.agreement['engaged_mismatches'] > 0
    # ...while what describes the recorded motion does not change (open loop)
    for key in ('rho_min', 'tau_min', 'max_tracking_error', 'sim_duration'):
        assert late.summary[key] == baseline.summary[key]


def test_evaluate_takes_a_params_file_over_the_bag(bags, tmp_path):
    params = tmp_path / 'p.yaml'
    params.write_text('avoidance:\n  ros__parameters:\n    turn_rate_limit: 2.0\n'
                      'perception_emulator:\n  ros__parameters:\n    los_noise_std: 0.05\n')
    p = run_parameters(bags['paper_scenario_1'], params)
    assert p.controller.turn_rate_limit == 2.0 and p.camera.los_noise_std == 0.05
    bag_only = run_parameters(bags['paper_scenario_1'])
    assert p.controller.engage_ttc == bag_only.controller.engage_ttc  # the rest from the bag
    result = evaluate_run(RunData(bags['paper_scenario_1']), p)
    assert max(abs(result.columns['omega'])) <= 2.0 + 1e-12
    plain = tmp_path / 'plain.yaml'
    plain.write_text('engage_ttc: 6.5\nseed: 7\n')
    p = run_parameters(bags['paper_scenario_1'], plain)
    assert p.controller.engage_ttc == 6.5 and p.seed == 7


def test_bad_overrides_are_one_clear_error(bags):
    with pytest.raises(ParameterError, match='no_such_gain'):
        run_parameters(bags['paper_scenario_1'], overrides={'no_such_gain': 1.0})
    with pytest.raises(ParameterError, match='engage_ttc'):
        run_parameters(bags['paper_scenario_1'], overrides={'engage_ttc': -1.0})


def test_evaluate_command_prints_the_metrics_and_writes_json(tmp_path, capsys):
    out = tmp_path / 'eval.json'
    assert main(['evaluate', str(BAGS / 'paper_scenario_2'), '--json', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'rho_min' in text and 're-run' in text and 'recorded' in text
    assert '|d omega|  max 0 rad/s' in text and 'x real time' in text
    data = json.loads(out.read_text())
    recorded = json.loads((BAGS / 'paper_scenario_2.summary.json').read_text())
    assert compare_summaries(data['summary'], recorded) == []
    assert data['timing']['real_time_factor'] > 1.0
    assert data['real_time_factor'] == data['timing']['real_time_factor']
    assert data['duration'] == pytest.approx(recorded['sim_duration'])
    assert data['closed_cleanly'] is True


def test_evaluate_without_run_parameters_asks_for_them(tmp_path):
    from loom_avoid_ros.bag.record import BagWriter

    with BagWriter(tmp_path / 'bare'):
        pass
    with pytest.raises(BagError, match='--params'):
        run_parameters(open_bag(tmp_path / 'bare'))


def test_timer_mode_and_latest_pairing_give_the_same_commands_on_a_lockstep_bag(bags):
    """Steps at the recorded command stamps (a robot's timer-driven node) and 'latest' pose
    pairing (unsynchronised trackers) reduce to the lockstep rules on a lockstep recording."""
    bag = bags['paper_scenario_1']
    for overrides in ({'lockstep': False}, {'pairing': 'latest'},
                      {'lockstep': False, 'pairing': 'latest'}):
        result = evaluate_run(RunData(bag), run_parameters(bag, overrides=overrides))
        assert result.agreement['compared_steps'] == 1000, overrides
        assert result.agreement['omega']['max'] == 0.0, overrides
        assert result.agreement['v']['max'] == 0.0, overrides


def test_pose_only_trackers_get_velocities_from_successive_poses(bags, tmp_path):
    """A bag whose trackers publish PoseStamped (libsurvive-like): the emulator's estimator."""
    from rosbags.typesys.stores.ros2_jazzy import (geometry_msgs__msg__PoseStamped as PoseStamped)

    from loom_avoid_ros.bag.record import BagWriter
    from loom_avoid_ros.bag.schema import jazzy_typestore

    store = jazzy_typestore()
    src = bags['paper_scenario_1']
    with BagWriter(tmp_path / 'poses', custom_data=src.custom_data) as w:
        for name, topic in src.topics.items():
            pose = name in ('/robot/pose', '/obstacle/pose')
            channel = w.add_topic(name, 'geometry_msgs/msg/PoseStamped' if pose
                                  else topic.msgtype, topic.offered_qos)
            times, datas = src.raw(name)
            for t, data in zip(times, datas):
                if pose:
                    m = store.deserialize_cdr(data, topic.msgtype)
                    data = store.serialize_cdr(PoseStamped(header=m.header, pose=m.pose.pose),
                                               'geometry_msgs/msg/PoseStamped')
                w.write(channel, t, data)
    bag = open_bag(tmp_path / 'poses')
    assert bag.topics['/robot/pose'].msgtype == 'geometry_msgs/msg/PoseStamped'
    result = evaluate_run(RunData(bag), run_parameters(bag))
    assert result.frames == 999  # the first pose of each stream has no velocity yet
    recorded = json.loads((BAGS / 'paper_scenario_1.summary.json').read_text())
    # Only perception changed: the tracking command, which never sees it, is bit-identical...
    assert result.agreement['u_tr']['max'] == 0.0
    # ...and the recorded motion is the same (open loop), while the low-passed velocity
    # estimate lags the obstacle's start: engagement changes (measured: one engagement of 3.9 s
    # instead of two of 5.1 s in total).
    assert result.summary['rho_min'] == recorded['rho_min']
    assert 2.0 < result.summary['engaged_time'] < recorded['engaged_time']
    assert result.agreement['engaged_mismatches'] > 0
