"""Recovery of cut bags, counted exactly: a file cut at a known place keeps exactly the
messages of the chunks that are complete before the cut -- not one chunk fewer, not "some".

The expected counts come from the complete file's own summary (chunk indexes) and each chunk
decoded on its own, independently of the scanner in bag/read.py.
"""

import io
from pathlib import Path
import shutil

import pytest

from loom_avoid_ros.bag.read import open_bag
from loom_avoid_ros.core.errors import BagError

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / 'bags' / 'paper_scenario_1'
MCAP = BAG / 'bag_0.mcap'


def chunk_layout(path):
    """[(start, end of the chunk record, end of its message indexes, [(channel, time, data)])]."""
    from mcap.reader import make_reader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    data = path.read_bytes()
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    layout = []
    for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        start = index.chunk_start_offset
        end = start + index.chunk_length
        record = next(iter(StreamReader(io.BytesIO(data[start:end]), skip_magic=True,
                                        emit_chunks=True).records))
        assert isinstance(record, Chunk)
        messages = [(m.channel_id, m.log_time, m.data) for m in breakup_chunk(record)
                    if isinstance(m, Message)]
        layout.append((start, end, end + index.message_index_length, messages))
    return layout, summary


@pytest.fixture(scope='module')
def layout():
    chunks, summary = chunk_layout(MCAP)
    # the committed bag has several chunks, each with messages, and nothing outside chunks
    assert len(chunks) >= 4 and all(c[3] for c in chunks)
    assert sum(len(c[3]) for c in chunks) == summary.statistics.message_count
    return chunks, summary


def cut(tmp_path, size, *, metadata):
    """The bag with its .mcap cut to ``size`` bytes, with or without metadata.yaml."""
    bag = tmp_path / f'cut_{size}_{"meta" if metadata else "killed"}'
    bag.mkdir()
    if metadata:
        shutil.copy(BAG / 'metadata.yaml', bag / 'metadata.yaml')
    (bag / 'bag_0.mcap').write_bytes(MCAP.read_bytes()[:size])
    return bag


def cases(chunks):
    """(name, cut size, complete chunks before the cut) at every chunk's edges."""
    out = []
    for k, (_start, end, indexes_end, _) in enumerate(chunks):
        nxt = chunks[k + 1][0] if k + 1 < len(chunks) else None
        out += [(f'chunk {k} lacks its last byte', end - 1, k),
                (f'right after chunk {k}', end, k + 1),
                (f'after chunk {k} and its message indexes', indexes_end, k + 1)]
        if nxt is not None:
            middle = (nxt + chunks[k + 1][1]) // 2
            out.append((f'middle of chunk {k + 1}', middle, k + 1))
    return out


@pytest.mark.parametrize('metadata', [False, True], ids=['killed recorder', 'truncated'])
def test_a_cut_file_keeps_exactly_the_complete_chunks(layout, tmp_path, metadata):
    chunks, summary = layout
    channels = {c.id: c.topic for c in summary.channels.values()}
    checked = 0
    for name, size, complete in cases(chunks):
        path = cut(tmp_path, size, metadata=metadata)
        expected = [m for c in chunks[:complete] for m in c[3]]
        if not expected:
            with pytest.raises(BagError, match='nothing to recover'):
                open_bag(path, recover=True)
            continue
        if metadata:  # metadata.yaml says it was closed: an error unless recovery is asked for
            with pytest.raises(BagError, match='truncated'):
                open_bag(path)
        bag = open_bag(path, recover=metadata)
        assert not bag.closed_cleanly, name
        assert bag.message_count == len(expected), (name, bag.message_count, len(expected))
        per_topic = {}
        for channel, _, _ in expected:
            per_topic[channels[channel]] = per_topic.get(channels[channel], 0) + 1
        assert {t: info.count for t, info in bag.topics.items() if info.count} == per_topic, name
        # the very messages, byte for byte, and the span the warning names
        for topic in per_topic:
            times, datas = bag.raw(topic)
            want = [(t, d) for ch, t, d in expected if channels[ch] == topic]
            assert list(zip(times.tolist(), datas)) == want, (name, topic)
        assert bag.end_ns == max(t for _, t, _ in expected), name
        assert f'{len(expected)} messages' in ' '.join(bag.problems), (name, bag.problems)
        checked += 1
    assert checked >= 3 * len(chunks) - 1


def test_the_complete_file_holds_every_message_of_every_chunk(layout):
    chunks, summary = layout
    bag = open_bag(BAG)
    assert bag.closed_cleanly and not bag.problems
    assert bag.message_count == sum(len(c[3]) for c in chunks) == summary.statistics.message_count
