"""rosbag2 bags of runs, written and read with `rosbags` (docs/ARCHITECTURE.md, "Runs, journals and bags").

Bag timestamps are simulated time, so the same configuration gives the same bag.
The writer is closed properly whatever ends the run: an interrupted or failed run
leaves a valid bag holding every sample written before the stop.
"""

from __future__ import annotations

import io
import math
import os
import struct
from collections.abc import Iterable, Sequence
from pathlib import Path
from types import TracebackType
from typing import Literal

import lz4.frame
import numpy as np
import numpy.typing as npt
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Schema
from rosbags.interfaces import Connection, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from rths_analysis.elementwise import by_libm
from rths_analysis.errors import BagError
from rths_analysis.mcap_rows import write_rows
from rths_analysis.mcap_walk import Segment, walk_chunk
from rths_common import cdr
from rths_common.topics import CLOCK, DEFAULT_NAMESPACE, POSE, TOPICS, VECTOR, WRENCH, Topic

Storage = Literal['mcap', 'sqlite3']
STORAGES: dict[str, StoragePlugin] = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
Compression = Literal['none', 'lz4', 'zstd']
COMPRESSIONS: tuple[Compression, ...] = ('none', 'lz4', 'zstd')
DEFAULT_COMPRESSION: Compression = 'zstd'
"""MCAP chunk compression by default: bench/compression.py measured it (docs/PERFORMANCE.md)."""
COMPRESSION_ENV = 'RTHS_MCAP_COMPRESSION'
"""Chosen chunk compression for every bag a process (and the recorder it starts) writes: `rths --compression`."""


def chosen_compression(explicit: str | None = None) -> Compression:
    """The explicit choice, else $RTHS_MCAP_COMPRESSION, else `DEFAULT_COMPRESSION`."""
    value = explicit or os.environ.get(COMPRESSION_ENV) or DEFAULT_COMPRESSION
    if value not in COMPRESSIONS:
        raise BagError(f'MCAP compression {value!r}: one of {", ".join(COMPRESSIONS)}')
    return value

_NO_TIME = QosTime(0, 0)
OFFERED_QOS = Qos(QosHistory.KEEP_ALL, 0, QosReliability.RELIABLE, QosDurability.VOLATILE,
                  _NO_TIME, _NO_TIME, QosLiveliness.AUTOMATIC, _NO_TIME, False)
"""What every publisher of the loop offers (as rths_common.ros.LOOP_QOS): reliable, keep-all, volatile."""


class BagWriter:
    """A new bag with one connection per topic of the loop; use as a context manager."""

    def __init__(self, path: Path, storage: Storage = 'mcap', namespace: str = DEFAULT_NAMESPACE,
                 topics: Sequence[Topic] = TOPICS, compression: Compression | None = None) -> None:
        self.path = path
        self._writer = Writer(path, version=Writer.VERSION_LATEST, storage_plugin=STORAGES[storage])
        self.compression: Compression = chosen_compression(compression) if storage == 'mcap' else 'none'
        if self.compression != 'none':  # rosbags compresses MCAP chunks in its 'storage' mode
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._namespace = namespace
        self.topics = topics
        self.connections: dict[str, Connection] = {}
        self.count = 0

    def __enter__(self) -> BagWriter:
        typestore = get_typestore(Stores.ROS2_JAZZY)
        self._writer.open()
        if self.compression == 'lz4':  # rosbags writes zstd chunks; the MCAP format and both readers take lz4
            storage = self._writer.storage
            storage.compression, storage.compressor = 'lz4', lz4.frame.compress  # type: ignore[union-attr]
        for topic in self.topics:
            self.connections[topic.name] = self._writer.add_connection(
                topic.resolve(self._namespace), topic.msgtype, typestore=typestore, offered_qos_profiles=[OFFERED_QOS])
        return self

    def write(self, topic: str, stamp_ns: int, data: bytes | memoryview) -> None:
        """One serialised message on a topic (by its name in `rths_common.topics`)."""
        self._writer.write(self.connections[topic], stamp_ns, data)
        self.count += 1

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._writer.close()  # also on an exception: what was written stays a valid bag


def fields_of(msgtype: str, planar: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """The message doubles of planar rows: (x, y, φ) poses, (f_x, f_y[, m_z]) wrenches, vectors as they are.

    Row for row `pose_to_fields` and `wrench_to_fields`, by columns: the half angle's product is numpy's (one
    IEEE multiply, as there), its sine and cosine libm's (`rths_analysis.elementwise`).
    """
    n = len(planar)
    if msgtype == POSE:
        fields = np.zeros((n, 7))
        fields[:, :2] = planar[:, :2]
        half = 0.5 * planar[:, 2]
        fields[:, 5] = by_libm(math.sin, half)
        fields[:, 6] = by_libm(math.cos, half)
        return fields
    if msgtype == WRENCH:
        fields = np.zeros((n, 6))
        fields[:, :2] = planar[:, :2]
        if planar.shape[1] > 2:
            fields[:, 5] = planar[:, 2]
        return fields
    if msgtype == VECTOR:
        return planar
    raise ValueError(f'no planar form for {msgtype}')


def write_samples(bag: BagWriter, first: int, dt_ns: int, frame_id: str,
                  planar: dict[str, npt.NDArray[np.float64]]) -> None:
    """Samples first, first+1, ... of every topic, in time order; ``planar`` maps topic names to rows."""
    n = len(next(iter(planar.values())))
    stamps = (np.arange(first, first + n, dtype=np.int64) * dt_ns)
    blobs: list[tuple[str, bytes, int]] = []
    for topic in bag.topics:
        if topic.msgtype == CLOCK:
            blobs.append((topic.name, cdr.encode_clocks(stamps), 12))
            continue
        layout = cdr.StampedLayout(frame_id, cdr.DOUBLES[topic.msgtype])
        blobs.append((topic.name, layout.encode_many(stamps, fields_of(topic.msgtype, planar[topic.name])),
                      layout.size))
    if write_rows(bag, [name for name, _, _ in blobs], stamps, [blob for _, blob, _ in blobs],
                  [size for _, _, size in blobs]):
        return
    views = [(name, memoryview(blob), size) for name, blob, size in blobs]
    for i, stamp in enumerate(stamps.tolist()):
        for name, view, size in views:
            bag.write(name, stamp, view[i * size:(i + 1) * size])


def open_reader(path: Path) -> Reader:
    """A rosbags reader of a bag folder (or of the bag/ folder of a run)."""
    if path.is_file():
        if path.suffix == '.mcap' or path.stat().st_size == 0:
            raise BagError(f'{path}: ' + ('an empty file (0 bytes): nothing was written to it' if path.stat().st_size
                                          == 0 else 'not an MCAP file (it does not begin with the MCAP magic bytes)'))
        raise BagError(f'{path}: a bare file reads only as MCAP (.mcap); a sqlite3 bag needs its folder with '
                       'metadata.yaml')
    if (path / 'bag').is_dir():
        path = path / 'bag'
    if not (path / 'metadata.yaml').exists():
        raise BagError(f'{path}: no rosbag2 bag here (no metadata.yaml, no .mcap file)')
    return Reader(path)


def mcap_files(path: Path) -> list[Path]:
    """The MCAP files of a bare .mcap path, a bag folder, or the bag/ folder of a run (none for sqlite3)."""
    if path.is_file():
        with path.open('rb') as stream:
            return [path] if stream.read(len(_MAGIC)) == _MAGIC else []
    folder = path / 'bag' if (path / 'bag').is_dir() else path
    return sorted(folder.glob('*.mcap'))


Raws = dict[str, list[bytes | memoryview]]


Signals = dict[str, tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]]


def read_topics(path: Path, required: Iterable[str], optional: Iterable[str] = ()) -> tuple[Signals, str | None]:
    """Stamps (ns, from the headers) and doubles of absolute topic names, and a note if the file ends early.

    Optional topics are read where the bag has them. An MCAP bag's messages of one length are decoded
    straight from its chunks (`rths_analysis.mcap_walk`), the same arrays as `decode_topics` of `read_raw`'s.
    """
    needed = list(required)
    files = _files(path)
    if not files:
        raws, types, truncated = read_raw(path, needed, optional)
        return decode_topics(path, raws, types), truncated
    segments, types, truncated = _read_mcap(files, set(needed) | set(optional))
    _check(path, needed, types)
    return {name: _decoded_segments(path, name, types[name], parts) for name, parts in segments.items()}, truncated


def read_raw(path: Path, required: Iterable[str], optional: Iterable[str] | None = ()) -> tuple[
        Raws, dict[str, str], str | None]:
    """Serialised messages per topic (in file order), their types, and a note if the file is truncated.

    ``optional`` None reads every topic of the bag.

    MCAP files are read chunk by chunk and their message records found directly: by the chunk's
    repeating pattern, verified with numpy, where it has one (`rths_analysis.mcap_walk`), else
    record by record; each message is its own bytes. A file cut short is read up to where it
    ends. sqlite3 bags are read with `rosbags`.
    """
    needed = list(required)
    wanted = None if optional is None else set(needed) | set(optional)
    files = _files(path)
    if files:
        segments, types, truncated = _read_mcap(files, wanted)
        raws = {name: _messages(parts) for name, parts in segments.items()}
    else:
        with open_reader(path) as reader:
            types = {c.topic: c.msgtype for c in reader.connections}
            raws = {name: [] for name in types if wanted is None or name in wanted}
            for conn, _, raw in reader.messages(connections=[c for c in reader.connections if c.topic in raws]):
                raws[conn.topic].append(raw)
        truncated = None
    _check(path, needed, types)
    return raws, types, truncated


def _files(path: Path) -> list[Path]:
    if not path.exists():
        raise BagError(f'{path}: no such file or folder')
    return mcap_files(path)


def _check(path: Path, needed: list[str], types: dict[str, str]) -> None:
    missing = [name for name in needed if name not in types]
    if missing:
        raise BagError(f'{path}: the bag lacks topic(s) {", ".join(missing)} '
                       f'(it has {", ".join(sorted(types)) or "none"})')


def _messages(parts: list[Segment]) -> list[bytes | memoryview]:
    """A topic's messages in file order, each its own bytes (half the time of views: no garbage collection)."""
    out: list[bytes | memoryview] = []
    for data, starts, stops in parts:
        out.extend(map(data.__getitem__, map(slice, starts.tolist(), stops.tolist())))
    return out


def _rows(parts: list[Segment]) -> npt.NDArray[np.uint8] | None:
    """A topic's messages as the rows of one array if they are all of one length (None otherwise)."""
    sizes = {int(stops[0] - starts[0]) for _, starts, stops in parts}
    if len(sizes) != 1 or not all(bool((stops - starts == stops[0] - starts[0]).all()) for _, starts, stops in parts):
        return None
    size = sizes.pop()
    if size <= 0:
        return None
    blocks = []
    for data, starts, _ in parts:
        steps = np.diff(starts)
        if len(starts) > 1 and bool((steps == steps[0]).all()) and steps[0] >= size:
            blocks.append(np.ndarray((len(starts), size), np.uint8, data, int(starts[0]), (int(steps[0]), 1)))
        else:
            blocks.append(np.frombuffer(data, np.uint8)[starts[:, None] + np.arange(size)])
    return np.concatenate(blocks)


_MAGIC = b'\x89MCAP0\r\n'
_CHUNK_TIMES = struct.Struct('<QQQI')  # start, end, uncompressed size, crc


def _read_mcap(files: list[Path], wanted: set[str] | None) -> tuple[
        dict[str, list[Segment]], dict[str, str], str | None]:
    """Top-level MCAP records of each file: schemas, channels and chunks (indexes and summary skipped)."""
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, int]] = {}
    topic_of: dict[int, str] = {}  # the wanted channels' topics by id, as the channels are defined
    segments: dict[str, list[Segment]] = {}
    truncated = None

    def definition(opcode: int, body: bytes) -> dict[int, str]:
        record_type = Schema if opcode == Opcode.SCHEMA else Channel
        record = record_type.read(ReadDataStream(io.BytesIO(body)))
        if isinstance(record, Schema):
            schemas[record.id] = record.name
        elif isinstance(record, Channel):
            channels[record.id] = (record.topic, record.schema_id)
            if wanted is None or record.topic in wanted:
                segments.setdefault(record.topic, [])
                topic_of[record.id] = record.topic
            else:
                topic_of.pop(record.id, None)
        return topic_of

    for file in files:
        data = file.read_bytes()
        if not data.startswith(_MAGIC):
            raise BagError(f'{file}: not an MCAP file')
        i, end = len(_MAGIC), len(data)
        while i < end:
            if i + 9 > end or i + 9 + int.from_bytes(data[i + 1:i + 9], 'little') > end:
                truncated = f'{file.name} ends inside a record at byte {i}: read up to the last whole chunk'
                break
            opcode, length = data[i], int.from_bytes(data[i + 1:i + 9], 'little')
            body = i + 9
            if opcode == Opcode.CHUNK:
                size = _CHUNK_TIMES.unpack_from(data, body)[2]
                name_length = int.from_bytes(data[body + 28:body + 32], 'little')
                compression = data[body + 32:body + 32 + name_length].decode()
                start = body + 32 + name_length + 8
                walk_chunk(_chunk_bytes(compression, data[start:body + length], size), topic_of, definition,
                           segments, FAST_WALK)
            elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
                definition(opcode, data[body:body + length])
            elif opcode == Opcode.FOOTER:
                break
            i = body + length
    types = {topic: schemas.get(schema, '') for topic, schema in channels.values()}
    return segments, types, truncated


FAST_WALK = True
"""Whether chunks are walked by their pattern (`rths_analysis.mcap_walk`); False: record by record (the tests')."""


def _chunk_bytes(compression: str, data: bytes, size: int) -> bytes:
    if compression == 'zstd':
        return bytes(zstandard.decompress(data, size))
    if compression == 'lz4':
        return bytes(lz4.frame.decompress(data))
    if compression:
        raise BagError(f'unsupported MCAP chunk compression {compression!r}')
    return data


def decode_topics(path: Path, raws: Raws, types: dict[str, str]) -> Signals:
    """Stamps and doubles per topic from serialised messages (sorted by stamp if a writer was not)."""
    return {name: _decoded(path, name, types[name], messages) for name, messages in raws.items()}


def _decoded(path: Path, name: str, msgtype: str, messages: list[bytes | memoryview]) -> tuple[
        npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """One topic's stamps and doubles, message by message."""
    _check_type(path, name, msgtype)
    if msgtype == CLOCK:
        stamps = np.array([cdr.stamp_of(r) for r in messages], dtype=np.int64)
        return _in_time_order(stamps, np.zeros((len(stamps), 0)))
    return _in_time_order(*cdr.decode_many(messages, cdr.DOUBLES[msgtype]))


def _decoded_segments(path: Path, name: str, msgtype: str, parts: list[Segment]) -> tuple[
        npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """One topic's stamps and doubles from its segments in the chunks: `_decoded` of their messages.

    Messages of one length are decoded as the rows of one array; anything else message by message.
    """
    _check_type(path, name, msgtype)
    rows = _rows(parts)
    if rows is not None and msgtype == CLOCK:
        clocks = cdr.clock_stamps(rows)
        if clocks is not None:
            return _in_time_order(clocks, np.zeros((len(clocks), 0)))
    elif rows is not None and (decoded := cdr.decode_rows(rows, cdr.DOUBLES[msgtype])) is not None:
        return _in_time_order(*decoded)
    return _decoded(path, name, msgtype, _messages(parts))  # other lengths, another byte order


def _check_type(path: Path, name: str, msgtype: str) -> None:
    if msgtype != CLOCK and msgtype not in cdr.DOUBLES:
        raise BagError(f'{path}: topic {name} has type {msgtype}, not one the bench reads')


def _in_time_order(stamps: npt.NDArray[np.int64], values: npt.NDArray[np.float64]) -> tuple[
        npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """Sorted by stamp (stably) where a writer did not write in time order."""
    if len(stamps) > 1 and np.any(np.diff(stamps) < 0):
        order = np.argsort(stamps, kind='stable')
        return stamps[order], values[order]
    return stamps, values
