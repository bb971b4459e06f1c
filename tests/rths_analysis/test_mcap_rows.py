"""Rows written into an MCAP bag at once against rosbags' writer message by message: the same bytes."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from rths_analysis import bag as bags
from rths_analysis import journal as journal_module
from rths_analysis.bag import BagWriter, write_samples
from rths_analysis.journal import write_bag
from rths_common.journal import JournalWriter
from rths_common.topics import ALL_TOPICS, CONTACT_HEEL, CONTACT_TOE, POSE, VECTOR

BATCHES = (1, 7, 1000, 2, 1990, 3)
"""Batches of samples cut anywhere, so that chunks close inside a batch and at its edges (some 6 chunks)."""


def planar(topics, n, rng):
    """Random values of each topic's planar form (poses, wrenches, vectors)."""
    width = {POSE: 3, VECTOR: 3}
    return {t.name: rng.normal(size=(n, 2 if t.name in (CONTACT_HEEL.name, CONTACT_TOE.name)
                                     else width.get(t.msgtype, 3))) for t in topics}


def written(path, storage, compression, values, topics):
    with BagWriter(path, storage, topics=topics, compression=compression) as bag:
        first = 0
        for n in BATCHES:
            write_samples(bag, first, 100_000, 'world', {k: v[first:first + n] for k, v in values.items()})
            first += n
        count = bag.count
    return sorted(p for p in path.rglob('*') if p.is_file()), count


@pytest.mark.parametrize('compression', ['none', 'zstd', 'lz4'])
def test_rows_at_once_are_the_bytes_of_one_message_at_a_time(tmp_path, monkeypatch, compression):
    topics = [t for t in ALL_TOPICS if t.msgtype != 'rosgraph_msgs/msg/Clock'][:12] + \
        [t for t in ALL_TOPICS if t.msgtype == 'rosgraph_msgs/msg/Clock']
    values = planar(topics, sum(BATCHES), np.random.default_rng(3))
    fast, fast_count = written(tmp_path / 'rows' / 'bag', 'mcap', compression, values, topics)
    monkeypatch.setattr(bags, 'write_rows', lambda *_: False)  # rosbags' own writer, one message at a time
    slow, slow_count = written(tmp_path / 'one' / 'bag', 'mcap', compression, values, topics)
    assert fast_count == slow_count == sum(BATCHES) * len(topics)
    assert [p.name for p in fast] == [p.name for p in slow] == ['bag.mcap', 'metadata.yaml']
    for mine, theirs in zip(fast, slow, strict=True):
        assert mine.read_bytes() == theirs.read_bytes(), mine.name
    with fast[0].open('rb') as file:
        summary = make_reader(file).get_summary()
    assert summary is not None and len(summary.chunk_indexes) >= 4  # chunks closed inside batches and between


def test_a_sqlite3_bag_is_written_one_message_at_a_time(tmp_path):
    topics = list(ALL_TOPICS[:3])
    values = planar(topics, sum(BATCHES), np.random.default_rng(4))
    files, count = written(tmp_path / 'db', 'sqlite3', 'none', values, topics)
    assert count == sum(BATCHES) * 3 and any(p.suffix == '.db3' for p in files)
    assert sum(len(data[0]) for data in bags.read_topics(tmp_path / 'db', [t.resolve('/rths') for t in topics])[0]
               .values()) == count


def test_a_journal_into_a_bag_at_once_is_the_bytes_of_one_message_at_a_time(tmp_path, monkeypatch):
    """The launcher's bag from the journals (`write_bag`): in batches, the bytes rosbags writes one by one."""
    topics = [t for t in ALL_TOPICS if t.msgtype != 'rosgraph_msgs/msg/Clock'][:12]
    values = planar(topics, sum(BATCHES), np.random.default_rng(5))
    source, count = written(tmp_path / 'source' / 'bag', 'mcap', 'zstd', values, topics)
    journal = tmp_path / 'bag.journal'
    with Reader(source[0].parent) as reader, JournalWriter(journal, [t.name for t in topics]) as writer:
        names = {t.resolve(): t.name for t in topics}
        for conn, stamp, raw in reader.messages():
            writer.add(names[conn.topic], stamp, bytes(raw))
    seen: list[int] = []
    counts = write_bag(journal, tmp_path / 'rows' / 'bag', 'mcap', '/rths', seen.append, every=10_000)
    assert counts == {t.name: sum(BATCHES) for t in topics} and seen == [10_000, 20_000, 30_000]
    monkeypatch.setattr(journal_module, 'write_messages', lambda *_: None)
    assert write_bag(journal, tmp_path / 'one' / 'bag', 'mcap', '/rths') == counts
    for name in ('bag.mcap', 'metadata.yaml'):
        assert (tmp_path / 'rows' / 'bag' / name).read_bytes() == (tmp_path / 'one' / 'bag' / name).read_bytes()
    assert count == sum(counts.values())
