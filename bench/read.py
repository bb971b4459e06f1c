"""Reading a run's bag back: this checkout's reader against a baseline checkout's, CPU seconds in one run.

Makes three 4 s runs with this checkout (`rths sim`: npc and reference, Cartesian, 440 011 messages
each; npc on the Stewart platform, 840 021), then, alternately for the baseline and this checkout, each
in a process of its own importing the checkout's src/: `read_raw` (every topic's messages) and
`read_topics` (decoded) of the Cartesian and the platform bag, `compare_bags` of each with itself
(`rths compare`'s work), and the whole `rths analyze npc -r
reference` (its CPU with the imports, from the child's rusage). Medians of --repeat; both checkouts'
results are compared (digests of the raws and of the decoded arrays).

    git -C /work/main worktree add --detach /tmp/base 6f6b242
    .venv/bin/python bench/read.py --baseline /tmp/base [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from baseline import PACKAGES, ROOT

TIMED = """
import hashlib, json, sys, time
root, bag = sys.argv[1], sys.argv[2]
sys.path[:0] = [f'{root}/src/{p}' for p in sys.argv[3:]]
from pathlib import Path
from rths_analysis.bag import read_raw, read_topics
read_raw(Path(bag), [], None)  # the file in the page cache, the imports paid
start = time.process_time()
raws, types, _ = read_raw(Path(bag), [], None)
raw = time.process_time() - start
digest = hashlib.sha256()
for name, messages in raws.items():
    digest.update(name.encode())
    for message in messages:
        digest.update(bytes(message))
del raws
start = time.process_time()
signals, _ = read_topics(Path(bag), [], list(types))
topics = time.process_time() - start
decoded = hashlib.sha256()
for name, (stamps, values) in signals.items():
    decoded.update(name.encode() + stamps.tobytes() + values.tobytes() + str(values.shape).encode())
from rths_analysis.compare import compare_bags
start = time.process_time()
same = compare_bags(Path(bag), Path(bag)).identical
compared = time.process_time() - start
print(json.dumps([raw, topics, compared, digest.hexdigest(), decoded.hexdigest(), same]))
"""


def reading(root: Path, bag: Path) -> list[float | str]:
    """CPU seconds of read_raw, read_topics and compare_bags (the bag with itself) of ``bag`` by the checkout
    ``root``, digests of what the first two gave, and the comparison's verdict."""
    done = subprocess.run([sys.executable, '-c', TIMED, str(root), str(bag), *PACKAGES], cwd='/', check=True,
                          capture_output=True, text=True, timeout=900)
    return list(json.loads(done.stdout.splitlines()[-1]))


def analyze(root: Path, runs: Path) -> tuple[float, str]:
    """CPU seconds (user + system, imports paid) of ``rths analyze npc -r reference`` by ``root``, and its output."""
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(str(root / 'src' / p) for p in PACKAGES)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run([sys.executable, '-m', 'rths_bringup', 'analyze', str(runs / 'npc'), '-r',
                           str(runs / 'reference'), '--json'], cwd='/', env=env, check=False, capture_output=True,
                          text=True, timeout=900)
    if done.returncode:
        raise SystemExit(f'{root}: rths analyze failed:\n{done.stderr}')
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime, done.stdout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--baseline', type=Path, required=True, help='a checkout of the commit to compare with')
    parser.add_argument('--repeat', type=int, default=3)
    args = parser.parse_args()
    print(f'load average before: {os.getloadavg()[0]:.1f}')
    with tempfile.TemporaryDirectory() as tmp:
        runs = Path(tmp)
        for name, extra in (('npc', ['-s', 'npc']), ('reference', ['-s', 'reference']),
                            ('platform', ['-s', 'npc', '--rig', 'stewart'])):
            subprocess.run([sys.executable, '-m', 'rths_bringup', 'sim', *extra, '-o', str(runs / name)], cwd=ROOT,
                           check=True, capture_output=True, timeout=900)
        checkouts = {'baseline': args.baseline, 'this': ROOT}
        for label, bag in (('Cartesian', runs / 'npc'), ('platform', runs / 'platform')):
            got: dict[str, list[list[float | str]]] = {name: [] for name in checkouts}
            for _ in range(args.repeat):
                for name, root in checkouts.items():
                    got[name].append(reading(root, bag))
            same = {tuple(r[3:]) for rs in got.values() for r in rs}
            for column, what in ((0, 'read_raw'), (1, 'read_topics'), (2, 'compare')):
                base = statistics.median(float(r[column]) for r in got['baseline'])
                this = statistics.median(float(r[column]) for r in got['this'])
                print(f'  {label:9} {what:11} baseline {base:.3f} s, this {this:.3f} s CPU: {base / this:.1f}x')
            print(f'  {label:9} the same raws and arrays in both: {len(same) == 1}')
        cpu: dict[str, list[float]] = {name: [] for name in checkouts}
        outputs: set[str] = set()
        for _ in range(args.repeat):
            for name, root in checkouts.items():
                seconds, output = analyze(root, runs)
                cpu[name].append(seconds)
                outputs.add(output)
        base, this = statistics.median(cpu['baseline']), statistics.median(cpu['this'])
        print(f'  rths analyze npc -r reference: baseline {base:.2f} s, this {this:.2f} s CPU: {base / this:.2f}x; '
              f'the same output: {len(outputs) == 1}')
    print(f'load average after: {os.getloadavg()[0]:.1f}')


if __name__ == '__main__':
    main()
