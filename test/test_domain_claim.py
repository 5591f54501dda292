"""The session's DDS isolation: a claimed ROS_DOMAIN_ID, exclusive on this machine."""

import fcntl
import os
import subprocess
import sys

import conftest
from conftest import claim_domain


def test_this_module_runs_on_a_claimed_domain_of_its_own(module_domain):
    assert os.environ['ROS_DOMAIN_ID'] == str(module_domain) != str(conftest.DOMAIN_ID)
    module_lock = conftest.LOCK_DIR / f'{module_domain}.lock'
    assert module_lock.read_text() == f'pid {os.getpid()}\n'


def test_this_session_holds_the_lock_of_its_domain():
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 'ROS_STATIC_PEERS' not in os.environ and 'ROS_DISCOVERY_SERVER' not in os.environ
    # another process cannot take the same lock while this session runs
    probe = ('import fcntl, sys\n'
             'f = open(sys.argv[1], "a+")\n'
             'try:\n    fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)\n'
             'except OSError:\n    sys.exit(7)\n')
    lock = conftest.LOCK_DIR / f'{conftest.DOMAIN_ID}.lock'
    done = subprocess.run([sys.executable, '-c', probe, str(lock)], timeout=60)
    assert done.returncode == 7


def test_concurrent_claims_get_different_domains_and_a_free_preference(tmp_path):
    first, f1 = claim_domain(tmp_path, preferred=24, candidates=range(20, 30))
    second, f2 = claim_domain(tmp_path, preferred=24, candidates=range(20, 30))
    assert first == 24 and second != 24 and 20 <= second < 30
    f1.close()  # a closed (or dead) session releases its domain
    again, f3 = claim_domain(tmp_path, preferred=24, candidates=range(20, 30))
    assert again == 24
    for f in (f2, f3):
        f.close()


def test_a_full_range_is_an_error(tmp_path):
    held = [claim_domain(tmp_path, candidates=range(5, 8))[1] for _ in range(3)]
    try:
        claim_domain(tmp_path, candidates=range(5, 8))
    except RuntimeError as exc:
        assert 'no free ROS_DOMAIN_ID in 5-7' in str(exc)
    else:
        raise AssertionError('a fourth claim of three domains succeeded')
    for f in held:
        fcntl.flock(f, fcntl.LOCK_UN)
        f.close()


def test_a_second_session_started_with_the_same_environment_gets_another_domain(tmp_path):
    # what two `ROS_DOMAIN_ID=24 ./scripts/test.sh` at once do: the second one moves
    code = ('import sys; sys.path.insert(0, sys.argv[1]); import conftest; '
            'print(conftest.DOMAIN_ID)')
    env = dict(os.environ, ROS_DOMAIN_ID=str(conftest.DOMAIN_ID))
    env.pop('LOOM_AVOID_ROS_DOMAIN_CLAIMED_BY')
    out = subprocess.run([sys.executable, '-c', code, str(conftest.Path(__file__).parent)],
                         env=env, capture_output=True, text=True, timeout=120, check=True)
    assert int(out.stdout.split()[-1]) != conftest.DOMAIN_ID
