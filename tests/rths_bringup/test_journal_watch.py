"""The launcher's view of a run from its nodes' journals: exchanges from their sizes, counts and stamps from records."""

from __future__ import annotations

from pathlib import Path

from rths_bringup.journal_watch import JournalWatch, read_records
from rths_common import lockstep_wire
from rths_common.journal import JournalWriter
from rths_common.topics import ALL_TOPICS

TOPICS = {t.name: t for t in ALL_TOPICS}
NUM = ['ip/command', '/clock', 'num/state']
"""num_node's outputs: two poses and a Clock, records of two sizes."""


def journal(folder: Path, name: str, topics: list[str], exchanges: int, extra: tuple[str, ...] = ()) -> Path:
    """A node's journal as it writes one under the launcher: a record per topic and exchange, then ``extra``."""
    path = folder / f'{name}.journal'
    with JournalWriter(path, topics) as writer:
        records = {t: lockstep_wire.record_encoder(TOPICS[t], 'world', writer.index[t]) for t in topics}
        for j in range(exchanges):
            for topic in topics:
                writer.append(records[topic](j * 100_000, (0.1 * j, 0.2, 0.3)))
        for topic in extra:  # the next exchange, cut short by a kill
            writer.append(records[topic](exchanges * 100_000, (0.0, 0.0, 0.0)))
    return path


def test_the_exchanges_on_disk_are_read_from_the_journals_sizes(tmp_path):
    journal(tmp_path, 'num_node', NUM, 37, extra=('ip/command',))
    journal(tmp_path, 'transfer_node', ['ip/actual'], 12)
    watch = JournalWatch(tmp_path, 'world', ['num_node', 'transfer_node', 'exp_node'])  # exp_node: none yet
    assert watch.exchanges() == {**dict.fromkeys(NUM, 37), 'ip/actual': 12}  # a partial exchange is not one
    assert watch.sizes() == sum(p.stat().st_size for p in tmp_path.iterdir())


def test_counts_and_newest_stamps_are_the_records(tmp_path):
    journal(tmp_path, 'num_node', NUM, 37, extra=('ip/command',))
    counts, last = JournalWatch(tmp_path, 'world', ['num_node']).read()
    assert counts == {'ip/command': 38, '/clock': 37, 'num/state': 37}
    assert last == {'ip/command': 37 * 100_000, '/clock': 36 * 100_000, 'num/state': 36 * 100_000}
    assert read_records([tmp_path / 'num_node.journal', tmp_path / 'missing.journal'])[0] == counts
