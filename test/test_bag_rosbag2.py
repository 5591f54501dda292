"""Bags as rosbag2 (Jazzy) writes them: receive-time log times in file order, source stamps as
publish times, the ``rosbag2`` metadata record at open and at close, and reindexed bags."""

import os
from pathlib import Path
import shutil
import signal
import time

import pytest
import yaml

from loom_avoid_ros.bag.read import open_bag
from loom_avoid_ros.bag.record import (METADATA_RECORD, PARAMS_KEY, ROSBAG2_RECORD, VERSION_KEY,
                                       BagWriter, qos_dict)
from loom_avoid_ros.bag.schema import jazzy_typestore

from conftest import spin_until
from test_bag_record import start_recorder  # one recorder launcher for the bag tests

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / 'bags'


def file_records(mcap_file):
    """(messages in file order as (topic, log_time, publish_time, data), metadata records)."""
    from mcap.exceptions import EndOfFile
    from mcap.records import Channel, Chunk, Message, Metadata
    from mcap.stream_reader import StreamReader, breakup_chunk

    channels, messages, metadata = {}, [], []

    def take(record):
        if isinstance(record, Channel):
            channels[record.id] = record.topic
        elif isinstance(record, Message):
            messages.append((channels[record.channel_id], record.log_time,
                             record.publish_time, record.data))

    with open(mcap_file, 'rb') as f:
        try:
            for record in StreamReader(f, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    for inner in breakup_chunk(record):
                        take(inner)
                elif isinstance(record, Metadata):
                    metadata.append((record.name, dict(record.metadata)))
                else:
                    take(record)
        except EndOfFile:
            pass  # a killed bag ends inside a record
    return messages, metadata


def rosbag2_records(metadata):
    return [yaml.safe_load(m['serialized_metadata']) for name, m in metadata
            if name == ROSBAG2_RECORD]


def stamp_ns(msg):
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


# the writer --------------------------------------------------------------------------------


def test_writer_writes_the_rosbag2_record_at_open_and_at_close(tmp_path):
    from rosbags.typesys.stores.ros2_jazzy import std_msgs__msg__Float64 as Float64

    store = jazzy_typestore()
    path = tmp_path / 'b'
    w = BagWriter(path, custom_data={'who': 'test'})
    ch = w.add_topic('/u', 'std_msgs/msg/Float64', [qos_dict()])
    for k in range(5):
        w.write(ch, 10**9 + k, store.serialize_cdr(Float64(data=k), 'std_msgs/msg/Float64'),
                publish_time_ns=5 * 10**8 + k)
    w.flush()
    # as a kill leaves it: the record written at open is on disk, with custom data and distro
    _, metadata = file_records(path / 'b_0.mcap')
    opened = rosbag2_records(metadata)
    assert len(opened) == 1
    info = opened[0]['rosbag2_bagfile_information'] if 'rosbag2_bagfile_information' in \
        opened[0] else opened[0]
    assert info['custom_data'] == {'who': 'test'} and info['ros_distro'] == 'jazzy'
    assert info['message_count'] == 0 and info['storage_identifier'] == 'mcap'
    w.close()
    messages, metadata = file_records(path / 'b_0.mcap')
    records = rosbag2_records(metadata)
    assert len(records) == 2 and records[-1]['message_count'] == 5
    assert [n for n, _ in metadata] == [METADATA_RECORD, ROSBAG2_RECORD, ROSBAG2_RECORD]
    bag = open_bag(path)
    assert bag.storage_metadata['message_count'] == 5
    assert bag.storage_metadata == yaml.safe_load(
        (path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert list(bag.raw('/u')[0]) == [10**9 + k for k in range(5)]
    assert list(bag.publish_times('/u')) == [5 * 10**8 + k for k in range(5)]
    assert [p for _, _, p, _ in messages] == [5 * 10**8 + k for k in range(5)]


def test_writer_counts_log_times_that_go_back(tmp_path):
    from rosbags.typesys.stores.ros2_jazzy import std_msgs__msg__Float64 as Float64

    store = jazzy_typestore()
    with BagWriter(tmp_path / 'b') as w:
        ch = w.add_topic('/u', 'std_msgs/msg/Float64', [qos_dict()])
        for t in (3, 1, 2, 2, 5):
            w.write(ch, t, store.serialize_cdr(Float64(data=t), 'std_msgs/msg/Float64'))
        assert w.backwards == 1
    bag = open_bag(tmp_path / 'b')
    assert bag.backwards == 1
    assert list(bag.publish_times('/u')) == [3, 1, 2, 2, 5]  # default: the log time


# the recorder node -------------------------------------------------------------------------


@pytest.mark.ros
def test_recorder_logs_receive_times_in_file_order_and_stamps_as_publish_times(ros, tmp_path):
    from nav_msgs.msg import Odometry
    from rclpy.duration import Duration
    from rclpy.node import Node
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64

    from loom_avoid_ros.nodes.common import reliable_qos, to_stamp

    context, executor = ros
    out = tmp_path / 'rec'
    node = Node('publisher', context=context)
    executor.add_node(node)
    pubs = {'odom': node.create_publisher(Odometry, 'odom', reliable_qos(100)),
            'robot': node.create_publisher(Odometry, 'robot/pose', reliable_qos(100)),
            'u': node.create_publisher(Float64, 'avoidance/u_tr', reliable_qos(100))}
    recorder = start_recorder(tmp_path, out)
    try:
        spin_until(executor, lambda: all(p.get_subscription_count() for p in pubs.values()), 30)
        for k in range(30):
            # two stamped streams whose stamps interleave out of order (one runs backwards,
            # one is a second late), as trackers on different clocks do
            for key, t in (('odom', 2.0 + 0.02 * k), ('robot', 3.0 - 0.02 * k)):
                msg = Odometry()
                msg.header.stamp = to_stamp(t)
                msg.pose.pose.orientation.w = 1.0
                pubs[key].publish(msg)
            pubs['u'].publish(Float64(data=float(k)))
            executor.spin_once(timeout_sec=0.002)
        for p in pubs.values():
            assert p.wait_for_all_acked(Duration(seconds=10))
        status = recorder.stop(grace=10.0)
    finally:
        recorder.stop()
        executor.remove_node(node)
        node.destroy_node()
    assert status == 0, recorder.log_tail()
    messages, _ = file_records(out / 'rec_0.mcap')
    assert len(messages) == 90
    log_times = [t for _, t, _, _ in messages]
    assert all(b >= a for a, b in zip(log_times, log_times[1:])), 'log time went back'
    stamps_in_file_order = []
    for topic, log_time, publish_time, data in messages:
        if topic in ('/odom', '/robot/pose'):
            stamp = stamp_ns(deserialize_message(data, Odometry))
            assert publish_time == stamp, topic
            stamps_in_file_order.append(stamp)
        else:
            assert publish_time == log_time  # no stamp: the receive time
    # the stamps themselves go back in file order: logged at them (the old layout), a reader
    # without the summary would replay out of order -- the receive times do not
    assert any(b < a for a, b in zip(stamps_in_file_order, stamps_in_file_order[1:]))
    # wall clock here (no use_sim_time): receive times are now, not the 2-3 s stamps
    assert abs(log_times[0] * 1e-9 - time.time()) < 120
    bag = open_bag(out)
    assert bag.backwards == 0 and bag.closed_cleanly and not bag.problems
    assert [stamp_ns(m) for m in bag.decode('/robot/pose')] == list(
        bag.publish_times('/robot/pose'))


@pytest.mark.ros
def test_killed_recording_keeps_custom_data_and_distro_and_reads_after_reindex(ros, tmp_path):
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from loom_avoid_ros.cli import main
    from loom_avoid_ros.nodes.common import reliable_qos

    context, executor = ros
    params = tmp_path / 'params.yaml'
    params.write_text('avoidance:\n  ros__parameters:\n    r: 0.6\n')
    out = tmp_path / 'killed'
    node = Node('publisher', context=context)
    executor.add_node(node)
    pub = node.create_publisher(Float64, 'avoidance/u_ca', reliable_qos(100))
    recorder = start_recorder(tmp_path, out, '-p', f'params_file:={params}',
                              '-p', 'flush_period:=0.1')
    mcap_file = out / 'killed_0.mcap'
    try:
        spin_until(executor, lambda: pub.get_subscription_count() >= 1, 30)
        for k in range(20):
            pub.publish(Float64(data=float(k)))
            executor.spin_once(timeout_sec=0.01)
        # the recorder has flushed a chunk with messages (or the deadline says why not)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not file_records(mcap_file)[0]:
            executor.spin_once(timeout_sec=0.05)
        os.killpg(recorder.process.pid, signal.SIGKILL)
        recorder.process.wait(10)
    finally:
        recorder.stop()
        executor.remove_node(node)
        node.destroy_node()
    assert recorder.returncode == -signal.SIGKILL
    assert not (out / 'metadata.yaml').exists()
    messages, metadata = file_records(mcap_file)
    assert messages, 'nothing flushed before the kill'
    records = rosbag2_records(metadata)
    assert len(records) == 1  # the one written at open; the one at close never came
    info = records[0]
    assert info['ros_distro'] == 'jazzy'
    assert info['custom_data'][PARAMS_KEY] == params.read_text()
    assert VERSION_KEY in info['custom_data']
    # what ros2 bag reindex leaves (from the record): no file list, message counts from the
    # file; ours is written the same way, and info reads it
    reindexed = dict(info, relative_file_paths=[], files=[], custom_data=None,
                     message_count=len(messages))
    (out / 'metadata.yaml').write_text(yaml.safe_dump(
        {'rosbag2_bagfile_information': reindexed}))
    bag = open_bag(out)
    assert not bag.closed_cleanly
    assert any('reindex' in p for p in bag.problems), bag.problems
    assert bag.custom_data[PARAMS_KEY] == params.read_text()  # from the records
    assert [m.data for m in bag.decode('/avoidance/u_ca')] == [
        float(k) for k in range(len(messages))]
    assert main(['info', str(out)]) == 0


@pytest.mark.parametrize('layout', ['no files', 'no file list at all'])
def test_info_and_evaluate_accept_a_reindexed_bag(tmp_path, layout):
    from loom_avoid_ros.bag.data import RunData, run_parameters
    from loom_avoid_ros.bag.evaluate import evaluate_run
    from loom_avoid_ros.cli import main

    source = BAGS / 'paper_scenario_2'
    copy = tmp_path / 'paper_scenario_2'
    shutil.copytree(source, copy)
    meta = yaml.safe_load((copy / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    info['files'] = []
    info['custom_data'] = None  # rosbag2 issue 1699: reindex drops it
    info['ros_distro'] = ''
    if layout == 'no file list at all':
        info['relative_file_paths'] = []
        info['storage_identifier'] = ''  # rosbag2 issue 2175
    (copy / 'metadata.yaml').write_text(yaml.safe_dump(meta))
    original, bag = open_bag(source), open_bag(copy)
    assert bag.closed_cleanly and bag.custom_data == original.custom_data
    assert any('reindex' in p for p in bag.problems)
    assert main(['info', str(copy)]) == 0
    got = evaluate_run(RunData(bag), run_parameters(bag))
    want = evaluate_run(RunData(original), run_parameters(original))
    assert got.summary == want.summary and got.steps == want.steps == 1000
    assert got.agreement['omega']['max'] == 0.0


def test_a_metadata_file_without_files_and_without_mcap_is_one_clear_error(tmp_path):
    from loom_avoid_ros.core.errors import BagError

    folder = tmp_path / 'empty'
    folder.mkdir()
    (folder / 'metadata.yaml').write_text(yaml.safe_dump({'rosbag2_bagfile_information': {
        'version': 9, 'storage_identifier': 'mcap', 'relative_file_paths': [], 'files': []}}))
    with pytest.raises(BagError, match='lists no files and the folder has no .mcap'):
        open_bag(folder)
