"""Reading bags back: the pattern walk of MCAP chunks and the decoding of whole arrays give what the record-by-record
walk and the per-message decoding give, on our bags and on bags whose pattern breaks, is cut short or is foreign."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.writer import CompressionType, Writer

from rths_analysis import bag as bags
from rths_analysis import mcap_walk
from rths_analysis.bag import BagWriter, decode_topics, read_raw, read_topics, write_samples
from rths_common import cdr
from rths_common.topics import ALL_TOPICS, CLOCK
from tests.rths_analysis.test_bag import short_run
from tests.rths_analysis.test_mcap_rows import planar

POSE, WRENCH = 'geometry_msgs/msg/PoseStamped', 'geometry_msgs/msg/WrenchStamped'
VECTOR = 'geometry_msgs/msg/Vector3Stamped'


@pytest.fixture
def walked(monkeypatch):
    """Counts the messages the pattern walk verified, by topic."""
    counts: dict[str, int] = {}
    append = mcap_walk._append

    def counting(data, start, prefix, stride, periods, pattern, topic_of, out):
        for channel, _ in pattern:
            if channel in topic_of:
                counts[topic_of[channel]] = counts.get(topic_of[channel], 0) + periods
        append(data, start, prefix, stride, periods, pattern, topic_of, out)

    monkeypatch.setattr(mcap_walk, '_append', counting)
    return counts


def same_both_ways(path: Path, monkeypatch, optional=None):
    """read_raw and read_topics by the pattern walk equal the record-by-record walk's and per-message decoding's."""
    raws, types, truncated = read_raw(path, [], optional)
    signals, cut = read_topics(path, [], list(types) if optional is None else optional)
    monkeypatch.setattr(bags, 'FAST_WALK', False)
    slow_raws, slow_types, slow_truncated = read_raw(path, [], optional)
    monkeypatch.setattr(bags, 'FAST_WALK', True)
    assert (types, truncated, cut) == (slow_types, slow_truncated, slow_truncated)
    assert list(raws) == list(slow_raws) and all(raws[k] == slow_raws[k] for k in raws)
    expected = decode_topics(path, slow_raws, slow_types)  # cdr.decode_many of each topic's list
    assert list(signals) == list(expected)
    for name, (stamps, values) in expected.items():
        got_stamps, got_values = signals[name]
        assert (got_stamps.dtype, got_values.dtype, got_values.shape) == (stamps.dtype, values.dtype, values.shape)
        assert got_stamps.tobytes() == stamps.tobytes() and got_values.tobytes() == values.tobytes(), name
    return raws, signals, truncated


def test_an_engine_runs_bag_is_walked_by_its_pattern(tmp_path, monkeypatch, walked):
    out = short_run(tmp_path, 'mcap')
    raws, signals, truncated = same_both_ways(out, monkeypatch)
    assert truncated is None and {len(v) for v in raws.values()} == {2501}
    assert sum(walked.values()) > 0.95 * sum(len(v) for v in raws.values())  # nearly no record walked in Python
    assert all(np.array_equal(s, np.arange(2501) * 100_000) for s, _ in signals.values())


def synthetic(path: Path, compression: CompressionType, chunk_size: int) -> dict[str, list[bytes]]:
    """A bag written by the mcap library (channels inside chunks) whose pattern breaks: a message of another
    length, an exchange missing a topic, a topic twice in one exchange, a channel defined midway, a big-endian one."""
    layouts = {'/a': cdr.StampedLayout('world', 7), '/b': cdr.StampedLayout('world', 6),
               '/c': cdr.StampedLayout('world', 3), '/d': cdr.StampedLayout('world', 6)}
    types = {'/a': POSE, '/b': WRENCH, '/c': VECTOR, '/d': WRENCH, '/clock': CLOCK}
    expected: dict[str, list[bytes]] = {name: [] for name in types}
    rng = np.random.default_rng(5)
    with path.open('wb') as stream:
        writer = Writer(stream, chunk_size=chunk_size, compression=compression)
        writer.start('ros2', 'test')
        schemas = {t: writer.register_schema(t, 'ros2msg', b'') for t in sorted(set(types.values()))}
        channels = {name: writer.register_channel(name, 'cdr', schemas[types[name]]) for name in types if name != '/d'}
        for k in range(1200):
            stamp = k * 100_000
            if k == 700:
                channels['/d'] = writer.register_channel('/d', 'cdr', schemas[WRENCH])
            names = [n for n in ('/clock', '/a', '/b', '/c', '/d') if n in channels]
            if k == 400:
                names.remove('/b')
            if k == 500:
                names.append('/c')
            for name in names:
                if name == '/clock':
                    data = cdr.encode_clock(stamp)
                elif k == 300 and name == '/a':
                    data = cdr.StampedLayout('left_foot', 7).encode(stamp, rng.normal(size=7))
                elif k == 900 and name == '/c':
                    data = b'\x00\x00\x00\x00' + layouts['/c'].encode(stamp, (1.0, 2.0, 3.0))[4:]  # declared big
                else:
                    data = layouts[name].encode(stamp, rng.normal(size=layouts[name].n_doubles))
                writer.add_message(channels[name], stamp, data, stamp, k)
                expected[name].append(data)
        writer.finish()
    return expected


@pytest.mark.parametrize('compression', [CompressionType.NONE, CompressionType.ZSTD, CompressionType.LZ4])
@pytest.mark.parametrize('chunk_size', [6000, 1 << 20])  # chunks too short for a pattern, and one long chunk
def test_a_bag_whose_pattern_breaks_midway_reads_the_same(tmp_path, monkeypatch, walked, compression, chunk_size):
    path = tmp_path / 'broken.mcap'
    expected = synthetic(path, compression, chunk_size)
    raws, signals, truncated = same_both_ways(path, monkeypatch)
    assert truncated is None and raws == expected
    if chunk_size > 6000:  # the walk found the pattern again after each break
        assert walked.get('/d', 0) > 300 and walked['/a'] > 1000
    assert np.array_equal(signals['/a'][0], np.arange(1200) * 100_000)
    assert len(signals['/c'][0]) == 1201  # a topic twice in one exchange


def test_a_file_cut_short_reads_the_same_up_to_its_cut(tmp_path, monkeypatch):
    whole = (short_run(tmp_path, 'mcap') / 'bag' / 'bag.mcap').read_bytes()
    for cut in (9, 300, len(whole) // 3, len(whole) // 2 + 7, len(whole) - 100):
        path = tmp_path / f'cut{cut}.mcap'
        path.write_bytes(whole[:cut])
        raws, _, truncated = same_both_ways(path, monkeypatch)
        assert truncated is not None and 'ends inside a record' in truncated
        assert len({len(v) for v in raws.values()}) <= 2  # cut between chunks: some topics one exchange longer


@pytest.mark.parametrize('compression', ['none', 'zstd', 'lz4'])
def test_a_bag_of_rosbags_own_writer_reads_the_same(tmp_path, monkeypatch, compression):
    topics = [t for t in ALL_TOPICS if t.msgtype != CLOCK][:6] + [t for t in ALL_TOPICS if t.msgtype == CLOCK]
    values = planar(topics, 3000, np.random.default_rng(6))
    monkeypatch.setattr(bags, 'write_rows', lambda *_: False)  # one message at a time
    with BagWriter(tmp_path / 'bag', 'mcap', topics=topics, compression=compression) as bag:
        write_samples(bag, 0, 100_000, 'world', values)
    raws, signals, _ = same_both_ways(tmp_path / 'bag', monkeypatch)
    assert {len(v) for v in raws.values()} == {3000}
    pose = next(t for t in topics if t.msgtype == POSE)
    assert np.array_equal(signals[pose.resolve()][1][:, :2], values[pose.name][:, :2])
    raws, _, _ = same_both_ways(tmp_path / 'bag', monkeypatch, optional=[pose.resolve()])
    assert list(raws) == [pose.resolve()]


def test_decode_many_of_odd_messages_decodes_each():
    layout = cdr.StampedLayout('world', 3)
    little = [layout.encode(k, (k, 2.0, 3.0)) for k in range(4)]
    big = b'\x00\x00\x00\x00' + b''.join(  # a big-endian message of the same length
        v.to_bytes(4, 'big') for v in (7, 6, 6)) + b'world' + bytes(7) + np.array([1.5, 2.5, 3.5], '>f8').tobytes()
    odd = cdr.StampedLayout('platform_base', 3).encode(9, (1, 2, 3))
    assert len(big) == layout.size != len(odd)
    for messages in ([big, *little], [*little, big], [*little, odd], little):
        stamps, values = cdr.decode_many(messages, 3)
        each = [cdr.decode_stamped(m, 3) for m in messages]
        assert stamps.tolist() == [e[0] for e in each] and values.tolist() == [list(e[2]) for e in each]
    assert cdr.decode_many([big], 3)[0][0] == 7 * 10**9 + 6
    rows = np.frombuffer(b''.join(little), np.uint8).reshape(4, -1)
    assert cdr.decode_rows(rows, 3) is not None and cdr.clock_stamps(rows) is not None
    assert cdr.decode_rows(np.frombuffer(big + b''.join(little), np.uint8).reshape(5, -1), 3) is None
