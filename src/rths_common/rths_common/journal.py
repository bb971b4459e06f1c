"""A journal: messages appended to a file as they are published or received, cheaply, and kept on a fault.

Appending the raw bytes costs a fraction of writing a bag: one file write per batch. Under
the launcher every node journals each of its outputs, the bytes it publishes, instead of
sending each sample through DDS to a recorder; the recorder journals what it receives (started
by hand, or under the launcher the topics of a node replaced by a lab's own). The bag is
written from the journals after the loop (`rths_analysis.journal.write_bag`).

Format: one JSON line ``{"format": "rths-journal", "version": 1, "topics": [...]}`` naming the
topics, then records ``<topic index: uint16><stamp: int64 ns><size: uint32><size bytes of CDR>``,
little-endian. A record cut short by a kill is left out when it is read.
"""

from __future__ import annotations

import contextlib
import json
import struct
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType

from rths_common.errors import WriteError

FORMAT, VERSION = 'rths-journal', 1
RECORD = struct.Struct('<HqI')
SUFFIX = '.journal'


class JournalWriter:
    """Appends (topic, stamp, CDR) records; `flush` writes what was added since the last flush.

    A write that fails (a full disk, the folder removed) raises `WriteError` naming the file once;
    the journal keeps what reached the file before and takes nothing more (``error`` says why).
    """

    def __init__(self, path: Path, topics: Sequence[str]) -> None:
        self.index = {name: i for i, name in enumerate(topics)}
        self.path = path
        self.error: WriteError | None = None
        try:
            self._file = path.open('xb')
            self._file.write(json.dumps({'format': FORMAT, 'version': VERSION, 'topics': list(topics)}).encode()
                             + b'\n')
        except OSError as err:
            raise WriteError(path, err) from err
        self._parts: list[bytes] = []
        self.count = 0

    def add(self, topic: str, stamp_ns: int, data: bytes) -> None:
        """One message, kept until the next `flush`."""
        self._parts.append(RECORD.pack(self.index[topic], stamp_ns, len(data)) + data)
        self.count += 1

    def append(self, record: bytes) -> None:
        """One whole record packed by the caller: `RECORD` and the message (`cdr.StampedLayout.record_encoder`)."""
        self._parts.append(record)
        self.count += 1

    @property
    def pending(self) -> int:
        """Messages added since the last `flush`."""
        return len(self._parts)

    def flush(self) -> None:
        """Everything added so far to the file (the operating system's cache: it outlives this process)."""
        if self.error is not None:
            self._parts.clear()
            return
        try:
            if self._parts:
                self._file.write(b''.join(self._parts))
                self._parts.clear()
            self._file.flush()
        except OSError as err:
            self._parts.clear()
            self.error = WriteError(self.path, err)
            raise self.error from err

    def close(self) -> None:
        """Flush and close the file; safe to call twice (after a write error it only lets the file go)."""
        if self._file.closed:
            return
        try:
            self.flush()
        finally:
            with contextlib.suppress(OSError):  # what a failed write left in the buffer cannot go anywhere
                self._file.close()

    def __enter__(self) -> JournalWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
