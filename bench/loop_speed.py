"""Speed of the ROS loop: lockstep real-time factor, and pose-in to cmd_vel-out latency.

Usage: .venv/bin/python bench/loop_speed.py [--rtf-only | --latency-only] [--duration S]
       [--executor single_threaded|events|both] [--rounds N] [--rt]

1. Real-time factor of the lockstep loop (sim + perception_emulator + avoidance processes) on
   a 30 s version of the paper's Scenario 1 at 50 Hz (target >= 20x), with each executor;
   bench/lockstep_floor.py gives the ceiling (three bare hops per step).
2. Added latency from tracker pose in to cmd_vel out with 200 Hz input: this process publishes
   robot/obstacle tracker Odometry and the robot odometry (one stamp per instant) and times the
   command carrying that stamp; side by side, the same hops through two bare rclpy relays (the
   DDS floor), in ``--rounds`` alternating blocks of 2000 instants each (so both see the same
   drifts of the machine's load). Median and p99 of each with 95 % bootstrap intervals (a p99
   is resolved when its interval is narrow against the difference), and the difference.

``--rt`` runs everything at real-time priority (bench/quiet.py): an idle machine's figures on a
shared one. Without it the figures are the shared machine's.
"""

import argparse
import os
from pathlib import Path
import random
import subprocess
import sys
import tempfile
import time

import numpy as np
import yaml

from loom_avoid_ros.core.scenario import builtin_scenarios, load_scenario
from loom_avoid_ros.demo import run_loop
from loom_avoid_ros.launcher import ProcessGroup, node_parameters, write_params_file

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from quiet import add_rt_argument, apply_rt  # noqa: E402


def real_time_factor(duration, work, executor):
    source = builtin_scenarios()['paper_scenario_1']
    data = yaml.safe_load(source.read_text())
    data.update(name='paper_scenario_1_long', duration=duration)
    data['trajectory']['t_end'] = duration
    path = work / 'long.yaml'
    path.write_text(yaml.safe_dump(data))
    summary = run_loop(str(path), work / 'rtf', executor=executor)
    print(f'lockstep loop ({executor}), {duration:g} s at 50 Hz: {summary["steps"]} steps in '
          f'{summary["sim_duration"] / summary["real_time_factor"]:.2f} s wall -> '
          f'{summary["real_time_factor"]:.1f}x real time (target >= 20x); '
          f'{summary["wall_time"]:.2f} s including start-up; missed deadlines '
          f'{summary["missed_deadlines"]}')


def messages_per_step(work, duration=5.0):
    """Messages per lockstep step, counted in a bag of a short recorded run."""
    from loom_avoid_ros.bag.read import open_bag

    source = builtin_scenarios()['paper_scenario_1']
    data = yaml.safe_load(source.read_text())
    data.update(name='paper_scenario_1_short', duration=duration)
    data['trajectory']['t_end'] = duration
    path = work / 'short.yaml'
    path.write_text(yaml.safe_dump(data))
    summary = run_loop(str(path), work / 'count', record=True)
    bag = open_bag(work / 'count' / 'bag')
    steps = summary['steps']
    per_topic = {name: t.count for name, t in bag.topics.items() if t.count}
    print(f'messages per lockstep step (bag of a {duration:g} s run): '
          f'{bag.message_count / steps:.2f} ({bag.message_count} for {steps} steps):')
    for name, n in sorted(per_topic.items(), key=lambda item: -item[1]):
        print(f'  {name:28s} {n / steps:5.2f} per step')


def latency(work, rate=200.0, seconds=10.0, rounds=3):
    """p50 and p99 of both pipelines, in ``rounds`` alternating blocks of ``seconds`` each."""
    scenario = load_scenario(builtin_scenarios()['paper_scenario_1'])
    params = node_parameters(scenario, builtin_scenarios()['paper_scenario_1'])
    # wall-clock stamps, no /clock: the nodes' lockstep logic works on stamps
    for name in ('perception_emulator', 'avoidance'):
        params[name]['use_sim_time'] = False
    params['avoidance']['control_rate'] = rate
    params_file = write_params_file(work / 'latency.yaml', params)
    labels = ('relays (DDS floor)', 'perception_emulator + avoidance')
    results = {label: [] for label in labels}
    for k in range(rounds):
        # alternate which goes first, so slow drifts of the machine's load hit both alike
        for label in (labels if k % 2 == 0 else labels[::-1]):
            lat, sent = _latency_block(label, work, params_file, rate, seconds)
            results[label].append(lat)
            print(f'  round {k + 1} {label:34s} n={lat.size:5d}/{sent}  p50 '
                  f'{np.median(lat):6.3f} ms  p99 {np.percentile(lat, 99):7.3f} ms')
    rng = np.random.default_rng(0)

    def ci(values, q):
        """A 95 % bootstrap interval of the q-th percentile [ms]."""
        draws = [np.percentile(rng.choice(values, values.size), q) for _ in range(400)]
        return np.percentile(draws, 2.5), np.percentile(draws, 97.5)

    pooled = {label: np.concatenate(results[label]) for label in labels}
    for label in labels:
        lat = pooled[label]
        lo50, hi50 = ci(lat, 50)
        lo99, hi99 = ci(lat, 99)
        print(f'{label:34s} n={lat.size:6d}  p50 {np.median(lat):6.3f} ms [{lo50:.3f}, '
              f'{hi50:.3f}]  p99 {np.percentile(lat, 99):7.3f} ms [{lo99:.3f}, {hi99:.3f}] '
              '(95 % bootstrap)')
    a, b = (pooled[label] for label in labels)
    print(f'{"added by the nodes":34s}          p50 {np.median(b) - np.median(a):+6.3f} ms  '
          f'p99 {np.percentile(b, 99) - np.percentile(a, 99):+7.3f} ms')


def _latency_block(label, work, params_file, rate, seconds):
    """Latencies [ms] of one block of one pipeline, and how many instants were sent."""
    import rclpy
    from geometry_msgs.msg import TwistStamped
    from rclpy.node import Node

    from loom_avoid_ros.nodes.common import latched_qos, to_stamp
    sys.path.insert(0, str(HERE.parent / 'test'))
    from rosutil import odometry

    rclpy.init()
    node = Node('latency_driver')
    qos = latched_qos(100)
    pubs = {t: node.create_publisher(type(odometry(0, 0, 0, 0)), t, qos)
            for t in ('robot/pose', 'obstacle/pose', 'odom')}
    sent, got = {}, {}

    def on_cmd(msg, got=got):
        got[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = time.perf_counter()

    node.create_subscription(TwistStamped, 'cmd_vel', on_cmd, qos)
    with ProcessGroup() as group:
        if label.startswith('relays'):
            for role in ('first', 'second'):
                group.nodes[role] = _script(HERE / 'relay_node.py', [role],
                                            work / f'relay_{role}.log')
        else:
            args = ['--ros-args', '--params-file', str(params_file)]
            group.start('emulator', 'perception_emulator', args, work / 'emu.log')
            group.start('avoidance', 'avoidance', args, work / 'avoid.log')
        deadline = time.monotonic() + 30
        needed = [pubs['robot/pose'], pubs['odom']]
        while not (all(p.get_subscription_count() for p in needed)
                   and node.count_publishers('cmd_vel')):
            if time.monotonic() > deadline:
                raise RuntimeError('nodes did not come up')
            rclpy.spin_once(node, timeout_sec=0.05)
        period, start = 1.0 / rate, time.perf_counter()
        t0 = time.time()
        for k in range(int(rate * seconds)):
            # sleep in the executor until this instant is due (no busy wait: the nodes
            # under test share the two cores with this driver)
            while (wait := start + k * period - time.perf_counter()) > 0:
                rclpy.spin_once(node, timeout_sec=wait)
            stamp_s = t0 + k * period
            st = to_stamp(stamp_s)
            key = (st.sec, st.nanosec)
            x = 0.4 * k * period
            robot = odometry(stamp_s, x - 3.0, -0.8, 0.0, 0.4)
            obstacle = odometry(stamp_s, 2.0, -0.7, 3.14159, 0.6)
            sent[key] = time.perf_counter()
            pubs['obstacle/pose'].publish(obstacle)
            pubs['odom'].publish(robot)
            pubs['robot/pose'].publish(robot)
        end = time.monotonic() + 2.0
        while len(got) < len(sent) and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)
    node.destroy_node()
    rclpy.try_shutdown()
    return np.array([got[k] - sent[k] for k in sent if k in got]) * 1e3, len(sent)


class _Script:
    def __init__(self, proc, log):
        self.process, self._log = proc, log

    @property
    def returncode(self):
        return self.process.poll()

    def stop(self, grace=5.0):
        self.process.send_signal(2)
        try:
            self.process.wait(grace)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self._log.close()
        return self.process.returncode


def _script(path, args, log_path):
    log = open(log_path, 'wb')
    proc = subprocess.Popen([sys.executable, str(path), *args], stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    return _Script(proc, log)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--rtf-only', action='store_true')
    ap.add_argument('--latency-only', action='store_true')
    ap.add_argument('--duration', type=float, default=30.0)
    ap.add_argument('--executor', choices=('single_threaded', 'events', 'both'),
                    default='both')
    ap.add_argument('--rounds', type=int, default=3,
                    help='latency: alternating blocks of each pipeline (10 s at 200 Hz each)')
    add_rt_argument(ap)
    args = ap.parse_args()
    print(apply_rt(args.rt))
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 101)))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        if not args.latency_only:
            kinds = (('single_threaded', 'events') if args.executor == 'both'
                     else (args.executor,))
            for executor in kinds:
                real_time_factor(args.duration, work, executor)
            messages_per_step(work)
        if not args.rtf_only:
            latency(work, rounds=max(args.rounds, 1))


if __name__ == '__main__':
    main()
