"""Test session setup: a DDS domain of its own on localhost, and helpers for ROS tests.

Before anything initialises rclpy, every pytest session *claims* a ROS_DOMAIN_ID: it takes an
exclusive ``flock`` on ``<tmp>/loom_avoid_ros-ros-domains/<id>.lock`` and keeps the file open
until the session ends, so two sessions on one machine never share a domain, whatever their
environment says. The caller's ROS_DOMAIN_ID is only a preference (taken when free); otherwise
the lowest free domain after a random start in 1-101 is used. The chosen id is written into
``os.environ``, so every node process a test starts inherits it. Discovery is forced to this
host and every setting that could route the traffic elsewhere (static peers, a discovery
server, a custom RMW or Fast DDS profile) is removed for the session. Under pytest-xdist every
worker is a session of its own and claims its own domain (the controller's is locked, so a
worker takes another), so the workers' node processes never see each other's traffic. Each test
module then runs on one more claimed domain of its own (``module_domain``), so what an earlier
module left in the graph cannot reach it.
"""

import fcntl
import os
import random
import tempfile
import time
from pathlib import Path

import pytest

DOMAIN_IDS = range(1, 102)
"""Domains a session may claim (ROS 2 on Linux: 0-101 with the default port mapping)."""

LOCK_DIR = Path(os.environ.get('LOOM_AVOID_DOMAIN_LOCK_DIR',
                               Path(tempfile.gettempdir()) / 'loom_avoid_ros-ros-domains'))
_NOT_OURS = ('ROS_STATIC_PEERS', 'ROS_DISCOVERY_SERVER', 'ROS_SUPER_CLIENT', 'ROS_LOCALHOST_ONLY',
             'RMW_IMPLEMENTATION', 'FASTRTPS_DEFAULT_PROFILES_FILE',
             'FASTDDS_DEFAULT_PROFILES_FILE', 'RMW_FASTRTPS_USE_QOS_FROM_XML')


def claim_domain(lock_dir=LOCK_DIR, preferred=None, candidates=DOMAIN_IDS):
    """Lock a free domain id; return (id, open lock file). The lock lasts while the file is open.

    ``flock`` locks belong to the open file, so the kernel releases them when the session
    ends however it ends (even SIGKILL): there are no stale claims to clean up.
    """
    lock_dir = Path(lock_dir)
    lock_dir.mkdir(parents=True, exist_ok=True)
    try:
        lock_dir.chmod(0o1777)  # shared by every user of the machine, as DDS domains are
    except OSError:
        pass
    ids = list(candidates)
    start = random.SystemRandom().randrange(len(ids))
    order = ids[start:] + ids[:start]
    if preferred in ids:
        order.remove(preferred)
        order.insert(0, preferred)
    for domain in order:
        path = lock_dir / f'{domain}.lock'
        try:
            handle = open(path, 'a+')  # noqa: SIM115 - kept open for the whole session
        except OSError:
            continue  # another user's file we may not open: treat the domain as taken
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        handle.seek(0)
        handle.truncate()
        handle.write(f'pid {os.getpid()}\n')
        handle.flush()
        return domain, handle
    raise RuntimeError(f'no free ROS_DOMAIN_ID in {ids[0]}-{ids[-1]} (locks in {lock_dir})')


def _preferred():
    try:
        return int(os.environ.get('ROS_DOMAIN_ID', ''))
    except ValueError:
        return None


_CLAIMED_BY = 'LOOM_AVOID_ROS_DOMAIN_CLAIMED_BY'  # pid of the process holding the claim
if os.environ.get(_CLAIMED_BY) == str(os.getpid()):
    # this module imported a second time in the same process: keep the first claim
    DOMAIN_ID, _DOMAIN_LOCK = int(os.environ['ROS_DOMAIN_ID']), None
else:
    DOMAIN_ID, _DOMAIN_LOCK = claim_domain(preferred=_preferred())
    os.set_inheritable(_DOMAIN_LOCK.fileno(), True)  # a forked child keeps the claim alive
    os.environ[_CLAIMED_BY] = str(os.getpid())
os.environ['ROS_DOMAIN_ID'] = str(DOMAIN_ID)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
for _name in _NOT_OURS:
    os.environ.pop(_name, None)


def pytest_report_header(config):
    return (f'ROS_DOMAIN_ID={DOMAIN_ID} (claimed: {LOCK_DIR}/{DOMAIN_ID}.lock), '
            'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST')


SLOW_TIMEOUT = 900
"""Per-test timeout [s] of tests marked slow (pyproject.toml sets the default for the rest)."""


def pytest_collection_modifyitems(config, items):
    # a hang fails the test instead of waiting for CI's limit; slow tests get more time
    for item in items:
        if item.get_closest_marker('slow') and not item.get_closest_marker('timeout'):
            item.add_marker(pytest.mark.timeout(SLOW_TIMEOUT))


class KnownLimitError(AssertionError):
    """A known limit reproduced: the property the law should have fails as documented.

    Strict xfails of known limits use ``raises=KnownLimitError``: they first pin the limit with
    plain asserts (its numbers), then call :func:`known_limit` on the property that fails. A
    changed limit then fails the plain asserts, which is a real failure, not a silent XFAIL.
    """


def known_limit(holds, detail=''):
    """Raise :class:`KnownLimitError` unless ``holds`` (the property the limit breaks)."""
    if not holds:
        raise KnownLimitError(detail)


def spin_until(executor, condition, timeout, step=0.02):
    """Spin ``executor`` until ``condition()`` is true; fail the test after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f'condition not met within {timeout} s: {condition}')
        executor.spin_once(timeout_sec=step)


@pytest.fixture(scope='module', autouse=True)
def module_domain():
    """Each test module on a ROS_DOMAIN_ID of its own, claimed as the session's is.

    What an earlier module left in the graph cannot reach it: a killed node's endpoints stay
    discoverable until its lease expires, a slow process may still be stopping, and either
    would count as a subscriber the sim waits for (a bag once missed every sim topic that way
    and held another run's). autouse and module-scoped, it is set up before the module's own
    fixtures, so the processes they start and the tests' rclpy contexts share it.
    """
    domain, lock = claim_domain(preferred=None)
    session = os.environ['ROS_DOMAIN_ID']
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    try:
        yield domain
    finally:
        os.environ['ROS_DOMAIN_ID'] = session
        lock.close()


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
        # Destroy the nodes a test left in the executor: a context shut down with its nodes
        # alive keeps their DDS writers, and a latched (transient-local) sample of one, e.g. an
        # old avoidance node's ~/state, then reaches the next test's subscriber after that
        # test's own messages (measured: a later context's reader receives it).
        for node in executor.get_nodes():
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        context.try_shutdown()
