"""The DDS floor of a lockstep loop: three bare rclpy hops per step, as sim -> perception ->
avoidance -> sim, with nothing computed.

Usage: .venv/bin/python bench/lockstep_floor.py [single_threaded|events] [--steps N] [--rt]

A driver publishes one std_msgs/Header, two relay processes forward it, and the driver waits
for it to come back before the next step (the lockstep rule). The printed real-time factor at
50 Hz is the ceiling for bench/loop_speed.py's lockstep loop with that executor.
"""

import argparse
import os
import random
import subprocess
import sys
import time

import rclpy
from rclpy.node import Node
from std_msgs.msg import Header

from loom_avoid_ros.nodes.common import latched_qos

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from quiet import add_rt_argument, apply_rt  # noqa: E402


def make_executor(node, kind):
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
    else:
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor()
    executor.add_node(node)
    return executor


def relay(role, kind):
    source, target = {'first': ('floor/a', 'floor/b'), 'second': ('floor/b', 'floor/c')}[role]
    node = Node(f'floor_{role}')
    pub = node.create_publisher(Header, target, latched_qos(100))
    node.create_subscription(Header, source, pub.publish, latched_qos(100))
    executor = make_executor(node, kind)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass


def drive(kind, steps):
    node = Node('floor_driver')
    pub = node.create_publisher(Header, 'floor/a', latched_qos(100))
    back = []
    node.create_subscription(Header, 'floor/c', back.append, latched_qos(100))
    relays = [subprocess.Popen([sys.executable, __file__, kind, '--role', role])
              for role in ('first', 'second')]
    try:
        executor = make_executor(node, kind)
        deadline = time.monotonic() + 30
        while not (pub.get_subscription_count() and node.count_publishers('floor/c')):
            if time.monotonic() > deadline:
                raise RuntimeError('relays did not come up')
            executor.spin_once(timeout_sec=0.05)
        start = time.perf_counter()
        for k in range(steps):
            msg = Header()
            msg.stamp.sec = k
            pub.publish(msg)
            while len(back) <= k:
                executor.spin_once(timeout_sec=1.0)
        wall = time.perf_counter() - start
    finally:
        for process in relays:
            process.send_signal(2)
            process.wait(10)
    print(f'{kind}: {steps} lockstep steps of 3 bare hops in {wall:.2f} s = '
          f'{1e3 * wall / steps:.3f} ms per step -> at most {0.02 * steps / wall:.1f}x real '
          'time at 50 Hz')


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('executor', nargs='?', default='events',
                    choices=('single_threaded', 'events'))
    ap.add_argument('--steps', type=int, default=1500)
    ap.add_argument('--role', choices=('first', 'second'), help=argparse.SUPPRESS)
    add_rt_argument(ap)
    args = ap.parse_args()
    if not args.role:
        print(apply_rt(args.rt))
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 101)))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init()
    try:
        if args.role:
            relay(args.role, args.executor)
        else:
            drive(args.executor, args.steps)
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
