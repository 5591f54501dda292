"""Bad input to replay, evaluate and plot: one ``error:`` line naming the file, exit status 2.

Never a traceback, never a figure or a result claimed for input that is not a usable bag.
"""

from pathlib import Path
import shutil
import subprocess
import sys

import pytest

from loom_avoid_ros.cli import main
from loom_avoid_ros.bag.read import open_bag
from loom_avoid_ros.bag.record import BagWriter, qos_dict
from loom_avoid_ros.bag.schema import jazzy_typestore

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / 'bags' / 'paper_scenario_1'
COMMANDS = ['evaluate', 'plot', 'replay']


def missing(tmp):
    return tmp / 'no_such_bag', 'no such file or folder', tmp / 'no_such_bag'


def empty_folder(tmp):
    (tmp / 'empty').mkdir()
    (tmp / 'empty' / 'notes.txt').write_text('not a bag')
    return tmp / 'empty', 'not a bag', tmp / 'empty'


def text_file(tmp):
    (tmp / 'notes.txt').write_text('not a bag')
    return tmp / 'notes.txt', 'not a bag', tmp / 'notes.txt'


def junk_metadata(tmp):
    (tmp / 'junk').mkdir()
    (tmp / 'junk' / 'metadata.yaml').write_text('just: [a, mapping]\n')
    return tmp / 'junk', 'not a rosbag2 metadata file', tmp / 'junk' / 'metadata.yaml'


def sqlite_bag(tmp):
    (tmp / 'db3').mkdir()
    text = (BAG / 'metadata.yaml').read_text().replace('storage_identifier: mcap',
                                                       'storage_identifier: sqlite3')
    (tmp / 'db3' / 'metadata.yaml').write_text(text)
    return tmp / 'db3', "storage 'sqlite3' is not supported", tmp / 'db3' / 'metadata.yaml'


def truncated(tmp):
    bag = tmp / 'truncated'
    shutil.copytree(BAG, bag)
    data = (bag / 'bag_0.mcap').read_bytes()
    (bag / 'bag_0.mcap').write_bytes(data[:int(len(data) * 0.6)])
    return bag, 'truncated', bag / 'bag_0.mcap'


def corrupt(tmp):
    from mcap.reader import make_reader

    bag = tmp / 'corrupt'
    shutil.copytree(BAG, bag)
    path = bag / 'bag_0.mcap'
    with open(path, 'rb') as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    # the middle of the second chunk's compressed records, wherever the writer put it
    chunk = chunks[1]
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data = bytearray(path.read_bytes())
    data[middle:middle + 64] = bytes(64)
    path.write_bytes(bytes(data))
    return bag, 'corrupt', path


def not_mcap(tmp):
    (tmp / 'fake.mcap').write_bytes(b'PK\x03\x04 this is a zip file, not an mcap' * 10)
    return tmp / 'fake.mcap', 'not an MCAP file', tmp / 'fake.mcap'


def without_topics(tmp):
    store = jazzy_typestore()
    from rosbags.typesys.stores.ros2_jazzy import std_msgs__msg__String as String

    with BagWriter(tmp / 'chatter') as w:
        c = w.add_topic('/chatter', 'std_msgs/msg/String', [qos_dict()])
        w.write(c, 10**9, store.serialize_cdr(String(data='hi'), 'std_msgs/msg/String'))
    return tmp / 'chatter', 'topic /robot/pose', tmp / 'chatter'


def unknown_type(tmp):
    bag = tmp / 'unknown'
    with BagWriter(bag) as w:
        for topic in ('/robot/pose', '/obstacle/pose', '/odom'):
            c = w.add_topic(topic, 'foo_msgs/msg/Pose', [qos_dict()],
                            definition=('', 'RIHS01_' + '0' * 64))
            w.write(c, 10**9, b'\x00\x01\x00\x00' + bytes(16))
    return bag, 'unknown message type', bag


INPUTS = [missing, empty_folder, text_file, junk_metadata, sqlite_bag, truncated, corrupt,
          not_mcap, without_topics, unknown_type]


def arguments(command, path, tmp):
    if command == 'plot':
        return ['plot', str(path), '--out', str(tmp / 'figs'), '--figures', 'trajectories']
    if command == 'replay':
        return ['replay', str(path), '--topics', '/robot/pose']
    return ['evaluate', str(path)]


@pytest.mark.parametrize('command', COMMANDS)
@pytest.mark.parametrize('make', INPUTS, ids=[f.__name__ for f in INPUTS])
def test_bad_input_is_one_error_line_naming_the_file(make, command, tmp_path, capsys):
    path, what, named = make(tmp_path)
    status = main(arguments(command, path, tmp_path))
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert status == 2, (out, err)
    assert len(lines) == 1 and lines[0].startswith('error: '), err
    assert str(named) in lines[0] and what in lines[0], lines[0]
    assert 'wrote' not in out and 'published' not in out
    assert not (tmp_path / 'figs').exists() or not any((tmp_path / 'figs').iterdir())


@pytest.mark.parametrize('make', [truncated, corrupt, unknown_type, without_topics],
                         ids=['truncated', 'corrupt', 'unknown_type', 'without_topics'])
def test_a_real_process_prints_no_traceback(make, tmp_path):
    path, what, named = make(tmp_path)
    result = subprocess.run([sys.executable, '-m', 'loom_avoid_ros', 'evaluate', str(path)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert 'Traceback' not in result.stderr
    assert result.stderr.count('\n') == 1 and result.stderr.startswith('error: ')
    assert str(named) in result.stderr and what in result.stderr


def test_recover_uses_what_a_damaged_file_still_holds(tmp_path, capsys):
    path, _, _ = truncated(tmp_path)
    bag = open_bag(path, recover=True)
    assert not bag.closed_cleanly and 0 < bag.topics['/cmd_vel'].count < 1000
    assert main(['evaluate', str(path), '--recover']) == 0
    out, err = capsys.readouterr()
    assert err.startswith('warning: ') and 'truncated' in err and 'PARTIAL' in out
    path, _, _ = corrupt(tmp_path)
    assert main(['info', str(path), '--recover']) == 0


def test_wrong_type_on_a_needed_topic_is_named(tmp_path, capsys):
    store = jazzy_typestore()
    from rosbags.typesys.stores.ros2_jazzy import std_msgs__msg__String as String

    with BagWriter(tmp_path / 'strings') as w:
        for topic in ('/robot/pose', '/obstacle/pose'):
            c = w.add_topic(topic, 'std_msgs/msg/String', [qos_dict()])
            w.write(c, 10**9, store.serialize_cdr(String(data='x'), 'std_msgs/msg/String'))
    assert main(['plot', str(tmp_path / 'strings'), '--out', str(tmp_path / 'f'),
                 '--figures', 'trajectories']) == 2
    err = capsys.readouterr().err
    assert 'topic /robot/pose has type std_msgs/msg/String' in err
    assert 'nav_msgs/msg/Odometry' in err


def test_bad_options_are_one_error_line(tmp_path, capsys):
    for argv in (['replay', str(BAG), '--rate', '0'],
                 ['replay', str(BAG), '--remap', 'nonsense'],
                 ['replay', str(BAG), '--topics', '/odom', '--remap', '/nope:=/x'],
                 ['evaluate', str(BAG), '-p', 'engage_ttc:=-3'],
                 ['evaluate', str(BAG), '--params', str(tmp_path / 'missing.yaml')],
                 ['evaluate', str(BAG), '--map', 'wheels:=/odom'],
                 ['plot', str(BAG), '--out', str(tmp_path), '--figures', 'histogram']):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count('\n') == 1 and err.startswith('error: '), (argv, err)
