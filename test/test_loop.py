"""The full loop over DDS: sim, perception_emulator and avoidance as separate processes."""

import os
from pathlib import Path

import numpy as np
import pytest
from rclpy.node import Node

from conftest import spin_until
from loom_avoid_ros.core import load_scenario, simulate
from loom_avoid_ros.core.scenario import builtin_scenarios
from loom_avoid_ros.demo import run_loop
from loom_avoid_ros.launcher import ProcessGroup, node_parameters, write_params_file

pytestmark = [pytest.mark.ros, pytest.mark.slow]
SHIPPED = builtin_scenarios()


def processes_mentioning(text):
    """PIDs of live processes whose command line contains ``text``."""
    found = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / 'cmdline').read_bytes().replace(b'\0', b' ').decode()
            except OSError:
                continue
            if text in cmdline and int(entry.name) != os.getpid():
                found.append(int(entry.name))
    return found


def loop_and_core(name, tmp_path):
    path = SHIPPED.get(name) or Path(name)
    out = tmp_path / path.stem
    summary = run_loop(str(path), out, trace=True)
    assert not processes_mentioning(str(out)), 'a node outlived the run'
    trace = np.load(out / 'trace.npz')
    core = simulate(load_scenario(path))
    return summary, trace, core


def assert_same_run(summary, trace, core):
    c = core.columns
    assert summary['missed_deadlines'] == 0 and summary['debug_complete']
    assert summary['steps'] == len(c['t'])
    # same engagement at every step, same commands, same trajectory
    np.testing.assert_array_equal(trace['debug_engaged'].astype(bool), c['engaged'])
    np.testing.assert_allclose(trace['v_cmd'], c['v_cmd'], rtol=0, atol=1e-9)
    np.testing.assert_allclose(trace['w_cmd'], c['w_cmd'], rtol=0, atol=1e-9)
    np.testing.assert_allclose(trace['debug_u_ca'], c['u_ca'], rtol=0, atol=1e-9)
    assert summary['rho_min'] == pytest.approx(core.summary['rho_min'], abs=1e-6)
    assert summary['engaged_time'] == pytest.approx(core.summary['engaged_time'], abs=1e-9)
    assert summary['engagements'] == core.summary['engagements']


@pytest.mark.parametrize('name', ['paper_scenario_1', 'paper_scenario_2'])
def test_loop_is_safe_and_matches_the_pure_core_simulation(name, tmp_path, record_property):
    summary, trace, core = loop_and_core(name, tmp_path)
    for key in ('rho_min', 'tau_min', 'engaged_time', 'real_time_factor', 'missed_deadlines'):
        record_property(key, summary[key])
    assert not summary['collided'] and not summary['entered_anti_target']
    assert_same_run(summary, trace, core)


# a pinned copy (the report rewrites config/counterexamples/): the hysteresis controller's
COUNTEREXAMPLE = Path(__file__).resolve().parents[1] / 'config' / 'known_limits' / \
    'cx_hysteresis_headon_s89314090.yaml'


def test_loop_matches_the_core_when_engaged_from_step_zero(tmp_path):
    # it starts engaged: step 0's measurement (stamped 0 s) must reach the controller (the
    # threat controller's case, harm_crossing_sideswipe, is in test_loop_threat.py)
    summary, trace, core = loop_and_core(str(COUNTEREXAMPLE), tmp_path)
    assert core.columns['engaged'][0]
    assert_same_run(summary, trace, core)
    assert summary['collided'] == core.summary['collided']


def test_a_noisy_run_gives_the_cores_commands(tmp_path):
    # the noisy scenario: seeded noise, 60 ms delay and dropouts all go through DDS, and the
    # run is the pure core's (deterministic) run step for step, so two runs are identical
    summary, trace, core = loop_and_core('paper_scenario_1_noisy', tmp_path)
    assert core.scenario.perception.delay > 0.0 and core.scenario.perception.dropout > 0.0
    assert_same_run(summary, trace, core)
    np.testing.assert_allclose(trace['robot_x'], core.columns['robot_x'], rtol=0, atol=1e-9)
    assert np.count_nonzero(trace['debug_engaged']) > 0


@pytest.mark.parametrize('name, perception', [
    ('paper_scenario_1', '/perception'), ('crowd_crossing', '/perception/multi')])
def test_avoidance_process_subscribes_to_no_obstacle_or_ground_truth_topic(ros, tmp_path, name,
                                                                          perception):
    # crowd_crossing: 3 obstacles, their measurements by id on perception/multi (JointState)
    context, executor = ros
    scenario = load_scenario(SHIPPED[name])
    params = write_params_file(tmp_path / 'params.yaml',
                               node_parameters(scenario, SHIPPED[name]))
    probe = Node('graph_probe', context=context)
    executor.add_node(probe)
    with ProcessGroup() as group:
        group.start('avoidance', 'avoidance', ['--ros-args', '--params-file', str(params)],
                    tmp_path / 'avoidance.log')

        def subscriptions():
            if 'avoidance' not in probe.get_node_names():
                return {}
            return dict(probe.get_subscriber_names_and_types_by_node('avoidance', '/'))

        spin_until(executor, lambda: '/perception/frame' in subscriptions(), 20)
        topics = subscriptions()
    # (rclpy adds /parameter_events only when the node uses parameter event handlers)
    assert set(topics) - {'/parameter_events'} == {
        perception, '/perception/frame', '/odom', '/estop', '/clock'}, topics
    assert topics['/odom'] == ['nav_msgs/msg/Odometry']
    assert not any('obstacle' in t or 'ground_truth' in t for t in topics), topics
    assert not processes_mentioning(str(params))


def start_demo(out):
    # In real time (20 s of wall clock), so the signal the tests send arrives mid-run: in
    # lockstep the whole run takes 2-4 s and may be over before a loaded test sends it. (The
    # swallowed Ctrl-C seen under load was the launcher's: ProcessGroup, tested below.)
    import subprocess
    import sys
    return subprocess.Popen([sys.executable, '-m', 'loom_avoid_ros', 'demo', '--scenario',
                             'paper_scenario_1', '--realtime', '1', '--out', str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(condition, timeout):
    import time
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f'not within {timeout} s: {condition}')
        time.sleep(0.05)  # polling /proc with a deadline; no ROS discovery involved


def node_pids(out):
    return [p for p in processes_mentioning(str(out / 'params.yaml'))]


def test_ctrl_c_stops_every_process_the_demo_started(tmp_path):
    import signal
    demo = start_demo(tmp_path)
    try:
        wait_for(lambda: len(node_pids(tmp_path)) >= 3, 60)
        demo.send_signal(signal.SIGINT)
        _, err = demo.communicate(timeout=30)
    finally:
        demo.kill()
    assert demo.returncode == 130, err
    assert 'interrupted' in err and 'Traceback' not in err
    wait_for(lambda: not node_pids(tmp_path), 10)


def test_a_signal_inside_a_process_group_is_raised_where_it_is_safe():
    # A KeyboardInterrupt raised by the signal handler itself is lost when the signal lands in
    # a fork handler (subprocess starting a node): the group only notes the signal and raises
    # at start(), wait() or the block's end, after stopping its processes.
    import signal
    from loom_avoid_ros.launcher import ProcessGroup
    before = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    for sig in (signal.SIGINT, signal.SIGTERM):
        reached = False
        with pytest.raises(KeyboardInterrupt):
            with ProcessGroup():
                signal.raise_signal(sig)
                reached = True   # the signal did not interrupt the block here
        assert reached
        assert {s: signal.getsignal(s) for s in before} == before


@pytest.mark.ros
def test_the_exit_flush_waits_for_the_readers_acknowledgement(ros):
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from loom_avoid_ros.nodes.common import LOCKSTEP_DEPTH, flush_publishers, latched_qos
    from conftest import spin_until

    context, executor = ros
    writer = Node('writer', context=context)
    reader = Node('reader', context=context)
    received = []
    pub = writer.create_publisher(Float64, 'flushed', latched_qos(LOCKSTEP_DEPTH))
    reader.create_subscription(Float64, 'flushed', lambda m: received.append(m.data),
                               latched_qos(LOCKSTEP_DEPTH))
    executor.add_node(reader)
    spin_until(executor, lambda: pub.get_subscription_count() == 1, 30)
    for k in range(50):
        pub.publish(Float64(data=float(k)))
    assert flush_publishers(writer.publishers, 10.0)   # the reader acknowledged all 50
    spin_until(executor, lambda: len(received) == 50, 30)
    assert received == [float(k) for k in range(50)]
    assert not flush_publishers(writer.publishers, 0.0)   # no time left: not known
    assert not flush_publishers([pub], 10.0, stopped=lambda: True)   # a stop ends it
    writer.destroy_node()
    reader.destroy_node()


def test_a_node_dying_stops_the_demo_with_one_error_line(tmp_path):
    import os
    import signal
    demo = start_demo(tmp_path)
    try:
        def avoidance_pid():
            pids = [p for p in node_pids(tmp_path)
                    if b'nodes.avoidance' in Path(f'/proc/{p}/cmdline').read_bytes()]
            return pids[0] if pids else None

        wait_for(lambda: avoidance_pid() is not None and (tmp_path / 'sim.log').exists(), 60)
        os.kill(avoidance_pid(), signal.SIGKILL)
        _, err = demo.communicate(timeout=60)
    finally:
        demo.kill()
    assert demo.returncode == 2, err
    assert err.startswith('error: avoidance exited early') and 'Traceback' not in err, err
    wait_for(lambda: not node_pids(tmp_path), 10)
