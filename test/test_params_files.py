"""Every shipped ROS params file (config/*.yaml, config/trackers/*.yaml) is accepted by the nodes.

The files are loaded the way a robot loads them (``--ros-args --params-file ...``, the nodes in
the robot's namespace), so the test proves the section keys match namespaced nodes, every key
is a declared parameter, every value has the declared type and range, and the avoidance node's
theorem check passes. Broken copies are refused, so acceptance means something. One in-process
loop checks the frame combination of config/jackal.yaml: a body-frame bearing from the
perception emulator is accepted by the avoidance node fed wheel odometry in another frame.
"""

import math
from pathlib import Path
import subprocess
import sys

from geometry_msgs.msg import PoseStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy
import yaml

from conftest import spin_until
from loom_avoid_ros.core.angles import quaternion_from_yaw, wrap_angle
from loom_avoid_ros.core.config import read_parameters, split_parameters
from loom_avoid_ros.core.errors import LoomAvoidError
from loom_avoid_ros.nodes.avoidance import LAW_PARAMETERS, AvoidanceNode
from loom_avoid_ros.nodes.perception_emulator import PerceptionEmulator

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'
JACKAL = CONFIG / 'jackal.yaml'
MAIN_FILES = sorted(CONFIG.glob('*.yaml'))
TRACKER_FILES = sorted((CONFIG / 'trackers').glob('*.yaml'))
PARAMS_FILES = MAIN_FILES + TRACKER_FILES
NODES = {'perception_emulator': PerceptionEmulator, 'avoidance': AvoidanceNode}
NAMESPACE = 'j100_0001'
TRACKER_TYPES = {'libsurvive': PoseStamped, 'vive_ros2': Odometry}
COMBOS = ([(f,) for f in PARAMS_FILES]
          + [(m, t) for m in MAIN_FILES for t in TRACKER_FILES])


def _rel(path):
    return str(path.relative_to(ROOT))


def _flatten(mapping, prefix=''):
    out = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def _sections(path):
    """{node name or '**': flat parameters} of a ROS params file."""
    data = yaml.safe_load(path.read_text())
    return {key.rsplit('/', 1)[-1]: _flatten(value['ros__parameters'])
            for key, value in data.items()}


def _expected(files, node):
    """The parameters ``node`` gets from ``files`` (later files and node sections win)."""
    merged = {}
    for path in files:
        sections = _sections(path)
        merged.update(sections.get('**', {}))
        merged.update(sections.get(node, {}))
    return merged


def _cli(files):
    args = ['--ros-args']
    for path in files:
        args += ['--params-file', str(path)]
    return args


def _make(ros, node, files, namespace=NAMESPACE):
    context, _ = ros
    return NODES[node](context=context, namespace=namespace, cli_args=_cli(files))


def _same(actual, value):
    if isinstance(value, list):
        return list(actual) == value
    return type(actual) is type(value) and actual == value


def test_shipped_params_files():
    names = {_rel(p) for p in PARAMS_FILES}
    assert {'config/jackal.yaml', 'config/trackers/libsurvive.yaml',
            'config/trackers/vive_ros2.yaml'} <= names


@pytest.mark.parametrize('path', PARAMS_FILES, ids=_rel)
def test_params_file_sections_match_namespaced_nodes(path):
    data = yaml.safe_load(path.read_text())
    assert isinstance(data, dict) and data, path
    for key, value in data.items():
        # A bare 'avoidance:' matches /avoidance only; the robot runs /j100_0001/avoidance.
        assert key == '/**' or (key.startswith('/**/') and key[4:] in NODES), (
            f'{_rel(path)}: section {key!r} is not /** or /**/<node> (nodes: {", ".join(NODES)})')
        assert set(value) == {'ros__parameters'}, key
        assert isinstance(value['ros__parameters'], dict) and value['ros__parameters'], key


@pytest.mark.ros
@pytest.mark.parametrize('files', COMBOS, ids=lambda fs: '+'.join(p.stem for p in fs))
def test_params_files_are_accepted_by_the_nodes(ros, files):
    loaded = 0
    for node_name in NODES:
        expected = _expected(files, node_name)
        if not expected:
            continue
        node = _make(ros, node_name, files)  # raises on a bad type, range or theorem check
        try:
            declared = set(node.list_parameters([], 0).names)
            unknown = sorted(set(expected) - declared)
            assert not unknown, f'{node_name}: parameters nobody declares (typos?): {unknown}'
            for name, value in expected.items():
                actual = node.get_parameter(name).value
                assert _same(actual, value), f'{node_name}.{name}: {actual!r} != file {value!r}'
            if node_name == 'avoidance':
                assert node.get_parameter('allow_unproven_gains').value is False
                values = {n: node.get_parameter(n).value for n in LAW_PARAMETERS}
                params = split_parameters(values, '+'.join(map(_rel, files)))[0]
                assert params.violations() == []
        finally:
            node.destroy_node()
        loaded += 1
    assert loaded, f'{files}: no section for any node'


@pytest.mark.ros
@pytest.mark.parametrize('profile', TRACKER_FILES, ids=lambda p: p.stem)
def test_tracker_profiles_set_message_type_and_best_effort_qos(ros, profile):
    node = _make(ros, 'perception_emulator', [JACKAL, profile])
    try:
        subs = {s.topic_name: s for s in node.subscriptions}
        for topic in ('robot/pose', 'obstacle/pose'):
            sub = subs[f'/{NAMESPACE}/{topic}']
            assert sub.msg_type is TRACKER_TYPES[profile.stem], topic
            # best effort receives from reliable (libsurvive) and best-effort (vive_ros2) drivers
            assert sub.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT, topic
    finally:
        node.destroy_node()


BROKEN = [
    pytest.param('avoidance', 'k', 1, InvalidParameterTypeException, id='integer-for-double'),
    pytest.param('avoidance', 'turn_rate_limit', 1000.0, InvalidParameterValueException,
                 id='out-of-range'),
    pytest.param('avoidance', 'beta', 1.0, LoomAvoidError, id='violates-theorem'),
    pytest.param('avoidance', 'cmd_vel_type', 'twist_with_covariance', LoomAvoidError,
                 id='unknown-choice'),
    pytest.param('perception_emulator', 'los_frame', 'camera', LoomAvoidError,
                 id='unknown-frame'),
]


@pytest.mark.ros
@pytest.mark.parametrize('node_name, name, value, error', BROKEN)
def test_broken_copies_of_jackal_yaml_are_refused(ros, tmp_path, node_name, name, value, error):
    data = yaml.safe_load(JACKAL.read_text())
    section = data[f'/**/{node_name}']['ros__parameters']
    assert name in section
    section[name] = value
    broken = tmp_path / 'broken.yaml'
    broken.write_text(yaml.safe_dump(data))
    with pytest.raises(error):
        _make(ros, node_name, [broken])


def _check_params(path, *extra):
    return subprocess.run([sys.executable, '-m', 'loom_avoid_ros', 'check-params', str(path),
                           *extra], capture_output=True, text=True, timeout=60)


def test_check_params_cli_checks_jackal_yaml(tmp_path):
    # the default node name finds the '/**/avoidance' section; the broken copy proves the
    # file's values are the ones checked
    result = _check_params(JACKAL)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'all sufficient conditions hold' in result.stdout
    data = yaml.safe_load(JACKAL.read_text())
    data['/**/avoidance']['ros__parameters']['beta'] = 1.0
    broken = tmp_path / 'broken.yaml'
    broken.write_text(yaml.safe_dump(data))
    result = _check_params(broken)
    assert result.returncode == 1, result.stdout


def test_check_params_reads_wildcard_node_sections(tmp_path):
    assert read_parameters(JACKAL, 'avoidance') == _expected([JACKAL], 'avoidance')
    data = yaml.safe_load(JACKAL.read_text())
    data['/**/avoidance']['ros__parameters']['beta'] = 1.0
    broken = tmp_path / 'broken.yaml'
    broken.write_text(yaml.safe_dump(data))
    assert _check_params(broken).returncode == 1


# frames --------------------------------------------------------------------------------------

TRACKER_YAW = 0.3    # robot heading in the trackers' world frame
ODOM_YAW = 1.3       # the same heading in the wheel odometry's frame (another origin and yaw)


def _obstacle_xy(t):
    return 4.0 - 0.5 * (t - 100.0), 1.0


@pytest.mark.ros
def test_jackal_frames_body_bearing_with_wheel_odometry(ros):
    """los_frame body + odom = platform/odom/filtered: only psi - lambda reaches the law."""
    context, executor = ros
    libsurvive = CONFIG / 'trackers' / 'libsurvive.yaml'
    perception = _make(ros, 'perception_emulator', [JACKAL, libsurvive])
    avoidance = _make(ros, 'avoidance', [JACKAL])
    probe = Node('frames_probe', namespace=NAMESPACE, context=context)
    received = {}

    def on_perception(msg):
        received[msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9] = msg

    probe.create_subscription(Vector3Stamped, 'perception', on_perception, 100)
    pubs = {name: probe.create_publisher(PoseStamped, f'{name}/pose', 10)
            for name in ('robot', 'obstacle')}
    odom_pub = probe.create_publisher(Odometry, 'odom', 10)
    step = [0]

    def pose(t, x, y, yaw):
        msg = PoseStamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), round((t % 1) * 1e9)
        msg.header.frame_id = 'libsurvive_world'
        msg.pose.position.x, msg.pose.position.y = x, y
        o = msg.pose.orientation
        o.x, o.y, o.z, o.w = quaternion_from_yaw(yaw)
        return msg

    def publish_next():
        t = 100.0 + 0.02 * step[0]
        step[0] += 1
        pubs['obstacle'].publish(pose(t, *_obstacle_xy(t), math.pi))
        robot = pose(t, 0.0, 0.0, TRACKER_YAW)
        pubs['robot'].publish(robot)
        odom = Odometry()
        odom.header.stamp = robot.header.stamp
        odom.header.frame_id, odom.child_frame_id = 'odom', 'base_link'
        odom.pose.pose.position.x, odom.pose.pose.position.y = 5.0, -2.0
        o = odom.pose.pose.orientation
        o.x, o.y, o.z, o.w = quaternion_from_yaw(ODOM_YAW)
        odom_pub.publish(odom)

    probe.create_timer(0.02, publish_next)
    for node in (perception, avoidance, probe):
        executor.add_node(node)
    try:
        spin_until(executor, lambda: received and avoidance._pending is not None
                   and avoidance._pending.stamp in received, 15)
        # the measurement as the next control step will see it (related to the odometry)
        resolved = avoidance.session.resolve(avoidance._pending)
        stamp, los_used = resolved.stamp, resolved.los
        msg = received[stamp]
        assert msg.header.frame_id == 'base_link'
        ox, oy = _obstacle_xy(stamp)
        los_world = math.atan2(oy, ox)
        assert msg.vector.x == pytest.approx(float(wrap_angle(los_world - TRACKER_YAW)), abs=1e-9)
        assert msg.vector.z < 0.0  # approaching: loom
        assert 'perception_frame' not in avoidance.rejected, avoidance.rejected
        # the avoidance node puts the bearing into its odometry's frame ...
        assert los_used == pytest.approx(float(wrap_angle(msg.vector.x + ODOM_YAW)), abs=1e-9)
        # ... so psi - lambda is the same as in the trackers' frame
        assert float(wrap_angle(ODOM_YAW - los_used)) == pytest.approx(
            float(wrap_angle(TRACKER_YAW - los_world)), abs=1e-9)
    finally:
        for node in (perception, avoidance, probe):
            executor.remove_node(node)
            node.destroy_node()
