"""A distributed run's bag, written from its processes' journals once they have ended: here, elsewhere, or later.

The launcher writes it at the end of a run (`write_run_bag`), or hands it to another process
(``writer``: `rths paper` writes one run's bag while the next run starts); `rths merge` writes
it from journals a write error left (`merge`).
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import cast

from rths_analysis.bag import Storage
from rths_analysis.errors import JournalError
from rths_analysis.journal import write_bag
from rths_bringup.errors import MergeError
from rths_bringup.journal_watch import read_records
from rths_bringup.processes import JOURNALS, Graph
from rths_bringup.runs import ProgressCallback
from rths_bringup.summary import BAG_DIR, SUMMARY_FILE, summary_location
from rths_common.errors import WriteError
from rths_common.journal import SUFFIX
from rths_common.topics import DEFAULT_NAMESPACE

BagWrite = Callable[[list[Path], Path, str, str], dict[str, int]]
"""Writes a bag from journals (journals, bag, storage, namespace) somewhere else; the messages per topic."""


def write_run_bag(graph: Graph, storage: str, progress: ProgressCallback | None, start: float,
                  writer: BagWrite | None = None) -> None:
    """The bag, from the nodes' journals of their outputs (and a recorder's of a replaced node's topics).

    Whatever ended the run, every message journaled goes into the bag; a journal that cannot be
    written into one (a full disk) is kept, and the summary says where. ``writer``: who writes it
    (another process; no progress), else `write_bag` here.
    """
    folder = graph.out / JOURNALS
    if not folder.is_dir():
        graph.bag_written_by = f'nobody: {folder} is gone'
        graph.bag_error = f'{folder}: no such folder (removed during the run?)'
        return
    journals = sorted(folder.glob(f'*{SUFFIX}'))
    if not journals:
        return
    bag = graph.out / BAG_DIR
    shutil.rmtree(bag, ignore_errors=True)
    total = sum(p.stat().st_size for p in journals)

    def report(written: int) -> None:
        if progress:
            progress(written, written, time.perf_counter() - start, f'writing the bag: {written} messages '
                     f'({total / 2**20:.0f} MiB journaled)')

    try:
        graph.counts = (writer(journals, bag, storage, graph.namespace) if writer is not None else
                        write_bag(journals, bag, cast('Storage', storage), graph.namespace, report))
    except (OSError, JournalError) as err:  # e.g. a full disk: the messages stay in the journals
        shutil.rmtree(bag, ignore_errors=True)  # a bag cut short is no bag; the journals are the record
        graph.counts = read_records(journals)[0]  # what the summary counts: every journaled message
        graph.bag_error = str(WriteError(bag, err)) if isinstance(err, OSError) else str(err)
        graph.bag_written_by = (f'nobody ({graph.bag_error}); every message recorded is in {folder}: '
                                f'`rths merge {graph.out}` writes the bag from it')
        return
    shutil.rmtree(folder)
    graph.bag_written_by = 'launcher, from the journals'
    graph.mark('bag_written')


def merge(out: Path, namespace: str = DEFAULT_NAMESPACE) -> dict[str, int]:
    """Write the bag of a run whose journals a write error left (`rths merge`); the messages per topic.

    Its storage is the run's (summary.json); the journals are removed once the bag is written, and
    the summary (brought back into the run folder where a full disk had sent it elsewhere) says who
    wrote it. `MergeError` where there is nothing to merge or a bag already.
    """
    folder, bag = out / JOURNALS, out / BAG_DIR
    journals = sorted(folder.glob(f'*{SUFFIX}')) if folder.is_dir() else []
    if not journals:
        raise MergeError(f'{out}: no journals to write a bag from ({folder} holds none)')
    if bag.exists():
        raise MergeError(f'{out}: it has a bag already ({bag}); remove it to write it again from the journals')
    summary_file = summary_location(out)  # its folder's, or where a full disk sent it
    summary = json.loads(summary_file.read_text(encoding='utf-8')) if summary_file is not None else None
    storage = cast('Storage', (summary or {}).get('storage', 'mcap'))
    try:
        counts = write_bag(journals, bag, storage, namespace)
    except OSError as err:
        shutil.rmtree(bag, ignore_errors=True)
        raise WriteError(bag, err) from err
    shutil.rmtree(folder)
    if summary is not None and summary_file is not None:
        summary['extra'].update(bag_written_by='rths merge, from the journals', messages_per_topic=counts)
        (out / SUMMARY_FILE).write_text(json.dumps(summary, indent=2) + '\n', encoding='utf-8')
        if summary_file != out / SUMMARY_FILE:
            summary_file.unlink()  # back in its run folder
    return counts


__all__ = ['BagWrite', 'merge', 'write_run_bag']
