"""Package hygiene: layering, manifest, setup files, lint."""

import ast
from pathlib import Path
import re
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / 'loom_avoid_ros'


def test_core_imports_without_rclpy():
    code = ('import sys, loom_avoid_ros.core, loom_avoid_ros.core.encounters, '
            'loom_avoid_ros.core.regions, loom_avoid_ros.core.config, loom_avoid_ros.cli; '
            'bad = [m for m in sys.modules if m.split(".")[0] in '
            '("rclpy", "rosbags", "mcap", "matplotlib")]; print(bad); sys.exit(bool(bad))')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def imports_of(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name.split('.')[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module.split('.')[0]


def test_core_never_imports_ros_or_nodes():
    ros = {'rclpy', 'geometry_msgs', 'nav_msgs', 'std_msgs', 'sensor_msgs'}
    for path in (PACKAGE / 'core').glob('*.py'):
        text = path.read_text()
        assert 'from ..nodes' not in text and 'from ..bag' not in text, path
        assert not ros & set(imports_of(path)), path


# runtime import -> package.xml key
KEYS = {'rclpy': 'rclpy', 'rcl_interfaces': 'rcl_interfaces',
        'builtin_interfaces': 'builtin_interfaces', 'std_msgs': 'std_msgs',
        'std_srvs': 'std_srvs', 'geometry_msgs': 'geometry_msgs', 'nav_msgs': 'nav_msgs',
        'rosgraph_msgs': 'rosgraph_msgs', 'diagnostic_msgs': 'diagnostic_msgs',
        'visualization_msgs': 'visualization_msgs', 'sensor_msgs': 'sensor_msgs',
        'ament_index_python': 'ament_index_python', 'numpy': 'python3-numpy',
        'yaml': 'python3-yaml', 'matplotlib': 'python3-matplotlib',
        'mcap': 'python3-mcap-pip', 'mcap_ros2': 'python3-mcap-ros2-support-pip',
        'rosbags': 'python3-rosbags-pip', 'distributed': 'python3-distributed-pip'}
STDLIB = set(sys.stdlib_module_names) | {'loom_avoid_ros', '__future__'}


def test_package_xml_has_one_exec_depend_per_runtime_import():
    root = ET.parse(ROOT / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == 'loom_avoid_ros'
    assert root.findtext('license') == 'Apache-2.0'
    assert root.find('export/build_type').text == 'ament_python'
    declared = [e.text for e in root.findall('exec_depend')]
    assert len(declared) == len(set(declared))
    used = set()
    for path in PACKAGE.rglob('*.py'):
        used |= {m for m in imports_of(path) if m not in STDLIB}
    unknown = used - set(KEYS)
    assert not unknown, f'runtime imports without a package.xml mapping: {unknown}'
    needed = {KEYS[m] for m in used}
    assert needed <= set(declared), f'missing exec_depend: {needed - set(declared)}'
    assert set(declared) <= needed, f'exec_depend nothing imports: {set(declared) - needed}'


def test_setup_files():
    cfg = (ROOT / 'setup.cfg').read_text()
    assert 'script_dir=$base/lib/loom_avoid_ros' in cfg
    assert 'install_scripts=$base/lib/loom_avoid_ros' in cfg
    assert (ROOT / 'resource' / 'loom_avoid_ros').is_file()
    assert 'Apache License' in (ROOT / 'LICENSE').read_text()
    setup = (ROOT / 'setup.py').read_text()
    for exe in ('perception_emulator', 'avoidance', 'sim', 'recorder', 'camera_perception'):
        module = re.search(rf"'{exe} = {{PACKAGE}}\.([\w.]+):main'", setup)
        assert module, exe
        assert (PACKAGE / (module.group(1).replace('.', '/') + '.py')).is_file(), exe


def test_every_module_declares_all():
    for path in PACKAGE.rglob('*.py'):
        if path.name == '__main__.py':
            continue
        tree = ast.parse(path.read_text())
        names = [t.id for n in tree.body if isinstance(n, ast.Assign) for t in n.targets
                 if isinstance(t, ast.Name)]
        names += [n.target.id for n in tree.body if isinstance(n, ast.AnnAssign)
                  and isinstance(n.target, ast.Name)]
        assert '__all__' in names, path


def test_no_assert_in_package_code():
    for path in PACKAGE.rglob('*.py'):
        tree = ast.parse(path.read_text())
        assert not any(isinstance(n, ast.Assert) for n in ast.walk(tree)), path


def test_lint_ruff():
    ruff = Path(sys.executable).with_name('ruff')
    if not ruff.exists():
        pytest.fail('ruff is not installed in the venv (scripts/setup.sh installs it)')
    result = subprocess.run([str(ruff), 'check', str(ROOT)], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
