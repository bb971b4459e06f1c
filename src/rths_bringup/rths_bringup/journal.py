"""The recorder's journal: every message appended to a file as it arrives; the bag is written from it at the end.

Writing the bag through rosbags costs some 3 us of Python per message, eleven messages per
step, and that CPU slowed the loop by 10-20 % even at idle priority (measured over a whole
run: real-time factor 0.38 writing the bag as messages arrive, 0.42 journaling them).
Appending the raw bytes costs a fraction: one file write per batch. The journal is on disk
while the run goes, so nothing is lost if the recorder is killed: the launcher writes the bag
from what the journal holds (`write_bag`), exactly as the recorder would have.

Format: one JSON line ``{"format": "rths-journal", "version": 1, "topics": [...]}`` naming the
topics, then records ``<topic index: uint16><stamp: int64 ns><size: uint32><size bytes of CDR>``,
little-endian. A record cut short by a kill is left out.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import TracebackType

from rths_bringup.bag import BagWriter, Storage
from rths_common.topics import TOPICS

FORMAT, VERSION = 'rths-journal', 1
RECORD = struct.Struct('<HqI')
SUFFIX = '.journal'
READ_CHUNK = 1 << 23


class JournalError(ValueError):
    """Not a journal of this format."""


def journal_of(bag: Path) -> Path:
    """Where the recorder keeps the journal of a bag folder: beside it, ``<bag>.journal``."""
    return bag.with_name(bag.name + SUFFIX)


class JournalWriter:
    """Appends (topic, stamp, CDR) records; `flush` writes what was added since the last flush."""

    def __init__(self, path: Path, topics: Sequence[str]) -> None:
        self.index = {name: i for i, name in enumerate(topics)}
        self._file = path.open('xb')
        self._file.write(json.dumps({'format': FORMAT, 'version': VERSION, 'topics': list(topics)}).encode() + b'\n')
        self._parts: list[bytes] = []
        self.count = 0

    def add(self, topic: str, stamp_ns: int, data: bytes) -> None:
        """One message, kept until the next `flush`."""
        self._parts.append(RECORD.pack(self.index[topic], stamp_ns, len(data)))
        self._parts.append(data)
        self.count += 1

    def flush(self) -> None:
        """Everything added so far to the file (the operating system's cache: it outlives this process)."""
        if self._parts:
            self._file.write(b''.join(self._parts))
            self._parts.clear()
        self._file.flush()

    def __enter__(self) -> JournalWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.flush()
        self._file.close()


def read_journal(path: Path) -> tuple[list[str], Iterator[tuple[str, int, memoryview]]]:
    """The journal's topics and its complete records in order: (topic, stamp ns, CDR bytes).

    The records are read in chunks of `READ_CHUNK` bytes: a long run's journal is never
    in memory whole.
    """
    with path.open('rb') as file:
        line = file.readline()
        start = file.tell()
    try:
        header = json.loads(line)
    except ValueError:
        header = None
    if not isinstance(header, dict) or header.get('format') != FORMAT or header.get('version') != VERSION:
        raise JournalError(f'{path}: not an {FORMAT} file of version {VERSION}')
    topics: list[str] = list(header['topics'])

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


def write_bag(journal: Path, bag: Path, storage: Storage, namespace: str,
              progress: Callable[[int], None] | None = None, every: int = 50_000) -> dict[str, int]:
    """Write the bag folder ``bag`` from a journal, in the journal's order; returns the messages per topic.

    ``progress`` is called with the count every ``every`` messages (a long run's bag takes seconds).
    """
    names, records = read_journal(journal)
    known = {topic.name: topic for topic in TOPICS}
    unknown = [name for name in names if name not in known]
    if unknown:
        raise JournalError(f'{journal}: topics {", ".join(unknown)} are not topics of the loop')
    counts = dict.fromkeys(names, 0)
    with BagWriter(bag, storage, namespace, [known[name] for name in names]) as writer:
        for topic, stamp, data in records:
            writer.write(topic, stamp, data)
            counts[topic] += 1
            if progress is not None and writer.count % every == 0:
                progress(writer.count)
    return counts
