"""rosbag2 bags of runs, written and read with `rosbags` (ARCHITECTURE.md, Runs and bags).

Bag timestamps are simulated time, so the same configuration gives the same bag.
The writer is closed properly whatever ends the run: an interrupted or failed run
leaves a valid bag holding every sample written before the stop.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from types import TracebackType
from typing import Literal

import numpy as np
import numpy.typing as npt
from rosbags.interfaces import Connection, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from rths_common import cdr
from rths_common.planar import pose_to_fields, wrench_to_fields
from rths_common.topics import CLOCK, DEFAULT_NAMESPACE, POSE, TOPICS, VECTOR, WRENCH, Topic

Storage = Literal['mcap', 'sqlite3']
STORAGES: dict[str, StoragePlugin] = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}

_NO_TIME = QosTime(0, 0)
OFFERED_QOS = Qos(QosHistory.KEEP_ALL, 0, QosReliability.RELIABLE, QosDurability.VOLATILE,
                  _NO_TIME, _NO_TIME, QosLiveliness.AUTOMATIC, _NO_TIME, False)
"""What every publisher of the loop offers (see rths_common.qos): reliable, keep-all, volatile."""


class BagWriter:
    """A new bag with one connection per topic of the loop; use as a context manager."""

    def __init__(self, path: Path, storage: Storage = 'mcap', namespace: str = DEFAULT_NAMESPACE,
                 topics: Sequence[Topic] = TOPICS) -> None:
        self.path = path
        self._writer = Writer(path, version=Writer.VERSION_LATEST, storage_plugin=STORAGES[storage])
        self._namespace = namespace
        self.topics = topics
        self.connections: dict[str, Connection] = {}
        self.count = 0

    def __enter__(self) -> BagWriter:
        typestore = get_typestore(Stores.ROS2_JAZZY)
        self._writer.open()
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
    """The message doubles of planar rows: (x, y, φ) poses, (f_x, f_y[, m_z]) wrenches, vectors as they are."""
    if msgtype == POSE:
        return np.array([pose_to_fields((float(r[0]), float(r[1]), float(r[2]))) for r in planar]).reshape(-1, 7)
    if msgtype == WRENCH:
        wrench = np.zeros((len(planar), 3))
        wrench[:, :planar.shape[1]] = planar
        return np.array([wrench_to_fields((float(r[0]), float(r[1]), float(r[2]))) for r in wrench]).reshape(-1, 6)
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
    views = [(name, memoryview(blob), size) for name, blob, size in blobs]
    for i, stamp in enumerate(stamps.tolist()):
        for name, view, size in views:
            bag.write(name, stamp, view[i * size:(i + 1) * size])


class BagError(RuntimeError):
    """A bag that cannot serve the analysis: missing, unreadable, or lacking a topic."""


def open_reader(path: Path) -> Reader:
    """A rosbags reader of a bag folder (or of the bag/ folder of a run)."""
    if (path / 'bag').is_dir():
        path = path / 'bag'
    if not (path / 'metadata.yaml').exists():
        raise BagError(f'{path}: no rosbag2 bag here (no metadata.yaml)')
    return Reader(path)


def read_topics(path: Path, required: Iterable[str], optional: Iterable[str] = ()) -> dict[
        str, tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]]:
    """Stamps (ns, from the headers) and message doubles of absolute topic names; optional ones if present."""
    needed = list(required)
    with open_reader(path) as reader:
        available = {c.topic: c.msgtype for c in reader.connections}
        missing = [name for name in needed if name not in available]
        if missing:
            raise BagError(f'{path}: the bag lacks topic(s) {", ".join(missing)} '
                           f'(it has {", ".join(sorted(available)) or "none"})')
        wanted = needed + [name for name in optional if name in available]
        raws: dict[str, list[bytes | memoryview]] = {name: [] for name in wanted}
        conns = [c for c in reader.connections if c.topic in raws]
        for conn, _, raw in reader.messages(connections=conns):
            raws[conn.topic].append(raw)
    out: dict[str, tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]] = {}
    for name in wanted:
        msgtype = available[name]
        if msgtype == CLOCK:
            stamps = np.array([cdr.stamp_of(r) for r in raws[name]], dtype=np.int64)
            out[name] = (stamps, np.zeros((len(stamps), 0)))
        elif msgtype in cdr.DOUBLES:
            out[name] = cdr.decode_many(raws[name], cdr.DOUBLES[msgtype])
        else:
            raise BagError(f'{path}: topic {name} has type {msgtype}, not one the bench reads')
    return out
