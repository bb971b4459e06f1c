"""Writing a run's bag: rows at once (`rths_analysis.mcap_rows`) against rosbags' writer one message at a time.

One platform run's rows (npc, lag servo, 4 s: 40 001 exchanges of 21 topics, 840 021 messages)
from the compiled rig engine, written into an MCAP bag both ways in this one run, best of
--repeat each, interleaved; the files are compared byte for byte. Then the same for the launcher's
bag from a journal of those messages (`rths_analysis.journal.write_bag`) three ways, in CPU seconds:
one by one through rosbags, per-topic streams merged into rows at once (before issue 21's merge) and
the numpy merge (`rths_analysis.journal_merge`, write_bag's default).

    .venv/bin/python bench/bags.py [--repeat 2] [--t-stop 4.0] [--baseline CHECKOUT]

With --baseline, the journal's bag is also written by the baseline checkout's `write_bag` and this
one's, each in a process of its own importing its checkout (imports paid before the clock),
alternately: CPU seconds of `write_bag`, and whether the two bags are the same bytes.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from baseline import PACKAGES, ROOT

from rths_analysis import bag as bags
from rths_analysis import journal
from rths_analysis.bag import BagWriter, write_samples
from rths_common import config
from rths_common.journal import JournalWriter
from rths_common.topics import ALL_TOPICS, DEFAULT_NAMESPACE
from rths_engine.engine import Simulation
from rths_engine.fast_rig import simulate_rig

WRITE = """
import sys, time
root, journal, out = sys.argv[1:4]
sys.path[:0] = [f'{root}/src/{p}' for p in sys.argv[4:]]
from pathlib import Path
from rths_analysis.bag import BagWriter
from rths_analysis.journal import write_bag
from rths_common.topics import DEFAULT_NAMESPACE, TOPICS
with BagWriter(Path(out + '.warm'), 'mcap', DEFAULT_NAMESPACE, TOPICS[:1]):
    pass
start = time.process_time()
write_bag(Path(journal), Path(out), 'mcap', DEFAULT_NAMESPACE)
print(time.process_time() - start)
"""
"""One `write_bag` of a checkout, in a process importing that checkout; its CPU seconds."""


def checkout_seconds(root: Path, journal_path: Path, out: Path) -> float:
    """CPU seconds of ``root``'s `write_bag` of the journal into ``out`` (removed first)."""
    for folder in (out, out.with_name(out.name + '.warm')):
        shutil.rmtree(folder, ignore_errors=True)
    done = subprocess.run([sys.executable, '-c', WRITE, str(root), str(journal_path), str(out), *PACKAGES], cwd='/',
                          check=True, capture_output=True, text=True)
    return float(done.stdout.split()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=2)
    parser.add_argument('--t-stop', type=float, default=4.0)
    parser.add_argument('--baseline', type=Path, help='another checkout, e.g. a git worktree of main')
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
        ways = {'one by one': False, 'streams, rows at once': False, 'numpy merge': True}  # -> write_bag's fast
        jt: dict[str, list[float]] = {way: [] for way in ways}
        for _ in range(args.repeat):
            for way, numpy_merge in ways.items():
                vars(journal)['write_messages'] = (lambda *_: None) if way == 'one by one' else kept
                folder = root / way.replace(' ', '_').replace(',', '') / 'bag'
                shutil.rmtree(folder, ignore_errors=True)
                start = time.process_time()
                journal.write_bag(path, folder, 'mcap', DEFAULT_NAMESPACE, fast=numpy_merge)
                jt[way].append(time.process_time() - start)
                vars(journal)['write_messages'] = kept
        folders = [root / way.replace(' ', '_').replace(',', '') / 'bag' for way in ways]
        same = all((folders[0] / f).read_bytes() == (other / f).read_bytes()
                   for other in folders[1:] for f in ('bag.mcap', 'metadata.yaml'))
        best = {way: min(seconds) for way, seconds in jt.items()}
        print(f'write_bag (journal of {path.stat().st_size / 2**20:.0f} MiB), CPU s, best of {args.repeat}: '
              + ', '.join(f'{way} {seconds:.3f}' for way, seconds in best.items())
              + f'; streams/numpy {best["streams, rows at once"] / best["numpy merge"]:.1f}x; the same bytes: {same}')
        if args.baseline is not None:
            seconds: dict[str, list[float]] = {'baseline': [], 'this': []}
            for _ in range(args.repeat + 1):
                for who, checkout in (('baseline', args.baseline), ('this', ROOT)):
                    seconds[who].append(checkout_seconds(checkout, path, root / who / 'bag'))
            same = all((root / 'baseline' / 'bag' / f).read_bytes() == (root / 'this' / 'bag' / f).read_bytes()
                       for f in ('bag.mcap', 'metadata.yaml'))
            median = {who: statistics.median(values) for who, values in seconds.items()}
            print(f'write_bag, a process per checkout, CPU s, median of {args.repeat + 1}: baseline '
                  f'{median["baseline"]:.3f}, this {median["this"]:.3f} '
                  f'({median["baseline"] / median["this"]:.1f}x); the same bytes: {same}')
    print(f'load average after: {os.getloadavg()[0]:.1f}')


if __name__ == '__main__':
    main()
