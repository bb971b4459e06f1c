"""Writing a run's bag: rows at once (`rths_analysis.mcap_rows`) against rosbags' writer one message at a time.

One platform run's rows (npc, lag servo, 4 s: 40 001 exchanges of 21 topics, 840 021 messages)
from the compiled rig engine, written into an MCAP bag both ways in this one run, best of
--repeat each, interleaved; the files are compared byte for byte. Then the same for the launcher's
bag from a journal of those messages (`rths_analysis.journal.write_bag`).

    .venv/bin/python bench/bags.py [--repeat 2] [--t-stop 4.0]
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from rths_analysis import bag as bags
from rths_analysis import journal
from rths_analysis.bag import BagWriter, write_samples
from rths_common import config
from rths_common.journal import JournalWriter
from rths_common.topics import ALL_TOPICS, DEFAULT_NAMESPACE
from rths_engine.engine import Simulation
from rths_engine.fast_rig import simulate_rig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=2)
    parser.add_argument('--t-stop', type=float, default=4.0)
    args = parser.parse_args()
    params, _ = config.resolve(config.study_config_dir(), 'npc', [], [
        'run.rig=stewart', 'stewart.servo=lag', 'safety.enabled=false', f'run.t_stop={args.t_stop}'])
    fast = simulate_rig(params)
    sim = Simulation(params)
    rows = {name: np.ascontiguousarray(fast.topic(name)) for name in sim.topics}
    given = {t.name for block in sim.order for t in block.gives}  # /clock too, as `runs_fast` writes
    topics = [t for t in ALL_TOPICS if t.name in given]
    print(f'load average before: {os.getloadavg()[0]:.1f}')
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        one_by_one = vars(bags)['write_rows']  # swapped in and out below: rosbags one by one

        def write(folder: Path, at_once: bool) -> float:
            vars(bags)['write_rows'] = one_by_one if at_once else (lambda *_: False)
            shutil.rmtree(folder, ignore_errors=True)
            start = time.perf_counter()
            with BagWriter(folder, 'mcap', DEFAULT_NAMESPACE, topics) as bag:
                for first in range(0, fast.signals.shape[1], 2000):
                    write_samples(bag, first, params.run.exchange_ns, 'world',
                                  {k: v[first:first + 2000] for k, v in rows.items()})
                count = bag.count
            vars(bags)['write_rows'] = one_by_one
            seconds = time.perf_counter() - start
            print(f'  {"at once" if at_once else "one by one"}: {count} messages in {seconds:.2f} s')
            return seconds

        times = {True: [], False: []}  # type: dict[bool, list[float]]
        for _ in range(args.repeat):
            for at_once in (False, True):
                times[at_once].append(write(root / ('rows' if at_once else 'one') / 'bag', at_once))
        same = all((root / 'rows' / 'bag' / f).read_bytes() == (root / 'one' / 'bag' / f).read_bytes()
                   for f in ('bag.mcap', 'metadata.yaml'))
        print(f'write_samples: {min(times[False]):.2f} s one by one, {min(times[True]):.2f} s at once '
              f'({min(times[False]) / min(times[True]):.1f}x); the same bytes: {same}')
        path = root / 'bag.journal'
        from rosbags.rosbag2 import Reader  # noqa: PLC0415
        with Reader(root / 'rows' / 'bag') as reader, JournalWriter(path, [t.name for t in topics]) as writer:
            resolved = {t.resolve(): t.name for t in topics}
            for conn, stamp, raw in reader.messages():
                writer.add(resolved[conn.topic], stamp, bytes(raw))
        kept = vars(journal)['write_messages']
        jt = {True: [], False: []}  # type: dict[bool, list[float]]
        for _ in range(args.repeat):
            for at_once in (False, True):
                vars(journal)['write_messages'] = kept if at_once else (lambda *_: None)
                folder = root / ('jrows' if at_once else 'jone') / 'bag'
                shutil.rmtree(folder, ignore_errors=True)
                start = time.perf_counter()
                journal.write_bag(path, folder, 'mcap', DEFAULT_NAMESPACE)
                jt[at_once].append(time.perf_counter() - start)
                vars(journal)['write_messages'] = kept
        same = all((root / 'jrows' / 'bag' / f).read_bytes() == (root / 'jone' / 'bag' / f).read_bytes()
                   for f in ('bag.mcap', 'metadata.yaml'))
        print(f'write_bag (journal): {min(jt[False]):.2f} s one by one, {min(jt[True]):.2f} s at once '
              f'({min(jt[False]) / min(jt[True]):.1f}x); the same bytes: {same}')
    print(f'load average after: {os.getloadavg()[0]:.1f}')


if __name__ == '__main__':
    main()
