"""Recording: BagWriter and the recorder node write bags that rosbags and mcap read back equal.

Also: metadata.yaml as Jazzy writes it, offered QoS and stamps as log times, and a recorder
killed with SIGKILL leaves a bag that is readable up to its last flushed chunk.
"""

import json
import os
from pathlib import Path
import signal
import time

import numpy as np
import pytest
import yaml

from loom_avoid_ros.bag.read import open_bag
from loom_avoid_ros.bag.record import (METADATA_RECORD, PARAMS_KEY, SCENARIO_KEY, VERSION_KEY,
                                       BagWriter, qos_dict, recorder_arguments)
from loom_avoid_ros.bag.schema import jazzy_typestore
from loom_avoid_ros.launcher import NodeProcess

from conftest import spin_until

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / 'bags'


def odometry(store, k):
    from rosbags.typesys.stores.ros2_jazzy import (
        builtin_interfaces__msg__Time as Time, geometry_msgs__msg__Point as Point,
        geometry_msgs__msg__Pose as Pose, geometry_msgs__msg__PoseWithCovariance as PWC,
        geometry_msgs__msg__Quaternion as Quaternion, geometry_msgs__msg__Twist as Twist,
        geometry_msgs__msg__TwistWithCovariance as TWC, geometry_msgs__msg__Vector3 as V3,
        nav_msgs__msg__Odometry as Odometry, std_msgs__msg__Header as Header)
    ns = 5 * 10**9 + k * 20_000_000
    msg = Odometry(
        header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id='map'),
        child_frame_id='base_link',
        pose=PWC(pose=Pose(position=Point(x=0.1 * k, y=-0.2 * k, z=0.0),
                           orientation=Quaternion(x=0.0, y=0.0, z=np.sin(0.01 * k),
                                                  w=np.cos(0.01 * k))),
                 covariance=np.arange(36, dtype=float) * k),
        twist=TWC(twist=Twist(linear=V3(x=0.5, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.1)),
                  covariance=np.zeros(36)))
    return ns, msg


def write_sample(path):
    """A bag with Odometry (latched QoS), Float64 (best effort) and a String, via BagWriter."""
    from rosbags.typesys.stores.ros2_jazzy import (std_msgs__msg__Float64 as Float64,
                                                   std_msgs__msg__String as String)

    store = jazzy_typestore()
    latched = qos_dict(reliability='reliable', durability='transient_local')
    sent = {'/odom': [], '/u': [], '/s': []}
    with BagWriter(path, custom_data={'answer': '42'}) as w:
        odom = w.add_topic('/odom', 'nav_msgs/msg/Odometry', [latched])
        u = w.add_topic('/u', 'std_msgs/msg/Float64', [qos_dict(reliability='best_effort')])
        s = w.add_topic('/s', 'std_msgs/msg/String', [])
        for k in range(50):
            ns, msg = odometry(store, k)
            w.write(odom, ns, store.serialize_cdr(msg, 'nav_msgs/msg/Odometry'))
            w.write(u, ns + 1, store.serialize_cdr(Float64(data=k * 0.25), 'std_msgs/msg/Float64'))
            sent['/odom'].append((ns, msg))
            sent['/u'].append((ns + 1, k * 0.25))
        w.write(s, 6 * 10**9, store.serialize_cdr(String(data='ünïcode ok'),
                                                   'std_msgs/msg/String'))
        sent['/s'].append((6 * 10**9, 'ünïcode ok'))
    return sent


def same_odometry(a, b):
    return (a.header.stamp.sec == b.header.stamp.sec
            and a.header.stamp.nanosec == b.header.stamp.nanosec
            and a.header.frame_id == b.header.frame_id and a.child_frame_id == b.child_frame_id
            and a.pose.pose.position.x == b.pose.pose.position.x
            and a.pose.pose.position.y == b.pose.pose.position.y
            and a.pose.pose.orientation.z == b.pose.pose.orientation.z
            and list(a.pose.covariance) == list(b.pose.covariance)
            and a.twist.twist.linear.x == b.twist.twist.linear.x
            and a.twist.twist.angular.z == b.twist.twist.angular.z)


def test_writer_bag_reads_back_equal_with_rosbags_and_mcap(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.rosbag2 import Reader

    bag = tmp_path / 'sample'
    sent = write_sample(bag)
    store = jazzy_typestore()
    # rosbags
    with Reader(bag) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            '/odom': 'nav_msgs/msg/Odometry', '/u': 'std_msgs/msg/Float64',
            '/s': 'std_msgs/msg/String'}
        assert reader.message_count == 101
        got = {'/odom': [], '/u': [], '/s': []}
        for conn, t, data in reader.messages():
            got[conn.topic].append((t, store.deserialize_cdr(data, conn.msgtype)))
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
        assert qos['/odom'][0].reliability.name == 'RELIABLE'
        assert qos['/odom'][0].durability.name == 'TRANSIENT_LOCAL'
        assert qos['/u'][0].reliability.name == 'BEST_EFFORT'
        assert reader.ros_distro == 'jazzy'
    assert [t for t, _ in got['/odom']] == [t for t, _ in sent['/odom']]
    assert all(same_odometry(a, b) for (_, a), (_, b) in zip(got['/odom'], sent['/odom']))
    assert [(t, m.data) for t, m in got['/u']] == sent['/u']
    assert [(t, m.data) for t, m in got['/s']] == sent['/s']
    # mcap + mcap_ros2 (Foxglove's libraries)
    with open(bag / 'sample_0.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        decoded = {'/odom': [], '/u': [], '/s': []}
        for schema, channel, message, msg in reader.iter_decoded_messages():
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            assert set(channel.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
            decoded[channel.topic].append((message.log_time, msg))
        summary = reader.get_summary()
        assert summary.statistics.message_count == 101
        names = [m.name for m in reader.iter_metadata()]
    assert names == [METADATA_RECORD, 'rosbag2', 'rosbag2']  # rosbag2's: at open and at close
    assert [(t, m.pose.pose.position.x, list(m.pose.covariance)) for t, m in decoded['/odom']] \
        == [(t, m.pose.pose.position.x, list(m.pose.covariance)) for t, m in sent['/odom']]
    assert [(t, m.data) for t, m in decoded['/u']] == sent['/u']
    assert [m.data for _, m in decoded['/s']] == ['ünïcode ok']
    # and our own reader
    ours = open_bag(bag)
    assert ours.closed_cleanly and not ours.problems
    assert [m.data for m in ours.decode('/u')] == [v for _, v in sent['/u']]


def structure(value):
    """The shape of a YAML document: keys and value types, not values."""
    if isinstance(value, dict):
        return {k: structure(v) for k, v in value.items()}
    if isinstance(value, list):
        return [structure(value[0])] if value else []
    return type(value).__name__


def test_metadata_is_what_jazzy_writes(tmp_path):
    """Field by field as rosbags' rosbag2 writer (which Jazzy reads) writes it, version 9."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
    from rosbags.interfaces import QosTime
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = jazzy_typestore()
    ours = tmp_path / 'ours'
    write_sample(ours)
    theirs = tmp_path / 'theirs'
    infinite = QosTime(9223372036, 854775807)
    latched = Qos(QosHistory.UNKNOWN, 0, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
                  infinite, infinite, QosLiveliness.AUTOMATIC, infinite, False)
    best_effort = latched._replace(reliability=QosReliability.BEST_EFFORT,
                                   durability=QosDurability.VOLATILE)
    with Writer(theirs, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        w.set_custom_data('answer', '42')
        w.add_connection('/odom', 'nav_msgs/msg/Odometry', typestore=store,
                         offered_qos_profiles=[latched])
        w.add_connection('/u', 'std_msgs/msg/Float64', typestore=store,
                         offered_qos_profiles=[best_effort])
        w.add_connection('/s', 'std_msgs/msg/String', typestore=store)
    a = yaml.safe_load((ours / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    b = yaml.safe_load((theirs / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert structure(a) == structure(b)
    assert list(a) == ['version', 'storage_identifier', 'duration', 'starting_time',
                       'message_count', 'topics_with_message_count', 'compression_format',
                       'compression_mode', 'relative_file_paths', 'files', 'custom_data',
                       'ros_distro']
    assert a['version'] == 9 and a['storage_identifier'] == 'mcap'
    assert a['relative_file_paths'] == ['ours_0.mcap'] and a['files'][0]['path'] == 'ours_0.mcap'
    assert a['message_count'] == 101 == a['files'][0]['message_count']
    assert a['starting_time']['nanoseconds_since_epoch'] == 5 * 10**9
    assert a['duration']['nanoseconds'] == 6 * 10**9 - 5 * 10**9
    assert a['ros_distro'] == 'jazzy' and a['custom_data'] == {'answer': '42'}
    for ta, tb in zip(a['topics_with_message_count'], b['topics_with_message_count']):
        ma, mb = ta['topic_metadata'], tb['topic_metadata']
        assert ma['type_description_hash'] == mb['type_description_hash']
        assert ma['type_description_hash'].startswith('RIHS01_')
        assert ma['offered_qos_profiles'] == mb['offered_qos_profiles']
        assert (ma['name'], ma['type'], ma['serialization_format']) == (
            mb['name'], mb['type'], mb['serialization_format'])
    # the serialised metadata record inside the .mcap (rosbag2 reads its version from it)
    from mcap.reader import make_reader

    with open(ours / 'ours_0.mcap', 'rb') as f:
        record = {m.name: m.metadata for m in make_reader(f).iter_metadata()}['rosbag2']
    assert yaml.safe_load(record['serialized_metadata']) == a


def test_recorder_arguments_point_the_node_at_the_run():
    args = recorder_arguments(Path('/x/out/bag'), params_file='/x/out/params.yaml')
    assert args[0] == '--ros-args'
    assert 'output:=/x/out/bag' in args and 'use_sim_time:=true' in args
    assert 'params_file:=/x/out/params.yaml' in args and 'overwrite:=true' in args
    assert not any(a.startswith('executor:=') for a in args)   # the node's default
    assert 'executor:=events' in recorder_arguments('/x/bag', executor='events')


@pytest.mark.parametrize('name', ['paper_scenario_1', 'paper_scenario_2'])
def test_committed_bags_publish_stamped_messages_at_their_stamps(name):
    # publish time = the source stamp: true of the recorder's layout (log time = receive time)
    # and of the older one (log time = publish time = the stamp) the committed bags may have
    bag = open_bag(BAGS / name)
    assert bag.closed_cleanly and not bag.problems
    for topic in ('/robot/pose', '/obstacle/pose', '/odom', '/perception', '/cmd_vel',
                  '/perception/frame', '/avoidance/target', '/ground_truth/range'):
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in bag.decode(topic)]
        assert list(bag.publish_times(topic)) == stamps, topic
    assert list(bag.publish_times('/clock')) == [m.clock.sec * 10**9 + m.clock.nanosec
                                                 for m in bag.decode('/clock')]
    assert {VERSION_KEY, PARAMS_KEY, SCENARIO_KEY} <= set(bag.custom_data)
    size = sum(f.stat().st_size for f in (BAGS / name).iterdir())
    assert size < 2_000_000


# the recorder node -------------------------------------------------------------------------


def start_recorder(tmp_path, output, *extra):
    return NodeProcess('recorder', ['--ros-args', '-p', f'output:={output}', *extra],
                       tmp_path / 'recorder.log')


@pytest.mark.ros
@pytest.mark.parametrize('kind', ['events', 'single_threaded'])
def test_recorder_node_records_raw_messages_with_offered_qos_and_stamps(ros, tmp_path, kind):
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64, String

    from loom_avoid_ros.nodes.common import latched_qos, reliable_qos, sensor_qos, to_stamp

    context, executor = ros
    params = tmp_path / 'params.yaml'
    params.write_text('avoidance:\n  ros__parameters:\n    r: 0.7\n')
    out = tmp_path / 'rec'
    node = Node('publisher', context=context)
    executor.add_node(node)
    pubs = {'odom': node.create_publisher(Odometry, 'odom', latched_qos(100)),
            'u': node.create_publisher(Float64, 'avoidance/u_ca', sensor_qos()),
            's': node.create_publisher(String, 'avoidance/state', reliable_qos(10))}
    recorder = start_recorder(tmp_path, out, '-p', f'params_file:={params}', '-p',
                              'flush_period:=0.2', '-p', f'executor:={kind}')
    sent = []
    try:
        spin_until(executor, lambda: all(p.get_subscription_count() for p in pubs.values()), 30)
        for k in range(40):
            msg = Odometry()
            msg.header.stamp = to_stamp(2.0 + 0.02 * k)
            msg.header.frame_id = 'map'
            msg.pose.pose.position.x = 0.1 * k
            msg.pose.pose.orientation.w = 1.0
            pubs['odom'].publish(msg)
            sent.append(msg)
            pubs['u'].publish(Float64(data=float(k)))
            executor.spin_once(timeout_sec=0.005)
        pubs['s'].publish(String(data='done'))
        # the reliable topics are in the recorder's queue once it acknowledged them
        from rclpy.duration import Duration
        assert pubs['odom'].wait_for_all_acked(Duration(seconds=10))
        assert pubs['s'].wait_for_all_acked(Duration(seconds=10))
        t0 = time.monotonic()
        status = recorder.stop(grace=10.0)
        stop_time = time.monotonic() - t0
    finally:
        recorder.stop()
        executor.remove_node(node)
        node.destroy_node()
    assert status == 0, recorder.log_tail()
    assert stop_time < 3.0
    bag = open_bag(out)
    assert bag.closed_cleanly and not bag.problems
    odom = bag.topics['/odom']
    assert odom.count == 40 and odom.msgtype == 'nav_msgs/msg/Odometry'
    assert (odom.offered_qos[0]['reliability'], odom.offered_qos[0]['durability']) == (
        'reliable', 'transient_local')
    assert bag.topics['/avoidance/u_ca'].offered_qos[0]['reliability'] == 'best_effort'
    # the messages as published; the header stamps as publish times, the receive times (node
    # clock: wall time here) as log times, as rosbag2 writes them
    times, datas = bag.raw('/odom')
    assert [deserialize_message(d, Odometry) for d in datas] == sent
    assert list(bag.publish_times('/odom')) == [2_000_000_000 + 20_000_000 * k
                                                 for k in range(40)]
    assert abs(times[0] * 1e-9 - time.time()) < 120 and bag.backwards == 0
    # headerless: node clock (wall time here, no use_sim_time), in publication order
    # best effort: in publication order; on loopback all of them normally arrive, but the
    # QoS promises none, so only order and a clear majority are asserted
    got = [m.data for m in bag.decode('/avoidance/u_ca')]
    assert got == sorted(set(got)) and set(got) <= {float(k) for k in range(40)}
    assert len(got) >= 30, got
    assert abs(bag.raw('/avoidance/u_ca')[0][0] * 1e-9 - time.time()) < 120
    assert [m.data for m in bag.decode('/avoidance/state')] == ['done']
    assert bag.custom_data[PARAMS_KEY] == params.read_text()
    # rosbags and mcap agree
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader

    with Reader(out) as reader:
        assert sorted(c.topic for c in reader.connections) == [
            '/avoidance/state', '/avoidance/u_ca', '/odom']
        raw = [bytes(d) for c, _, d in reader.messages() if c.topic == '/odom']
    with open(out / 'rec_0.mcap', 'rb') as f:
        mcap_raw = [m.data for _, c, m in make_reader(f).iter_messages(topics=['/odom'])]
    assert raw == mcap_raw == datas  # the same bytes whoever reads them


@pytest.mark.ros
def test_unrecorded_topics_names_what_the_recorder_has_not_subscribed_yet(ros):
    """The sim's step 0 waits on this: a published loop topic the recorder misses."""
    from geometry_msgs.msg import TwistStamped
    from rclpy.node import Node
    from std_msgs.msg import Bool

    from loom_avoid_ros.nodes.common import latched_qos, unrecorded_topics

    context, executor = ros
    sim = Node('sim', context=context)
    avoidance = Node('avoidance', context=context)
    recorder = Node('recorder', context=context)
    for node in (sim, avoidance, recorder):
        executor.add_node(node)
    avoidance.create_publisher(TwistStamped, 'cmd_vel', latched_qos(100))
    avoidance.create_publisher(Bool, 'avoidance/engaged', latched_qos(100))
    loop = ['/cmd_vel', '/avoidance/engaged', '/perception']  # /perception: no publisher
    spin_until(executor, lambda: unrecorded_topics(sim, 'recorder', loop)
               == ['/avoidance/engaged', '/cmd_vel'], 30)
    sim.create_subscription(TwistStamped, 'cmd_vel', lambda _: None, latched_qos(100))
    # a subscription of another node is not the recorder's
    spin_until(executor, lambda: sim.count_subscribers('cmd_vel') == 1, 30)
    assert unrecorded_topics(sim, 'recorder', loop) == ['/avoidance/engaged', '/cmd_vel']
    recorder.create_subscription(TwistStamped, 'cmd_vel', lambda _: None, latched_qos(100))
    spin_until(executor, lambda: unrecorded_topics(sim, 'recorder', loop)
               == ['/avoidance/engaged'], 30)
    recorder.create_subscription(Bool, 'avoidance/engaged', lambda _: None, latched_qos(100))
    spin_until(executor, lambda: unrecorded_topics(sim, 'recorder', loop) == [], 30)


@pytest.mark.ros
def test_sigterm_also_closes_the_bag(ros, tmp_path):
    from rclpy.node import Node
    from std_msgs.msg import Bool

    from loom_avoid_ros.nodes.common import latched_qos

    context, executor = ros
    node = Node('publisher', context=context)
    executor.add_node(node)
    pub = node.create_publisher(Bool, 'ground_truth/collision', latched_qos(10))
    pub.publish(Bool(data=True))
    recorder = start_recorder(tmp_path, tmp_path / 'term')
    try:
        spin_until(executor, lambda: pub.get_subscription_count() >= 1, 30)
        spin_until(executor, lambda: 'recording /ground_truth/collision' in (
            tmp_path / 'recorder.log').read_text(), 10)
        os.killpg(recorder.process.pid, signal.SIGTERM)
        recorder.process.wait(10)
    finally:
        recorder.stop()
        executor.remove_node(node)
        node.destroy_node()
    assert recorder.returncode == 0, recorder.log_tail()
    bag = open_bag(tmp_path / 'term')
    assert bag.closed_cleanly
    assert [m.data for m in bag.decode('/ground_truth/collision')] == [True]  # latched history


@pytest.mark.ros
def test_recorder_killed_with_sigkill_leaves_a_recoverable_bag(ros, tmp_path):
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from rclpy.node import Node
    from rosbags.rosbag2 import Reader
    from sensor_msgs.msg import Range

    from loom_avoid_ros.cli import main
    from loom_avoid_ros.nodes.common import latched_qos, to_stamp

    context, executor = ros
    out = tmp_path / 'killed'
    node = Node('publisher', context=context)
    executor.add_node(node)
    pub = node.create_publisher(Range, 'ground_truth/range', latched_qos(100))
    recorder = start_recorder(tmp_path, out, '-p', 'flush_period:=0.2')
    sent_at = []
    try:
        spin_until(executor, lambda: pub.get_subscription_count() >= 1, 30)
        start = time.monotonic()
        k = 0
        while time.monotonic() - start < 1.5:
            msg = Range()
            msg.header.stamp = to_stamp(1.0 + 0.01 * k)
            msg.range = float(k)
            pub.publish(msg)
            sent_at.append(time.monotonic())
            k += 1
            executor.spin_once(timeout_sec=0.01)
        killed_at = time.monotonic()
        os.killpg(recorder.process.pid, signal.SIGKILL)
        recorder.process.wait(10)
    finally:
        recorder.stop()
        executor.remove_node(node)
        node.destroy_node()
    assert recorder.returncode == -signal.SIGKILL
    mcap_file = out / 'killed_0.mcap'
    assert mcap_file.is_file() and not (out / 'metadata.yaml').exists()
    # What the libraries do with it: rosbags refuses the folder (no metadata.yaml); mcap's
    # seeking reader has no summary to read; its stream reader yields the complete chunks.
    with pytest.raises(FileNotFoundError, match='metadata'):
        Reader(out)
    with open(mcap_file, 'rb') as f:
        with pytest.raises((McapError, ValueError, OSError)):
            make_reader(f).get_summary()
    # Ours: says so, and recovers every message up to the last flushed chunk, in order.
    bag = open_bag(out)
    assert not bag.closed_cleanly
    assert any('not closed cleanly' in p for p in bag.problems), bag.problems
    values = [m.range for m in bag.decode('/ground_truth/range')]
    assert values == [float(i) for i in range(len(values))]
    # flushed every 0.2 s: what was published 0.7 s before the kill is on disk (margin for load)
    due = sum(1 for t in sent_at if t < killed_at - 0.7)
    assert len(values) >= due > 0, (len(values), due, len(sent_at))
    # the command line reports it on one warning line and carries on
    assert main(['info', str(out)]) == 0


@pytest.mark.ros
@pytest.mark.slow
def test_the_demo_records_every_run_next_to_its_summary(tmp_path):
    from loom_avoid_ros.bag.data import RunData, run_parameters
    from loom_avoid_ros.bag.evaluate import compare_summaries, evaluate_run
    from loom_avoid_ros.core.scenario import dump_scenario, load_scenario, resolve_scenario
    from loom_avoid_ros.demo import run_loop

    short = load_scenario(resolve_scenario('paper_scenario_1')).with_changes(duration=5.0)
    scenario = dump_scenario(short, tmp_path / 'short.yaml')
    summary = run_loop(str(scenario), tmp_path / 'run', record=True)
    bag = open_bag(tmp_path / 'run' / 'bag')
    assert bag.closed_cleanly and summary['steps'] == 250
    assert bag.topics['/cmd_vel'].count == 250 and bag.topics['/robot/pose'].count == 250
    result = evaluate_run(RunData(bag), run_parameters(bag))
    recorded = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert compare_summaries(result.summary, recorded) == []
    assert result.agreement['omega']['max'] == 0.0
