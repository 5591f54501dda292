"""colcon build and colcon test of the package; its executables started as ``ros2 run`` does.

One module-scoped fixture copies the package into a temporary workspace ``src/`` and builds it
twice with colcon (plain and ``--symlink-install``, about a second each). The environment of a
built workspace is the one ``source install/local_setup.bash`` gives; each executable is found
the way ``ros2 run`` finds it (``get_package_prefix(pkg)/lib/pkg/exe`` through the ament index),
started with the venv's interpreter and the installed params files, seen on the ROS graph, then
stopped with SIGINT and must exit 0. ``colcon test`` is checked on a probe test file added to
the copy (one passing and one failing test, selected with ``--pytest-args -k``), so the suite
never runs itself recursively: the selection names only the probe, and a ``colcon test``
started here marks its environment so that this module skips inside it.
"""

import ctypes
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import pytest

from conftest import spin_until

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = 'loom_avoid_ros'
PYTHON = sys.executable  # the venv's interpreter (the ROS wheels need it, see NOTES.md)
COLCON = Path(PYTHON).with_name('colcon')
EXECUTABLES = ('perception_emulator', 'avoidance', 'sim', 'recorder', 'camera_perception')
# everything a clone of the repository holds that the build or the package's tests read
SOURCES = ('package.xml', 'setup.py', 'setup.cfg', 'pyproject.toml', 'requirements.txt',
           'README.md', 'LICENSE', 'resource', PACKAGE, 'config', 'launch', 'test', 'bags',
           'docs', 'bench', 'scripts')
LAYOUTS = ('plain', 'symlink')
BUILD_TIMEOUT = 300.0
UP_TIMEOUT = 30.0     # a node needs 0.3-0.9 s on an idle machine; generous for a busy one
STOP_TIMEOUT = 10.0   # SIGINT -> exit takes ~0.2 s
RECORDER_MISSING = not (ROOT / PACKAGE / 'nodes' / 'recorder.py').is_file()
NESTED = 'LOOM_AVOID_ROS_COLCON_PROBE'  # set in the environment of the colcon test we start

pytestmark = pytest.mark.skipif(bool(os.environ.get(NESTED)), reason=(
    'inside a colcon test started by test_colcon.py: never build and test recursively'))

PROBE_TESTS = """
def test_colcon_probe_passes():
    assert True


def test_colcon_probe_fails():
    assert False, 'deliberate: colcon test must report this'
"""


def _die_with_parent():  # runs in the child between fork and exec
    try:
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def _tail(text, lines=25):
    return '\n'.join(text.splitlines()[-lines:])


def _colcon(ws, *args, timeout=BUILD_TIMEOUT):
    """Run colcon in ``ws``; on timeout kill its whole process group (pytest included)."""
    env = {k: v for k, v in os.environ.items()
           if k not in ('AMENT_PREFIX_PATH', 'COLCON_PREFIX_PATH', 'PYTHONPATH',
                        'PYTEST_ADDOPTS')}
    env['COLCON_HOME'] = str(ws / '.colcon')  # no user defaults.yaml
    env[NESTED] = '1'
    command = [PYTHON, str(COLCON), '--log-base', str(ws / 'log'), *args]
    start = time.perf_counter()
    process = subprocess.Popen(command, cwd=ws, env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
                               start_new_session=True, preexec_fn=_die_with_parent)
    try:
        stdout, stderr = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        pytest.fail(f'colcon {" ".join(args)} did not finish within {timeout:g} s')
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    result = subprocess.CompletedProcess(command, process.returncode, stdout, stderr)
    return result, time.perf_counter() - start


def _sourced_environment(install):
    """The environment after ``source <install>/local_setup.bash``."""
    script = f'source "{install / "local_setup.bash"}" >/dev/null && env -0'
    out = subprocess.run(['bash', '-c', script], capture_output=True, check=True,
                         stdin=subprocess.DEVNULL, timeout=60).stdout
    return dict(item.split('=', 1) for item in out.decode().split('\0') if '=' in item)


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """A temporary workspace with the package built plain and with --symlink-install."""
    if not COLCON.exists():
        pytest.fail('colcon is not installed in the venv (scripts/setup.sh installs it)')
    ws = tmp_path_factory.mktemp('colcon_ws')
    src = ws / 'src' / PACKAGE
    src.mkdir(parents=True)
    ignore = shutil.ignore_patterns('__pycache__', '*.pyc', '*.egg-info', '.pytest_cache')
    for name in SOURCES:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=ignore)
        elif path.is_file():
            shutil.copy2(path, src / name)
    (src / 'test' / 'test_colcon_probe.py').write_text(PROBE_TESTS)
    layouts = {}
    for layout in LAYOUTS:
        extra = ['--symlink-install'] if layout == 'symlink' else []
        result, seconds = _colcon(ws, 'build', '--base-paths', 'src', '--build-base',
                                  f'build_{layout}', '--install-base', f'install_{layout}',
                                  *extra)
        assert result.returncode == 0, (
            f'colcon build ({layout}) failed in {seconds:.1f} s:\n'
            f'{_tail(result.stdout)}\n{_tail(result.stderr)}')
        install = ws / f'install_{layout}'
        layouts[layout] = {'install': install, 'build': ws / f'build_{layout}',
                           'seconds': seconds, 'env': _sourced_environment(install)}
    return {'root': ws, 'src': src, **layouts}


def _ros2_run_path(env, exe):
    """Where ``ros2 run loom_avoid_ros <exe>`` finds the executable in ``env``."""
    from ament_index_python.packages import get_package_prefix

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv('AMENT_PREFIX_PATH', env['AMENT_PREFIX_PATH'])
        prefix = Path(get_package_prefix(PACKAGE))
    return prefix / 'lib' / PACKAGE / exe


# install tree ------------------------------------------------------------------------------

@pytest.mark.parametrize('layout', LAYOUTS)
def test_install_tree(workspace, layout, record_property):
    record_property('build_seconds', round(workspace[layout]['seconds'], 2))
    prefix = workspace[layout]['install'] / PACKAGE
    env = workspace[layout]['env']
    assert env['AMENT_PREFIX_PATH'].split(os.pathsep)[0] == str(prefix)
    for exe in EXECUTABLES:
        path = _ros2_run_path(env, exe)
        assert path == prefix / 'lib' / PACKAGE / exe
        assert path.is_file() and os.access(path, os.X_OK), path
        assert path.read_text().startswith('#!'), f'{path} is not a console-script wrapper'
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE).is_file()
    share = prefix / 'share' / PACKAGE
    src = workspace['src']
    expected = ['package.xml', 'launch/robot.launch.py', 'launch/sim.launch.py',
                'config/jackal.yaml', 'config/trackers/libsurvive.yaml',
                'config/trackers/vive_ros2.yaml']
    expected += [str(p.relative_to(src)) for p in sorted((src / 'config').rglob('*.yaml'))]
    for rel in expected:
        installed = share / rel
        assert installed.is_file(), f'not installed: share/{PACKAGE}/{rel}'
        assert installed.read_bytes() == (src / rel).read_bytes(), rel
        if layout == 'symlink':
            assert installed.is_symlink(), f'{rel} is a copy under --symlink-install'


@pytest.mark.parametrize('layout', LAYOUTS)
def test_package_imports_from_the_workspace(workspace, layout):
    """The sourced workspace, not the venv's editable install, provides the package."""
    code = 'import loom_avoid_ros, pathlib; print(pathlib.Path(loom_avoid_ros.__file__).resolve())'
    result = subprocess.run([PYTHON, '-c', code], env=workspace[layout]['env'],
                            cwd=workspace['root'], capture_output=True, text=True, timeout=60,
                            stdin=subprocess.DEVNULL)
    assert result.returncode == 0, result.stderr
    where = Path(result.stdout.strip())
    assert where.is_relative_to(workspace['root']), where
    if layout == 'plain':
        assert where.is_relative_to(workspace['plain']['install']), where
    else:
        assert where.is_relative_to(workspace['src']), where


# executables -------------------------------------------------------------------------------

def _start(workspace, layout, exe, args, log_dir):
    env = workspace[layout]['env']
    path = _ros2_run_path(env, exe)
    log = open(log_dir / f'{layout}_{exe}.log', 'wb')  # noqa: SIM115 - closed by the caller
    # The wrapper's shebang may name another interpreter: run it with the venv's.
    process = subprocess.Popen([PYTHON, str(path), *args], env=env, cwd=log_dir,
                               stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                               start_new_session=True, preexec_fn=_die_with_parent)
    return process, log


def _run_and_stop(ros, workspace, layout, log_dir, starts, expected_up):
    """Start ``starts`` {exe: args}; wait until ``expected_up(graph)``; SIGINT; exit 0 each."""
    import rclpy.node

    context, executor = ros
    probe = rclpy.node.Node('colcon_probe', context=context)
    executor.add_node(probe)
    running = {}
    try:
        for exe, args in starts.items():
            running[exe] = _start(workspace, layout, exe, args, log_dir)

        def logs():
            return '\n'.join(f'--- {exe}:\n{_tail((log_dir / f"{layout}_{exe}.log").read_text())}'
                             for exe in running)

        def up_or_dead():
            if any(p.poll() is not None for p, _ in running.values()):
                return True
            return expected_up(set(probe.get_node_names_and_namespaces()))

        spin_until(executor, up_or_dead, UP_TIMEOUT)
        dead = {exe: p.returncode for exe, (p, _) in running.items() if p.poll() is not None}
        assert not dead, f'exited before coming up: {dead}\n{logs()}'
        for process, _ in running.values():
            process.send_signal(signal.SIGINT)
        statuses = {}
        for exe, (process, _) in running.items():
            try:
                statuses[exe] = process.wait(STOP_TIMEOUT)
            except subprocess.TimeoutExpired:
                statuses[exe] = f'still running {STOP_TIMEOUT:g} s after SIGINT'
        assert all(s == 0 for s in statuses.values()), f'{statuses}\n{logs()}'
    finally:
        for process, log in running.values():
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
            log.close()
        executor.remove_node(probe)
        probe.destroy_node()


@pytest.mark.ros
@pytest.mark.parametrize('layout', LAYOUTS)
def test_nodes_start_from_the_install_and_stop_on_sigint(ros, workspace, layout, tmp_path):
    share = workspace[layout]['install'] / PACKAGE / 'share' / PACKAGE
    config = share / 'config'
    robot = ['-r', '__ns:=/j100_0001', '--params-file', str(config / 'jackal.yaml')]
    starts = {
        'perception_emulator': ['--ros-args', *robot,
                                '--params-file', str(config / 'trackers' / 'vive_ros2.yaml')],
        'avoidance': ['--ros-args', *robot, '-r', 'odom:=platform/odom/filtered'],
        # The sim waits (up to startup_timeout) for peers that never come: it idles.
        'sim': ['--ros-args', '-r', '__ns:=/colcon_sim', '-p', 'startup_timeout:=300.0', '-p',
                f'scenario:={config / "scenarios" / "paper_scenario_1.yaml"}'],
    }
    expected = {('perception_emulator', '/j100_0001'), ('avoidance', '/j100_0001'),
                ('sim', '/colcon_sim')}
    _run_and_stop(ros, workspace, layout, tmp_path, starts, lambda graph: expected <= graph)


@pytest.mark.ros
@pytest.mark.skipif(RECORDER_MISSING, reason='loom_avoid_ros/nodes/recorder.py does not exist '
                    'yet (being written): only its start-up is skipped; its installed '
                    'executable is checked by test_install_tree')
@pytest.mark.parametrize('layout', LAYOUTS)
def test_recorder_starts_from_the_install_and_stops_on_sigint(ros, workspace, layout,
                                                               tmp_path):
    args = ['--ros-args', '-r', '__ns:=/colcon_recorder']
    try:
        from loom_avoid_ros.bag.record import recorder_arguments
    except ImportError:
        pass
    else:
        args = [str(a) for a in recorder_arguments(tmp_path / 'bag')] + args
    _run_and_stop(ros, workspace, layout, tmp_path, {'recorder': args},
                  lambda graph: any(ns == '/colcon_recorder' for _, ns in graph))


# colcon test -------------------------------------------------------------------------------

def _junit_counts(path):
    root = ET.parse(path).getroot()
    suite = root if root.tag == 'testsuite' else root.find('testsuite')
    return {k: int(suite.get(k)) for k in ('tests', 'failures', 'errors', 'skipped')}


def test_colcon_test_runs_the_package_pytest(workspace):
    """``colcon test`` runs pytest on the package's test/ (filtered to the two probe tests,
    one passing and one failing: one run, as a run collects the whole test/ first)."""
    junit = workspace['plain']['build'] / PACKAGE / 'pytest.xml'
    junit.unlink(missing_ok=True)
    result, seconds = _colcon(workspace['root'], 'test', '--base-paths', 'src',
                              '--build-base', 'build_plain', '--install-base', 'install_plain',
                              '--return-code-on-test-failure', '--pytest-args', '-k',
                              'colcon_probe_passes or colcon_probe_fails')
    output = f'after {seconds:.1f} s:\n{_tail(result.stdout)}\n{_tail(result.stderr)}'
    if not junit.is_file():
        pytest.fail('colcon test did not run pytest (it falls back to unittest unless setup.py '
                    "declares pytest as a test dependency: extras_require={'test': ['pytest']}; "
                    f'the pinned setuptools ignores tests_require) {output}')
    assert result.returncode == 1, output   # the failing probe fails the run
    counts = _junit_counts(junit)
    assert counts == {'tests': 2, 'failures': 1, 'errors': 0, 'skipped': 0}, output
    root = ET.parse(junit).getroot()
    failed = {case.get('name') for case in root.iter('testcase')
              if case.find('failure') is not None}
    assert failed == {'test_colcon_probe_fails'}, output
