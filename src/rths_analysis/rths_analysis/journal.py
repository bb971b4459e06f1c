"""Journals read back, and the bag written from them: the recorder's, and under the launcher the nodes' own.

A journal (`rths_common.journal`) is on disk while the run goes, so a process that is killed
loses nothing it had flushed; the bag is written from the journals once the loop has ended,
off the loop's CPUs (writing it through rosbags during the loop slowed the loop: see
docs/PERFORMANCE.md). Several journals merge into one bag in time order, and within one
stamp in the order of `rths_common.topics.TOPICS`, as the in-process engine writes its bags:
their records found and ordered with numpy (`rths_analysis.journal_merge`), or one by one.
"""

from __future__ import annotations

import heapq
import json
import shutil
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numpy as np

from rths_analysis.bag import BagWriter, Storage
from rths_analysis.errors import JournalError, UnorderedJournal
from rths_analysis.journal_merge import merged
from rths_analysis.mcap_rows import write_gathered, write_messages
from rths_common.journal import FORMAT, RECORD, SUFFIX, VERSION
from rths_common.topics import ALL_TOPICS, Topic

READ_CHUNK = 1 << 23
MERGE_CHUNK = 1 << 23
"""Bytes the numpy merge reads at a time of all the journals together (each its share): its memory is about
seven times this (the records' arrays, the window's bag records), whatever the journals' length."""


def journal_of(bag: Path) -> Path:
    """Where the recorder keeps the journal of a bag folder: beside it, ``<bag>.journal``."""
    return bag.with_name(bag.name + SUFFIX)


def read_journal(path: Path) -> tuple[list[str], Iterator[tuple[str, int, memoryview]]]:
    """The journal's topics and its complete records in order: (topic, stamp ns, CDR bytes).

    The records are read in chunks of `READ_CHUNK` bytes: a long run's journal is never
    in memory whole.
    """
    topics, start = _header(path)

    def records() -> Iterator[tuple[str, int, memoryview]]:
        with path.open('rb') as file:
            file.seek(start)
            rest = b''
            while chunk := file.read(READ_CHUNK):
                data = rest + chunk
                view, offset, size = memoryview(data), 0, len(data)
                while offset + RECORD.size <= size:
                    index, stamp, length = RECORD.unpack_from(data, offset)
                    end = offset + RECORD.size + length
                    if end > size:
                        break  # the record goes on in the next chunk (or was cut short by a kill)
                    yield topics[index], stamp, view[offset + RECORD.size:end]
                    offset = end
                rest = data[offset:]

    return topics, records()


def write_bag(journals: Path | Sequence[Path], bag: Path, storage: Storage, namespace: str,
              progress: Callable[[int], None] | None = None, every: int = 50_000, fast: bool = True) -> dict[str, int]:
    """Write the bag folder ``bag`` from one journal or several merged; returns the messages per topic.

    Each topic of each journal is in time order; the bag takes every message ordered by stamp and,
    within a stamp, by `ALL_TOPICS`. ``progress`` is called with the count every ``every`` messages
    (a long run's bag takes seconds). The records are found and ordered with numpy
    (`rths_analysis.journal_merge`); ``fast`` False, or a topic whose stamps go back in its journal,
    takes them one by one through per-topic streams merged (the reference: the same bag bytes).
    """
    paths = [journals] if isinstance(journals, Path) else list(journals)
    known = {topic.name: topic for topic in ALL_TOPICS}
    order = {topic.name: i for i, topic in enumerate(ALL_TOPICS)}
    headers: list[tuple[Path, int, list[int]]] = []
    names: list[str] = []
    for path in paths:
        topics, start = _header(path)
        unknown = [name for name in topics if name not in known]
        if unknown:
            raise JournalError(f'{path}: topics {", ".join(unknown)} are not topics of the loop')
        names.extend(topics)
        headers.append((path, start, [order[name] for name in topics]))
    ordered = [topic for topic in ALL_TOPICS if topic.name in names]
    if fast:
        told, tell = [0], progress

        def onwards(count: int) -> None:  # after a fallback, the counts told already are not told again
            if tell is not None and count > told[0]:
                told[0] = count
                tell(count)

        try:
            return _write_merged(headers, bag, storage, namespace, ordered, onwards, every)
        except UnorderedJournal:
            shutil.rmtree(bag, ignore_errors=True)  # begun in bag order, which this journal does not allow
            progress = onwards
    streams = [stream for path, _, ranks in headers
               for stream in _topic_streams(path, {ALL_TOPICS[rank].name: rank for rank in ranks})]
    counts = dict.fromkeys((t.name for t in ordered), 0)
    with BagWriter(bag, storage, namespace, ordered) as writer:
        merged = ((topic, stamp, data) for stamp, _, _, topic, data in heapq.merge(*streams))
        at_once = write_messages(writer, merged, progress, every)  # MCAP: batches of records, the same bytes
        if at_once is not None:
            return at_once
        for stamp, _, _, topic, data in heapq.merge(*streams):
            writer.write(topic, stamp, data)
            counts[topic] += 1
            if progress is not None and writer.count % every == 0:
                progress(writer.count)
    return counts


def _write_merged(headers: Sequence[tuple[Path, int, Sequence[int]]], bag: Path, storage: Storage, namespace: str,
                  ordered: Sequence[Topic], progress: Callable[[int], None] | None, every: int) -> dict[str, int]:
    """`write_bag` from batches of records in bag order (`journal_merge.merged`): the same bytes, with numpy."""
    counts = np.zeros(len(ALL_TOPICS), dtype=np.int64)
    rank_of = {topic.name: rank for rank, topic in enumerate(ALL_TOPICS)}
    with BagWriter(bag, storage, namespace, ordered) as writer:
        channel = np.zeros(len(ALL_TOPICS), dtype=np.int64)
        for topic in ordered:
            channel[rank_of[topic.name]] = writer.connections[topic.name].id
        names = [topic.name for topic in ALL_TOPICS]
        for batch in merged(headers, max(1, MERGE_CHUNK // max(1, len(headers)))):
            done = writer.count
            counts += np.bincount(batch.rank, minlength=len(ALL_TOPICS))
            if not write_gathered(writer, channel[batch.rank], batch.stamp, batch.size, batch.segment, batch.offset,
                                  batch.sources):
                views = [source.data for source in batch.sources]
                for rank, stamp, size, segment, offset in zip(*(a.tolist() for a in (
                        batch.rank, batch.stamp, batch.size, batch.segment, batch.offset)), strict=True):
                    writer.write(names[rank], stamp, views[segment][offset:offset + size])
            if progress is not None:
                for count in range(done // every * every + every, writer.count + 1, every):
                    progress(count)
    return {topic.name: int(counts[rank_of[topic.name]]) for topic in ordered}


def _header(path: Path) -> tuple[list[str], int]:
    """A journal's topics and the offset of its first record; `JournalError` if it is not a journal."""
    with path.open('rb') as file:
        line = file.readline()
        start = file.tell()
    try:
        header = json.loads(line)
    except ValueError:
        header = None
    if not isinstance(header, dict) or header.get('format') != FORMAT or header.get('version') != VERSION:
        raise JournalError(f'{path}: not an {FORMAT} file of version {VERSION}')
    return list(header['topics']), start


def _topic_streams(path: Path, ranks: dict[str, int]) -> list[Iterator[tuple[int, int, int, str, memoryview]]]:
    """Each topic's records of a journal, keyed for the merge: (stamp, rank of the topic, position, topic, CDR).

    The journal is read once for all its topics (reading it once per topic took most of the bag's
    time), and as the merge asks: a topic's stream takes the next records, keeping those of the
    other topics until their streams ask (a few: the topics take turns every exchange).
    """
    records = read_journal(path)[1]
    waiting: dict[str, deque[tuple[int, memoryview]]] = {name: deque() for name in ranks}

    def stream(name: str, rank: int) -> Iterator[tuple[int, int, int, str, memoryview]]:
        mine = waiting[name]
        position = 0
        while True:
            while not mine:
                record = next(records, None)
                if record is None:
                    return
                waiting[record[0]].append(record[1:])
            stamp, data = mine.popleft()
            yield stamp, rank, position, name, data
            position += 1

    return [stream(name, rank) for name, rank in ranks.items()]
