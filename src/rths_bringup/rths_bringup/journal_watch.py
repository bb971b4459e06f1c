"""How far a distributed run has got, from its nodes' journals: their sizes as it goes, their records at a fault.

Under the launcher every bench node journals each of its outputs (`rths_common.journal`), one
record per topic and exchange, each of a fixed size: a journal's size says how many exchanges
it holds without reading it, so watching costs the launcher a `stat` per journal. The exact
counts and newest stamps (a fault's last t_k, a bag that could not be written) are read from
the records themselves, once.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from rths_analysis.errors import JournalError
from rths_analysis.journal import read_journal
from rths_common import cdr
from rths_common.journal import RECORD, SUFFIX
from rths_common.topics import ALL_TOPICS, CLOCK

_TOPICS = {topic.name: topic for topic in ALL_TOPICS}


def record_size(topic: str, frame: str) -> int:
    """Bytes of one journal record of ``topic``: the record's head and the message (a Clock carries only the stamp)."""
    msgtype = _TOPICS[topic].msgtype
    message = len(cdr.encode_clock(0)) if msgtype == CLOCK else cdr.StampedLayout(frame, cdr.DOUBLES[msgtype]).size
    return RECORD.size + message


@dataclass
class _Journal:
    path: Path
    topics: list[str]
    head: int
    """Bytes of the header line."""
    per_exchange: int
    """Bytes of one exchange: a record of each topic."""


@dataclass
class JournalWatch:
    """The bench nodes' journals in a run's journals/ folder (not the recorder's: its counts are its events)."""

    folder: Path
    frame: str
    nodes: list[str]
    _journals: dict[str, _Journal] = field(default_factory=dict)

    def _journal(self, node: str) -> _Journal | None:
        known = self._journals.get(node)
        if known is not None:
            return known
        path = self.folder / f'{node}{SUFFIX}'
        try:
            with path.open('rb') as file:
                line = file.readline()
        except OSError:
            return None
        if not line.endswith(b'\n'):  # not yet written whole
            return None
        topics = list(json.loads(line)['topics'])
        journal = _Journal(path, topics, len(line), sum(record_size(t, self.frame) for t in topics))
        self._journals[node] = journal
        return journal

    def sizes(self) -> int:
        """Bytes journaled by every node so far: growing while the loop runs."""
        total = 0
        for node in self.nodes:
            try:
                total += (self.folder / f'{node}{SUFFIX}').stat().st_size
            except OSError:
                continue
        return total

    def exchanges(self) -> dict[str, int]:
        """Per topic of the nodes that have started journaling, the exchanges on disk (their journal's size)."""
        counts: dict[str, int] = {}
        for node in self.nodes:
            journal = self._journal(node)
            if journal is None:
                continue
            try:
                size = journal.path.stat().st_size
            except OSError:
                continue
            done = max(size - journal.head, 0) // journal.per_exchange if journal.per_exchange else 0
            counts.update(dict.fromkeys(journal.topics, done))
        return counts

    def read(self, nodes: list[str] | None = None) -> tuple[dict[str, int], dict[str, int]]:
        """The records of the nodes' journals (default all): messages and the newest stamp (ns) per topic."""
        return read_records([self.folder / f'{node}{SUFFIX}' for node in (self.nodes if nodes is None else nodes)])


def read_records(paths: list[Path]) -> tuple[dict[str, int], dict[str, int]]:
    """Messages and the newest stamp (ns) per topic of the journals (those not there, or unreadable, left out)."""
    counts: dict[str, int] = {}
    last: dict[str, int] = {}
    for path in paths:
        if not path.is_file():
            continue
        try:
            topics, records = read_journal(path)
            counts.update(dict.fromkeys(topics, 0))
            last.update(dict.fromkeys(topics, -1))
            for topic, stamp, _ in records:
                counts[topic] += 1
                last[topic] = stamp
        except (OSError, JournalError, ValueError):
            continue
    return counts, last


__all__ = ['JournalWatch', 'read_records', 'record_size']
