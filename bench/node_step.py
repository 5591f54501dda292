"""The avoidance node's own compute per control step at 50 Hz, in one process, no DDS hop.

Usage: .venv/bin/python bench/node_step.py [--scenario NAME] [--repeat 3] [--rt]

The node is built as on a robot (timer-driven, ``lockstep: false``, wall clock) with the
scenario's parameters. The pure-core simulation of the scenario gives, per step, the robot's
odometry and the camera's measurement; this script hands them to the node's own callbacks
(``_on_odom``, ``_on_perception``) as messages and runs ``control_step`` (what the 50 Hz timer
calls), timing each part: message conversion and checks, the session step (tracking +
controller), and building and publishing cmd_vel and the debug topics. Side by side: the bare
:class:`~loom_avoid_ros.core.session.AvoidanceSession` on the same inputs, so the node's
overhead over the core is visible. The DDS hops themselves are in bench/loop_speed.py
(latency) and bench/lockstep_floor.py.

Prints the best of ``--repeat`` passes over the scenario's steps (median per step in
brackets), the budget at 50 Hz (20 ms) and the share of it the node uses.
"""

import argparse
import os
import random
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from quiet import add_rt_argument, apply_rt  # noqa: E402


def _overrides(scenario, scenario_file):
    from rclpy.parameter import Parameter

    from loom_avoid_ros.core.node_params import AVOIDANCE
    from loom_avoid_ros.launcher import node_parameters

    values = dict(node_parameters(scenario, scenario_file)['avoidance'])
    for key, value in values.pop('trajectory').items():
        values[f'trajectory.{key}'] = value
    values.update(lockstep=False, use_sim_time=False, diagnostics_period=0.0, executor='events')
    kinds = {spec.name: type(spec.default) for spec in AVOIDANCE}
    out = []
    for name, value in values.items():
        if kinds.get(name) is float:
            value = float(value)
        elif kinds.get(name) is list:
            value = [float(v) for v in value]
        out.append(Parameter(name, value=value))
    return out


def _inputs(scenario):
    """Per step: (t [s], x, y, yaw, speed, measurement or None) from the pure-core run."""
    from loom_avoid_ros.core import simulate

    cols = simulate(scenario).columns
    rows = []
    for i in range(cols['t'].size):
        meas = ((float(cols['meas_los'][i]), float(cols['meas_los_rate'][i]),
                 float(cols['meas_loom'][i])) if cols['meas_valid'][i] else None)
        rows.append((float(cols['t'][i]), float(cols['robot_x'][i]), float(cols['robot_y'][i]),
                     float(cols['robot_yaw'][i]), float(cols['robot_v'][i]), meas))
    return rows


def _messages(rows, base):
    import sys
    from pathlib import Path

    from geometry_msgs.msg import Vector3Stamped

    from loom_avoid_ros.nodes.common import to_stamp
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'test'))
    from rosutil import odometry

    out = []
    for t, x, y, yaw, v, meas in rows:
        odom = odometry(base + t, x, y, yaw, v)
        per = None
        if meas is not None:
            per = Vector3Stamped()
            per.header.stamp = to_stamp(base + t)
            per.header.frame_id = 'map'
            per.vector.x, per.vector.y, per.vector.z = meas
        out.append((base + t, odom, per))
    return out


def node_pass(node, messages):
    """Seconds per step: (odometry callback, perception callback, control step, total)."""
    odom_s, per_s, ctl_s = [], [], []
    clock = time.perf_counter
    for t, odom, per in messages:
        a = clock()
        node._on_odom(odom)
        b = clock()
        if per is not None:
            node._on_perception(per)
        c = clock()
        node.control_step(t)
        d = clock()
        odom_s.append(b - a)
        per_s.append(c - b)
        ctl_s.append(d - c)
    return np.array(odom_s), np.array(per_s), np.array(ctl_s)


def session_pass(scenario, rows):
    """Seconds per step of the bare AvoidanceSession (add_odometry + step) on the same inputs."""
    from loom_avoid_ros.core.perception import Measurement
    from loom_avoid_ros.core.session import AvoidanceSession, OdometrySample

    session = AvoidanceSession(params=scenario.params, controller=scenario.controller,
                               tracking=scenario.tracking, mission=scenario.trajectory,
                               dt=scenario.dt)
    times = []
    clock = time.perf_counter
    for t, x, y, yaw, v, meas in rows:
        m = Measurement.detected(t, *meas, 'map') if meas is not None else None
        a = clock()
        session.add_odometry(OdometrySample(t, x, y, yaw, v))
        session.step(t, m)
        times.append(clock() - a)
    return np.array(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', default='paper_scenario_1')
    parser.add_argument('--repeat', type=int, default=3)
    add_rt_argument(parser)
    args = parser.parse_args()
    print(apply_rt(args.rt))
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 101)))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    import rclpy

    from loom_avoid_ros.core.scenario import load_scenario, resolve_scenario
    from loom_avoid_ros.nodes.avoidance import AvoidanceNode

    path = resolve_scenario(args.scenario)
    scenario = load_scenario(path)
    rows = _inputs(scenario)
    rclpy.init()
    try:
        best = None
        for _ in range(max(args.repeat, 1)):
            node = AvoidanceNode(parameter_overrides=_overrides(scenario, path))
            # stamps 1000 s in the past: every input is accepted by the future-stamp check
            base = time.time() - 1000.0
            parts = node_pass(node, _messages(rows, base))
            node.destroy_node()
            if best is None or sum(p.sum() for p in parts) < sum(p.sum() for p in best):
                best = parts
        core = min((session_pass(scenario, rows) for _ in range(max(args.repeat, 1))),
                   key=np.sum)
    finally:
        rclpy.try_shutdown()
    odom_s, per_s, ctl_s = best
    total = odom_s + per_s + ctl_s
    n = total.size

    def us(a):
        return f'{1e6 * a.mean():7.1f} us/step (median {1e6 * statistics.median(a):.1f})'

    budget = 1.0 / scenario.control_rate
    print(f'avoidance node, {scenario.name}, {n} steps at {scenario.control_rate:g} Hz '
          '(robot mode: timer-driven; best of '
          f'{max(args.repeat, 1)} passes):')
    print(f'  odometry callback      {us(odom_s)}')
    print(f'  perception callback    {us(per_s)}')
    print(f'  control step + publish {us(ctl_s)}')
    print(f'  node per step          {us(total)} = {100 * total.mean() / budget:.2f} % of the '
          f'{1e3 * budget:g} ms period')
    print(f'  bare AvoidanceSession  {us(core)} (the node adds {1e6 * (total - core).mean():.1f}'
          ' us/step: message conversion, checks, publishing)')


if __name__ == '__main__':
    main()
