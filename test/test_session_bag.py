"""A bag recorded with the Jackal's accel_time_constant re-evaluates exactly.

The offline evaluate used to differentiate odometry speeds with the defaults (no low-pass) while
the node honoured ``accel_time_constant`` (config/jackal.yaml: 0.1 s): both now go through one
AvoidanceSession, which this test pins on a bag recorded from the DDS loop.
"""

import math

import pytest

from loom_avoid_ros.bag.data import RunData, run_parameters
from loom_avoid_ros.bag.evaluate import evaluate_run
from loom_avoid_ros.bag.read import open_bag
from loom_avoid_ros.bag.record import recorder_arguments
from loom_avoid_ros.core.scenario import dump_scenario, load_scenario, resolve_scenario
from loom_avoid_ros.launcher import ProcessGroup, node_parameters, write_params_file

pytestmark = [pytest.mark.ros, pytest.mark.slow]

TAU = 0.1  # [s] config/jackal.yaml


@pytest.fixture(scope='module')
def jackal_bag(tmp_path_factory):
    """A 6 s lockstep run of Paper Scenario 1 with accel_time_constant 0.1 s, recorded."""
    out = tmp_path_factory.mktemp('accel_tau')
    # the hysteresis preset (ControllerConfig.preset): its u_ca (eq. ca_control) weighs the
    # acceleration; the threat controller's escape steering does not use it
    short = load_scenario(resolve_scenario('paper_scenario_1')).with_changes(
        duration=6.0, controller={'engagement': 'hysteresis', 'engage_ttc': 8.0,
                                  'release_ttc': 16.0, 'release_hold': 1.0, 'side_rule': 'hold',
                                  'side_fade': 0.3, 'speed_policy': 'max'})
    scenario_file = dump_scenario(short, out / 'short.yaml')
    params = node_parameters(short, scenario_file.resolve(), expected_subscribers=2,
                             recorder_node='recorder',
                             summary_path=str(out / 'summary.json'))
    params['avoidance']['accel_time_constant'] = TAU
    params_file = write_params_file(out / 'params.yaml', params)
    ros_args = ['--ros-args', '--params-file', str(params_file)]
    with ProcessGroup() as group:
        group.start('recorder', 'recorder',
                    recorder_arguments(out / 'bag', params_file=params_file),
                    out / 'recorder.log')
        group.start('perception_emulator', 'perception_emulator', ros_args,
                    out / 'perception_emulator.log')
        group.start('avoidance', 'avoidance', ros_args, out / 'avoidance.log')
        group.start('sim', 'sim', ros_args, out / 'sim.log')
        status = group.wait('sim', 60.0 + 0.05 * short.steps)
        statuses = group.stop_all()
    assert status == 0 and statuses['recorder'] == 0, statuses
    return open_bag(out / 'bag'), short.steps


def test_evaluate_reruns_a_bag_recorded_with_accel_time_constant_exactly(jackal_bag):
    bag, steps = jackal_bag
    params = run_parameters(bag)
    assert params.accel_time_constant == TAU and params.lockstep  # read back from the bag
    result = evaluate_run(RunData(bag), params)
    gap = result.agreement
    assert gap['compared_steps'] == steps and gap['only_recorded'] == gap['only_recomputed'] == 0
    for key in ('omega', 'v', 'u_ca', 'u_tr'):
        assert gap[key]['max'] <= 1e-9, (key, gap[key])
    assert gap['engaged_mismatches'] == 0
    assert result.summary['engaged_time'] > 0  # the comparison covers avoidance


def test_the_acceleration_estimate_matters_on_that_bag(jackal_bag):
    """Evaluating the same bag with the raw difference (the old default) does not match."""
    bag, _ = jackal_bag
    raw = evaluate_run(RunData(bag), run_parameters(bag, overrides={'accel_time_constant': 0.0}))
    assert raw.agreement['omega']['max'] > 1e-6, raw.agreement['omega']
    assert math.isfinite(raw.agreement['omega']['max'])


def test_lockstep_bags_carry_the_debug_values_batched(jackal_bag):
    """One avoidance/debug message per command replaces u_ca, u_tr, engaged and target."""
    bag, steps = jackal_bag
    assert bag.has('/avoidance/debug') and not bag.has('/avoidance/u_ca')
    assert not bag.has('/avoidance/target') and not bag.has('/perception/los')
    run = RunData(bag)
    assert all(run.has(k) for k in ('u_ca', 'u_tr', 'engaged', 'target'))
    cmd = run.commands()
    for key in ('u_ca', 'u_tr', 'engaged'):
        assert run.debug(key)['value'].size == cmd['t_ns'].size
    target = run.target()
    result = evaluate_run(run, run_parameters(bag))
    by_stamp = dict(zip(result.columns['t_ns'].tolist(), result.columns['target_x'].tolist()))
    assert target['x'].size >= steps - 1
    assert [by_stamp[t] for t in target['t_ns'].tolist()[:steps]] == target['x'][:steps].tolist()


def test_a_recorder_told_to_record_less_delays_the_start_and_is_named(tmp_path):
    """recorder_node: step 0 waits for the recorder on every published loop topic; one that
    never subscribes to some (its own topic list) is named in a warning after startup_timeout
    and the run goes on (before that wait a late recorder lost the first commands)."""
    short = load_scenario(resolve_scenario('paper_scenario_1')).with_changes(duration=1.0)
    scenario_file = dump_scenario(short, tmp_path / 'short.yaml')
    params = node_parameters(short, scenario_file.resolve(), expected_subscribers=2,
                             recorder_node='recorder', summary_path=str(tmp_path / 's.json'))
    params['sim']['startup_timeout'] = 4.0
    params_file = write_params_file(tmp_path / 'params.yaml', params)
    ros_args = ['--ros-args', '--params-file', str(params_file)]
    topics = ['/clock', 'robot/pose', 'obstacle/pose', 'odom', 'ground_truth/range',
              'ground_truth/collision', 'perception', 'perception/frame']  # no commands
    with ProcessGroup() as group:
        group.start('recorder', 'recorder', recorder_arguments(tmp_path / 'bag', topics=topics),
                    tmp_path / 'recorder.log')
        for name in ('perception_emulator', 'avoidance', 'sim'):
            group.start(name, name, ros_args, tmp_path / f'{name}.log')
        status = group.wait('sim', 90.0)
        statuses = group.stop_all()
    assert status == 0 and statuses['recorder'] == 0, statuses
    log = (tmp_path / 'sim.log').read_text()
    assert ('recorder does not record /avoidance/debug, /avoidance/state, /cmd_vel; starting '
            'anyway') in log, log
    bag = open_bag(tmp_path / 'bag')
    assert '/cmd_vel' not in bag.topics
    assert bag.topics['/perception'].count == short.steps  # every frame, from the first
