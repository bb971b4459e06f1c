"""The bag from journals merged with numpy: byte for byte the record-by-record merge's, whatever the journals hold."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader

from rths_analysis import journal as journal_module
from rths_analysis import journal_merge
from rths_analysis.errors import JournalError
from rths_analysis.journal import write_bag
from rths_analysis.journal_merge import walk_records
from rths_bringup.runs import create_run_dir, simulate
from rths_common.journal import JournalWriter
from rths_common.topics import TOPICS
from tests.support import scenario

Message = tuple[str, int, bytes]
NODES = ([t.name for t in TOPICS[:4]], [t.name for t in TOPICS[4:9]], [t.name for t in TOPICS[9:]])
"""The loop's topics journaled by three processes, as under the launcher (each its outputs)."""


@pytest.fixture(scope='module')
def messages(tmp_path_factory: pytest.TempPathFactory) -> list[Message]:
    """An in-process run's messages (npc, 201 exchanges of 11 topics), in its bag's order."""
    out = tmp_path_factory.mktemp('engine') / 'sim'
    create_run_dir(out, overwrite=False)
    simulate(scenario('npc', 'run.t_stop=0.02'), out, scenario='npc', storage='mcap', parameter_files=[],
             overrides=[])
    names = {t.resolve(): t.name for t in TOPICS}
    with Reader(out / 'bag') as reader:
        return [(names[conn.topic], stamp, bytes(raw)) for conn, stamp, raw in reader.messages()]


def journals(folder: Path, messages: list[Message], nodes: tuple[list[str], ...] = NODES) -> list[Path]:
    """One journal per node of the messages of its topics, flushed now and then as the nodes do."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for number, topics in enumerate(nodes):
        path = folder / f'node{number}.journal'
        with JournalWriter(path, topics) as writer:
            for i, (topic, stamp, data) in enumerate(m for m in messages if m[0] in topics):
                writer.add(topic, stamp, data)
                if i % 7 == 0:
                    writer.flush()
        paths.append(path)
    return paths


def both_ways(paths: list[Path], folder: Path, storage: str = 'mcap') -> tuple[dict[str, int], list[int]]:
    """The bag written fast and record by record; asserts the files are the same bytes; the counts and progress."""
    seen: dict[bool, list[int]] = {True: [], False: []}
    counts = {fast: write_bag(paths, folder / f'fast{fast}' / 'bag', storage, '/rths',  # type: ignore[arg-type]
                              seen[fast].append, every=500, fast=fast) for fast in (False, True)}
    files = sorted(p.name for p in (folder / 'fastFalse' / 'bag').iterdir())
    assert files == sorted(p.name for p in (folder / 'fastTrue' / 'bag').iterdir())
    for name in files:
        assert (folder / 'fastTrue' / 'bag' / name).read_bytes() == (folder / 'fastFalse' / 'bag' / name).read_bytes()
    assert counts[True] == counts[False]
    assert seen[True] == seen[False]
    return counts[True], seen[True]


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_the_bag_of_several_journals_is_the_record_by_record_bag(messages, tmp_path, storage):
    counts, seen = both_ways(journals(tmp_path / 'j', messages), tmp_path, storage)
    assert counts == {t.name: 201 for t in TOPICS}
    assert seen == list(range(500, 2211, 500))


def test_one_journal_read_in_small_chunks_gives_the_same_bag(messages, tmp_path, monkeypatch):
    monkeypatch.setattr(journal_module, 'MERGE_CHUNK', 3000)  # many windows, records straddling chunks
    paths = journals(tmp_path / 'one', messages, ([t.name for t in TOPICS],))
    paths += journals(tmp_path / 'three', messages)
    both_ways(paths[:1], tmp_path / 'a')
    both_ways(paths[1:], tmp_path / 'b')


def test_a_journal_cut_by_a_kill_is_merged_up_to_its_last_whole_record(messages, tmp_path):
    paths = journals(tmp_path / 'j', messages)
    data = paths[1].read_bytes()
    for cut in (5, 20):  # in the middle of the last record's CDR, then of its head
        paths[1].write_bytes(data[:-cut])
        counts, _ = both_ways(paths, tmp_path / str(cut))
        assert counts[NODES[1][-1]] == 200


def test_broken_patterns_give_the_same_bag(messages, tmp_path):
    gone = {i for i, m in enumerate(messages) if m[0] == TOPICS[5].name and 50 <= m[1] // 100_000 < 53}
    longer = {i for i, m in enumerate(messages) if m[0] == TOPICS[2].name and m[1] // 100_000 == 120}
    broken = [(t, s, d + b'\x00' * 8 if i in longer else d) for i, (t, s, d) in enumerate(messages) if i not in gone]
    assert len(broken) == len(messages) - 3
    counts, _ = both_ways(journals(tmp_path / 'j', broken), tmp_path)
    assert counts[TOPICS[5].name] == 198


def test_the_pattern_walk_finds_the_records_of_the_python_walk(messages, tmp_path, monkeypatch):
    gone = {i for i, m in enumerate(messages) if m[0] == TOPICS[3].name and m[1] // 100_000 in (30, 140)}
    path = journals(tmp_path / 'j', [m for i, m in enumerate(messages) if i not in gone],
                    ([t.name for t in TOPICS],))[0]
    data = path.read_bytes()
    records = data[data.index(b'\n') + 1:]
    predicted: list[int] = []
    kept = journal_merge._predicted

    def counting(*args: object) -> int:
        pieces = args[3]
        before = sum(len(p) for p in pieces)  # type: ignore[attr-defined]
        end = kept(*args)  # type: ignore[arg-type]
        predicted.append(sum(len(p) for p in pieces) - before)  # type: ignore[attr-defined]
        return end

    monkeypatch.setattr(journal_merge, '_predicted', counting)
    for cut in (0, 3, 30):
        fast, end = walk_records(records[:len(records) - cut])
        slow, slow_end = walk_records(records[:len(records) - cut], fast=False)
        assert fast.tolist() == slow.tolist()
        assert end == slow_end
    assert len(slow) == 201 * len(TOPICS) - 3  # the last record cut off
    assert sum(predicted) > 0.6 * 3 * len(slow)  # most found by the pattern (128 walked at the start, each break)


@pytest.mark.parametrize('chunk', [3000, 1 << 23])  # found after batches were written, or before any
def test_a_topic_whose_stamps_go_back_takes_the_record_by_record_merge(messages, tmp_path, monkeypatch, chunk):
    monkeypatch.setattr(journal_module, 'MERGE_CHUNK', chunk)
    swapped = list(messages)
    first, second = (i for i, m in enumerate(messages) if m[0] == TOPICS[1].name and m[1] // 100_000 in (100, 101))
    swapped[first], swapped[second] = swapped[second], swapped[first]
    both_ways(journals(tmp_path / 'j', swapped), tmp_path)


def test_a_record_of_a_topic_the_journal_does_not_name_is_refused_naming_the_file(messages, tmp_path):
    paths = journals(tmp_path / 'j', messages)
    data = bytearray(paths[0].read_bytes())
    at = data.index(b'\n') + 1
    struct.pack_into('<H', data, at, 9)
    paths[0].write_bytes(bytes(data))
    with pytest.raises(JournalError, match=rf'{paths[0]}: the record at byte {at} is of topic 9; the journal names 4'):
        write_bag(paths, tmp_path / 'bag', 'mcap', '/rths')


def test_a_journal_of_nothing_but_its_header_merges(messages, tmp_path):
    paths = journals(tmp_path / 'j', messages)
    with JournalWriter(tmp_path / 'j' / 'idle.journal', [TOPICS[0].name]):
        pass
    both_ways([*paths, tmp_path / 'j' / 'idle.journal'], tmp_path)
