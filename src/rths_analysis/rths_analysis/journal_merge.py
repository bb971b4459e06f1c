"""Journals merged into bag order with numpy: records found by the pattern they repeat, ordered by a stable sort.

A node's journal repeats itself: each exchange the same topics in the same order, each topic's records of
one length. The walk reads the first records in Python, finds the period of their (topic, length),
predicts every later record's offset at once and verifies at each predicted offset the topic index and
the length (every length verified proves the walk: record k+1 starts where record k's length says).
Where the pattern breaks (a topic missing from an exchange, another length, a record cut by a kill),
the Python walk goes on and tries again later, as `rths_analysis.mcap_walk` does for MCAP chunks.

The journals are read a chunk at a time; the records below the stamp every journal has reached (the
watermark) are ordered by (stamp, rank of the topic in `ALL_TOPICS`, position in its topic, journal):
the order `heapq.merge` of the per-topic streams gives (`rths_analysis.journal`), as long as each
topic's stamps never go back within its journal. Where one does, `UnorderedJournal` says so and the caller
writes the bag the record-by-record way. Memory: about two read chunks per journal (and the window's
bag records), unless a journal names a topic it has not written yet: then that journal is read until
the topic comes (as the per-topic streams did).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from rths_analysis.errors import JournalError, UnorderedJournal
from rths_analysis.periods import layout, smallest_period, verified_periods
from rths_common.journal import RECORD

Ints = npt.NDArray[np.int64]
Bytes = npt.NDArray[np.uint8]
_HEAD = RECORD.size  # topic index, stamp, size: the CDR follows
_SEEN = 128
"""Records walked in Python before a pattern is looked for; a period up to half of it is found."""
_NOT_YET = -(2**63)
"""The watermark of a journal that has not written one of its topics yet (anything may still come)."""


@dataclass
class Batch:
    """Messages in bag order: each one's rank in `ALL_TOPICS`, stamp, CDR size, and where its CDR is.

    Message k's CDR is ``sources[segment[k]][offset[k]:offset[k] + size[k]]``.
    """

    rank: Ints
    stamp: Ints
    size: Ints
    segment: Ints
    offset: Ints
    sources: list[Bytes]


def walk_records(data: bytes, fast: bool = True) -> tuple[Ints, int]:
    """The start of every whole record in ``data`` (records from its first byte) and where the rest begins.

    ``fast`` False walks every record in Python (the reference the pattern walk is tested against).
    """
    end, i = len(data), 0
    pieces: list[Ints] = []
    walked: list[int] = []
    keys: list[tuple[int, int]] = []  # (topic index, size) of the records walked since the last pattern
    unpack = RECORD.unpack_from
    while True:
        if fast and len(keys) >= _SEEN:
            period = smallest_period(keys)
            if period:
                pieces.append(np.array(walked, dtype=np.int64))
                walked.clear()
                i = _predicted(data, i, keys[-period:], pieces)
            keys.clear()
            continue
        if i + _HEAD > end:
            break
        index, _, size = unpack(data, i)
        if i + _HEAD + size > end:
            break  # the record goes on in the next chunk (or was cut short by a kill)
        walked.append(i)
        keys.append((index, size))
        i += _HEAD + size
    pieces.append(np.array(walked, dtype=np.int64))
    return np.concatenate(pieces), i


def _predicted(data: bytes, base: int, pattern: list[tuple[int, int]], pieces: list[Ints]) -> int:
    """Verify the pattern's records from ``base`` on; append the verified records' starts; where the walk goes on."""
    sizes = [_HEAD + size for _, size in pattern]
    prefix, stride = layout(sizes)
    runs, end = verified_periods(data, base, sizes, [((0, '<u2', index), (10, '<u4', size)) for index, size in pattern])
    for start, periods in runs:
        firsts = np.arange(periods, dtype=np.int64) * stride + start
        pieces.append((firsts[:, None] + prefix[None, :]).ravel())
    return end


def _at(data: bytes, dtype: str, width: int, offsets: Ints) -> Ints:
    """The little-endian integers of ``width`` bytes at each offset (an overlapping view, one gather)."""
    view = np.ndarray(shape=(len(data) - width + 1,), dtype=dtype, buffer=data, offset=0, strides=(1,))
    return view[offsets].astype(np.int64)


@dataclass
class _Segment:
    """Records of one chunk still to go into the bag."""

    source: Bytes
    stamp: Ints
    rank: Ints
    position: Ints
    journal: Ints
    offset: Ints
    size: Ints

    def keep(self, mask: npt.NDArray[np.bool_]) -> _Segment:
        return _Segment(self.source, self.stamp[mask], self.rank[mask], self.position[mask], self.journal[mask],
                        self.offset[mask], self.size[mask])


class _Reader:
    """One journal read a chunk at a time, its records keyed for the merge."""

    def __init__(self, path: Path, number: int, start: int, ranks: Sequence[int], chunk: int, fast: bool) -> None:
        self.path, self.number, self.chunk, self.fast = path, number, chunk, fast
        self.ranks = np.asarray(ranks, dtype=np.int64)
        self.file = path.open('rb')
        self.file.seek(start)
        self.at = start  # the file offset of ``rest``
        self.rest = b''
        self.done = False
        self.counts = [0] * len(ranks)
        self.last: list[int | None] = [None] * len(ranks)

    def watermark(self) -> int:
        """No record to come of this journal is stamped below this."""
        return min((_NOT_YET if last is None else last for last in self.last), default=2**63 - 1)

    def read(self) -> _Segment | None:
        """The next chunk's whole records (None: none in it); the journal is done at its end."""
        chunk = self.file.read(self.chunk)
        if not chunk:
            self.done = True
            self.file.close()  # a record cut short by a kill stays out, as ever
            return None
        data = self.rest + chunk
        starts, end = walk_records(data, self.fast)
        self.rest, at = data[end:], self.at
        self.at += end
        if not len(starts):
            return None
        index = _at(data, '<u2', 2, starts)
        if int(index.max()) >= len(self.ranks):
            bad = int(np.argmax(index >= len(self.ranks)))
            raise JournalError(f'{self.path}: the record at byte {at + int(starts[bad])} is of topic '
                               f'{int(index[bad])}; the journal names {len(self.ranks)} topics')
        stamp = _at(data, '<i8', 8, starts + 2)
        position = np.empty_like(index)
        for topic in np.unique(index).tolist():
            mine = np.flatnonzero(index == topic)
            stamps = stamp[mine]
            last = self.last[topic]
            if (last is not None and int(stamps[0]) < last) or bool(np.any(stamps[1:] < stamps[:-1])):
                raise UnorderedJournal(f'{self.path}: the stamps of topic {topic} go back')
            position[mine] = np.arange(self.counts[topic], self.counts[topic] + len(mine))
            self.counts[topic] += len(mine)
            self.last[topic] = int(stamps[-1])
        return _Segment(np.frombuffer(data, dtype=np.uint8), stamp, self.ranks[index], position,
                        np.full(len(starts), self.number, dtype=np.int64), starts + _HEAD,
                        _at(data, '<u4', 4, starts + 10))

    def close(self) -> None:
        self.file.close()


def merged(journals: Sequence[tuple[Path, int, Sequence[int]]], chunk: int, fast: bool = True) -> Iterator[Batch]:
    """Batches of every whole record of the journals (path, where its records start, rank of each topic) in bag order.

    Raises `UnorderedJournal` (before or after some batches) where a topic's stamps go back within a journal.
    """
    readers = [_Reader(path, number, start, ranks, chunk, fast) for number, (path, start, ranks) in enumerate(journals)]
    pending: list[_Segment] = []
    try:
        while True:
            active = [reader for reader in readers if not reader.done]
            if active:
                low = min(reader.watermark() for reader in active)
                for reader in active:
                    if reader.watermark() == low:  # the laggards: the others wait, memory stays bounded
                        segment = reader.read()
                        if segment is not None:
                            pending.append(segment)
                active = [reader for reader in readers if not reader.done]
            below = min((reader.watermark() for reader in active), default=None)
            batch, pending = _take(pending, below)
            if batch is not None:
                yield batch
            if below is None:
                return
    finally:
        for reader in readers:
            reader.close()


def _take(pending: list[_Segment], below: int | None) -> tuple[Batch | None, list[_Segment]]:
    """The records stamped below ``below`` (None: all) in bag order, and the segments of the rest."""
    if not pending:
        return None, pending
    stamp = np.concatenate([s.stamp for s in pending])
    mask = np.ones(len(stamp), dtype=bool) if below is None else stamp < below
    if not mask.any():
        return None, pending
    rank, position, journal, offset, size = (np.concatenate([getattr(s, name) for s in pending])
                                             for name in ('rank', 'position', 'journal', 'offset', 'size'))
    chosen = np.flatnonzero(mask)
    order = chosen[np.lexsort((journal[chosen], position[chosen], rank[chosen], stamp[chosen]))]
    segment = np.repeat(np.arange(len(pending), dtype=np.int64), [len(s.stamp) for s in pending])
    batch = Batch(rank[order], stamp[order], size[order], segment[order], offset[order], [s.source for s in pending])
    rest: list[_Segment] = []
    first = 0
    for s in pending:
        left = ~mask[first:first + len(s.stamp)]
        first += len(s.stamp)
        if left.any():
            rest.append(s.keep(left))
    return batch, rest


__all__ = ['Batch', 'merged', 'walk_records']
