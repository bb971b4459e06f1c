"""What a fresh clone's `./run test` spends before and around the tests, before against after, in one run.

  python bench/suite_start.py [--runs 5] [--kernels]

Imports: the CPU seconds of a process importing what `rths` imports, from a copy of src/ without bytecode
(PYTHONDONTWRITEBYTECODE set: every process compiles the sources again, as before `./run test` byte-compiled
them) against the same copy byte-compiled, alternately. --kernels: the fast engine's kernels compiled from an
empty numba cache (NUMBA_CACHE_DIR) one after the other in one process, as `python -m rths_engine.warm` did,
against two processes at once, as it does now; wall seconds.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IMPORTS = 'import rths_bringup.cli, rths_bringup.launcher'
"""What a `rths` command imports before it does anything (the suite starts some thousands of them and nodes)."""
SERIAL = 'from rths_engine.warm import KERNELS, warm_one\nfor runs in KERNELS: print(warm_one(runs))'


def cpu_of(command: list[str], env: dict[str, str]) -> float:
    """CPU seconds (user and system) of a child process run to its end."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(command, check=True, env=env, capture_output=True, timeout=600)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def imports(runs: int) -> None:
    """Print the median CPU of the imports without and with bytecode of the workspace's modules."""
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / 'src'
        shutil.copytree(ROOT / 'src', copy, ignore=shutil.ignore_patterns('__pycache__'))
        paths = os.pathsep.join(str(p) for p in sorted(copy.iterdir()))
        env = {**os.environ, 'PYTHONPATH': paths, 'PYTHONDONTWRITEBYTECODE': '1'}
        command = [sys.executable, '-c', f'{IMPORTS}; assert rths_bringup.__file__.startswith({str(copy)!r})']
        plain = [cpu_of(command, env) for _ in range(runs)]
        subprocess.run([sys.executable, '-m', 'compileall', '-q', str(copy)], check=True, capture_output=True)
        compiled = [cpu_of(command, env) for _ in range(runs)]
    before, after = statistics.median(plain), statistics.median(compiled)
    print(f'  imports of a rths process: {before:.3f} s CPU without bytecode, {after:.3f} s with: '
          f'{before - after:.3f} s less a process (ratio {after / before:.2f})')


def kernels() -> None:
    """Print the wall seconds of the kernels compiled one after the other and in two processes at once."""
    times = {}
    for label, command in (('one after the other', [sys.executable, '-c', SERIAL]),
                           ('two processes at once', [sys.executable, '-m', 'rths_engine.warm'])):
        with tempfile.TemporaryDirectory() as cache:
            start = time.perf_counter()
            subprocess.run(command, check=True, env={**os.environ, 'NUMBA_CACHE_DIR': cache}, capture_output=True,
                           timeout=1800)
            times[label] = time.perf_counter() - start
        print(f'  kernels from an empty cache, {label}: {times[label]:.1f} s', flush=True)
    print(f'  ratio {times["two processes at once"] / times["one after the other"]:.2f}')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=5)
    parser.add_argument('--kernels', action='store_true', help='also compile the kernels twice (minutes)')
    args = parser.parse_args()
    print(f'load average {os.getloadavg()[0]:.1f}', flush=True)
    imports(args.runs)
    if args.kernels:
        kernels()


if __name__ == '__main__':
    main()
