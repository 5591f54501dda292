"""Test session setup: an isolated DDS domain on localhost, and helpers for ROS tests.

Every pytest session picks its own ROS_DOMAIN_ID (unless the caller set one) before rclpy is
imported, at random in 1-101, and restricts discovery to this host: two concurrent runs share
a domain with probability about 1 %.
"""

import os
import random
import time

import pytest

os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 101)))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.pop('RMW_IMPLEMENTATION', None)


def spin_until(executor, condition, timeout, step=0.02):
    """Spin ``executor`` until ``condition()`` is true; fail the test after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f'condition not met within {timeout} s: {condition}')
        executor.spin_once(timeout_sec=step)


@pytest.fixture
def ros():
    """A fresh rclpy context and executor; yields (context, executor), shuts both down."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    context = rclpy.Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    try:
        yield context, executor
    finally:
        executor.shutdown()
        context.try_shutdown()
