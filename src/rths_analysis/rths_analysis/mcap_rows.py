"""Rows of fixed-size messages into an MCAP bag at once: the very bytes rosbags' writer makes of them one by one.

A run's bag holds 440 000–840 000 messages; rosbags' MCAP writer takes some 25–50 µs of Python
for each (records built in BytesIO, one integer at a time), which made writing a platform run's
bag take 20–30 s where its kernel takes 0.2 s. Here the records of many rows are laid out with
numpy in one buffer and handed to the writer's open chunk a chunk at a time, with the message
index, times and counts rosbags keeps: chunks close after the same message (the first that
takes the chunk beyond 1 MiB) and are compressed and indexed as rosbags' `close_chunk` does
(`close_chunk`: its code, the index entries laid out at once). The file is byte for byte the
one `BagWriter.write` makes message by message (tests/rths_analysis/test_mcap_rows.py, with
rosbags as requirements.lock pins it; a rosbags without these internals is written one by one).
"""

from __future__ import annotations

import struct
from collections import defaultdict
from collections.abc import Callable, Iterable, Iterator, Sequence
from io import BytesIO
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from rosbags.rosbag2 import CompressionMode
from rosbags.rosbag2.storage_mcap import (
    PendingChunk,
    write_record,
    write_string,
    write_uint16,
    write_uint32,
    write_uint64,
)

if TYPE_CHECKING:
    from rths_analysis.bag import BagWriter

MESSAGE_OP = 0x05
RECORD_HEAD = struct.Struct('<BQHIQQ')
HEADER = RECORD_HEAD.size
"""A message record before its data: opcode, record length, channel id, sequence, log and publish time."""
CHUNK_LIMIT = 2**20
"""rosbags closes a chunk after the message that takes it beyond this many bytes."""


def mcap_storage(bag: BagWriter) -> Any | None:  # noqa: ANN401 - rosbags' McapWriter, not exported
    """The bag's open rosbags MCAP storage where rows can go in at once (uncompressed messages), else None."""
    writer = bag._writer  # the one place that lays out rosbags' records itself
    storage = getattr(writer, 'storage', None)
    if type(storage).__name__ != 'McapWriter' or writer.compression_mode == CompressionMode.MESSAGE:
        return None
    if not all(hasattr(storage, name) for name in ('chunk', 'close_chunk', 'channel_stats')) or not all(
            hasattr(writer, name) for name in ('counts', 'min_timestamp', 'max_timestamp')):
        return None
    return storage


def write_rows(bag: BagWriter, names: Sequence[str], stamps: npt.NDArray[np.int64],
               blobs: Sequence[bytes | memoryview], sizes: Sequence[int]) -> bool:
    """Row i: the message i of each topic of ``names`` (its ``sizes[t]`` bytes of ``blobs[t]``), stamped ``stamps[i]``.

    In the order `BagWriter.write` would take them (stamp by stamp, the topics in their order).
    False where the bag's storage is not rosbags' MCAP writer (nothing written: write them one by one).
    """
    storage = mcap_storage(bag)
    if storage is None:
        return False
    n = len(stamps)
    if n == 0 or not names:
        return True
    ids = [bag.connections[name].id for name in names]
    widths = [HEADER + size for size in sizes]
    row = sum(widths)
    starts = np.cumsum([0, *widths[:-1]])
    buffer = np.empty((n, row), dtype=np.uint8)
    times = np.ascontiguousarray(stamps, dtype='<u8').view(np.uint8).reshape(n, 8)
    for at, cid, size, blob in zip(starts.tolist(), ids, sizes, blobs, strict=True):
        head = np.frombuffer(bytes([MESSAGE_OP]) + (HEADER - 9 + size).to_bytes(8, 'little')
                             + cid.to_bytes(2, 'little') + bytes(4), dtype=np.uint8)
        buffer[:, at:at + 15] = head
        buffer[:, at + 15:at + 23] = times
        buffer[:, at + 23:at + 31] = times
        buffer[:, at + 31:at + 31 + size] = np.frombuffer(blob, dtype=np.uint8, count=n * size).reshape(n, size)
    topics = len(names)
    offsets = (np.arange(n, dtype=np.int64)[:, None] * row + starts[None, :]).reshape(-1)  # each message's start
    ends = offsets + np.tile(np.asarray(widths, dtype=np.int64), n)
    _put(storage, bag, buffer.reshape(-1).data, offsets, ends, np.tile(np.asarray(ids, dtype=np.int64), n),
         np.repeat(np.asarray(stamps, dtype=np.int64), topics))
    return True


def write_messages(bag: BagWriter, messages: Iterable[tuple[str, int, bytes | memoryview]],
                   progress: Callable[[int], None] | None = None, batch: int = 50_000) -> dict[str, int] | None:
    """Messages (topic, stamp, CDR) in the order given, ``batch`` at a time; the count per topic given.

    None where the bag's storage is not rosbags' MCAP writer (nothing taken from ``messages``).
    ``progress`` is told the bag's count after each whole batch.
    """
    storage = mcap_storage(bag)
    if storage is None:
        return None
    ids = {name: connection.id for name, connection in bag.connections.items()}
    counts = dict.fromkeys(ids, 0)
    pack = RECORD_HEAD.pack
    parts: list[bytes | memoryview] = []
    channel: list[int] = []
    at_stamp: list[int] = []
    widths: list[int] = []

    def flush(whole: bool = True) -> None:
        ends = np.cumsum(np.asarray(widths, dtype=np.int64))
        _put(storage, bag, memoryview(b''.join(parts)), ends - np.asarray(widths, dtype=np.int64), ends,
             np.asarray(channel, dtype=np.int64), np.asarray(at_stamp, dtype=np.int64))
        for collected in (parts, channel, at_stamp, widths):
            collected.clear()
        if progress is not None and whole:
            progress(bag.count)

    for topic, stamp, data in messages:
        cid = ids[topic]
        parts.append(pack(MESSAGE_OP, HEADER - 9 + len(data), cid, 0, stamp, stamp))
        parts.append(data)
        channel.append(cid)
        at_stamp.append(stamp)
        widths.append(HEADER + len(data))
        counts[topic] += 1
        if len(widths) >= batch:
            flush()
    if widths:
        flush(whole=False)
    return counts


_MESSAGE_HEAD = np.dtype([('opcode', 'u1'), ('length', '<u8'), ('channel', '<u2'), ('sequence', '<u4'),
                          ('log_time', '<u8'), ('publish_time', '<u8')])
"""`RECORD_HEAD` as a packed numpy record, for many heads laid out at once."""


def write_gathered(bag: BagWriter, channel: npt.NDArray[np.int64], stamps: npt.NDArray[np.int64],
                   sizes: npt.NDArray[np.int64], segment: npt.NDArray[np.int64], offset: npt.NDArray[np.int64],
                   sources: Sequence[npt.NDArray[np.uint8]]) -> bool:
    """Messages in the order given, each one's CDR a slice of one of ``sources`` (a journal's chunk).

    Message k goes on connection id ``channel[k]``, its CDR ``sizes[k]`` bytes of ``sources[segment[k]]``
    from ``offset[k]`` (`rths_analysis.journal_merge`). False where the bag's storage is not rosbags'
    MCAP writer (nothing written: write them one by one).
    """
    storage = mcap_storage(bag)
    if storage is None:
        return False
    if not len(stamps):
        return True
    widths = HEADER + sizes
    ends = np.cumsum(widths)
    starts = ends - widths
    flat = np.empty(int(ends[-1]), dtype=np.uint8)
    heads = np.zeros(len(stamps), dtype=_MESSAGE_HEAD)
    heads['opcode'] = MESSAGE_OP
    heads['length'] = widths - 9
    heads['channel'] = channel
    heads['log_time'] = stamps
    heads['publish_time'] = stamps
    _bytes_of(flat, HEADER)[starts] = heads.view(f'V{HEADER}')
    key = segment << 32 | sizes  # the CDR copied a (source, size) at a time: one gather of whole messages each
    order = np.argsort(key, kind='stable')
    groups, first = np.unique(key[order], return_index=True)
    for group, lo, hi in zip(groups.tolist(), first.tolist(), [*first[1:].tolist(), len(order)], strict=True):
        size = group & 0xFFFFFFFF
        if size:
            mine = order[lo:hi]
            _bytes_of(flat, size)[starts[mine] + HEADER] = _bytes_of(sources[group >> 32], size)[offset[mine]]
    _put(storage, bag, flat.data, starts, ends, channel, stamps)
    return True


def _bytes_of(data: npt.NDArray[np.uint8], size: int) -> npt.NDArray[np.void]:
    """Every ``size`` bytes of ``data`` as one element, at every offset (overlapping: gathers and scatters)."""
    return np.ndarray(shape=(len(data) - size + 1,), dtype=f'V{size}', buffer=data, offset=0, strides=(1,))


def _put(storage: Any, bag: BagWriter, flat: memoryview, offsets: npt.NDArray[np.int64],  # noqa: ANN401
         ends: npt.NDArray[np.int64], channel: npt.NDArray[np.int64], at_stamp: npt.NDArray[np.int64]) -> None:
    """Messages of ``flat`` (each from its offset to its end) into the open chunk, closing it where rosbags would."""
    first = 0
    total = len(offsets)
    while first < total:
        chunk = storage.chunk
        base = chunk.bio.tell() - int(offsets[first])  # a buffer offset into the chunk's
        beyond = int(np.searchsorted(ends[first:] + base, CHUNK_LIMIT, side='right'))
        last = min(first + beyond, total - 1)  # the message after which the chunk closes (or the batch's last)
        _fill(storage, bag, flat, offsets, ends, channel, at_stamp, first, last, base)
        if chunk.bio.tell() > CHUNK_LIMIT:
            close_chunk(storage)
        first = last + 1


def close_chunk(storage: Any) -> None:  # noqa: ANN401 - rosbags' McapWriter
    """Rosbags' `McapWriter.close_chunk`, its message indexes laid out with numpy (not two integers at a time).

    The chunk record, then one message index per channel in the order of their first message, then
    the chunk's index kept for the summary, and a new chunk open: the same bytes as rosbags'.
    """
    chunk, bio = storage.chunk, storage.bio
    rec = BytesIO()
    write_uint64(rec, chunk.message_start_time)
    write_uint64(rec, chunk.message_end_time)
    write_uint64(rec, chunk.bio.tell())
    write_uint32(rec, 0)
    compressed = storage.compressor(chunk.bio.getvalue())
    write_string(rec, storage.compression)
    write_uint64(rec, len(compressed))
    rec.write(compressed)
    chunk_start = bio.tell()
    write_record(bio, 0x06, rec)
    chunk_end = bio.tell()
    offsets: list[tuple[int, int]] = []
    for cid, msgs in chunk.msgs.items():
        offsets.append((cid, bio.tell()))
        rec = BytesIO()
        write_uint16(rec, cid)
        write_uint32(rec, len(msgs) * 16)
        rec.write(msgs.tobytes() if isinstance(msgs, MessageIndex) else np.asarray(msgs, dtype='<u8').tobytes())
        write_record(bio, 0x07, rec)
    rec = BytesIO()
    write_uint64(rec, chunk.message_start_time)
    write_uint64(rec, chunk.message_end_time)
    write_uint64(rec, chunk_start)
    write_uint64(rec, chunk_end - chunk_start)
    write_uint32(rec, len(offsets) * 10)
    for cid, offset in offsets:
        write_uint16(rec, cid)
        write_uint64(rec, offset)
    write_uint64(rec, bio.tell() - chunk_end)
    write_string(rec, storage.compression)
    write_uint64(rec, len(compressed))
    write_uint64(rec, chunk.bio.tell())
    storage.chunks.append(rec)
    storage.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(MessageIndex))  # type: ignore[arg-type]


class MessageIndex:
    """A channel's (log time, offset) pairs in a chunk, as arrays: what rosbags keeps as a list of tuples.

    Rosbags' own `close_chunk` (the bag's last chunk) takes it as it takes its list: its length, then
    the pairs one by one; `close_chunk` here writes the arrays at once (a list of 840 000 tuples made
    into an array took a quarter of a journal's bag).
    """

    def __init__(self, pairs: Iterable[tuple[int, int]] = ()) -> None:
        self.parts: list[npt.NDArray[np.uint64]] = []
        self.count = 0
        listed = list(pairs)
        if listed:
            self.add(np.asarray(listed, dtype=np.int64))

    def add(self, pairs: npt.NDArray[np.int64]) -> None:
        """Pairs (n, 2) of log time and offset in the chunk, after those added before."""
        self.parts.append(pairs.astype('<u8'))
        self.count += len(pairs)

    def append(self, pair: tuple[int, int]) -> None:
        """One pair, as rosbags' `write` appends them to its list."""
        self.add(np.asarray([pair], dtype=np.int64))

    def tobytes(self) -> bytes:
        """The pairs as the message index record holds them: uint64 log time, uint64 offset, little-endian."""
        return b''.join(part.tobytes() for part in self.parts)

    def __len__(self) -> int:
        return self.count

    def __iter__(self) -> Iterator[tuple[int, int]]:
        for part in self.parts:
            yield from ((int(t), int(o)) for t, o in part.tolist())


def _fill(storage: Any, bag: BagWriter, flat: memoryview, offsets: npt.NDArray[np.int64],  # noqa: ANN401
          ends: npt.NDArray[np.int64], channel: npt.NDArray[np.int64], at_stamp: npt.NDArray[np.int64], first: int,
          last: int, base: int) -> None:
    """Messages first..last into the open chunk, with what rosbags keeps of each (index, times, counts)."""
    chunk = storage.chunk
    chunk.bio.write(flat[int(offsets[first]):int(ends[last])])
    ids, stamps, where = channel[first:last + 1], at_stamp[first:last + 1], offsets[first:last + 1] + base
    lo, hi = int(stamps.min()), int(stamps.max())
    chunk.message_start_time = min(lo, chunk.message_start_time)
    chunk.message_end_time = max(hi, chunk.message_end_time)
    storage.message_start_time = min(lo, storage.message_start_time)
    storage.message_end_time = max(hi, storage.message_end_time)
    writer = bag._writer  # rosbags' span of the bag, for metadata.yaml
    writer.min_timestamp = min(lo, writer.min_timestamp)
    writer.max_timestamp = max(hi, writer.max_timestamp)
    for cid in dict.fromkeys(ids.tolist()):  # in the order of their first message: rosbags' index order
        mine = ids == cid
        index = chunk.msgs.get(cid)
        if not isinstance(index, MessageIndex):  # a chunk rosbags opened: its list of (stamp, offset), if any
            index = chunk.msgs[cid] = MessageIndex(index or ())
        index.add(np.stack([stamps[mine], where[mine]], axis=1))
        count = int(np.count_nonzero(mine))
        storage.channel_stats[cid] += count
        writer.counts[cid] += count  # rosbags' per-connection count, for metadata.yaml
        bag.count += count


__all__ = ['write_gathered', 'write_messages', 'write_rows']
