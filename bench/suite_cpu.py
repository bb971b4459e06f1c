"""Where the test suite's CPU goes: each test's CPU seconds (its worker's and its reaped children's) and wall seconds.

  RTHS_SUITE_CPU=/tmp/cpu.jsonl PYTHONPATH=bench ./run test -p suite_cpu     # record (every worker appends)
  python bench/suite_cpu.py /tmp/cpu.jsonl [--top 40]                        # the tests and files by CPU

The suite is bound by the CPU of what its tests run (two workers on two CPUs): the 10-minute target needs
to know which tests spend it, not which take longest on the wall clock beside a neighbour. A test's children
are counted when they are reaped (a `rths run` reaps its nodes), so a test's share includes its processes'.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import resource
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

ENV = 'RTHS_SUITE_CPU'


def _cpu() -> float:
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> Iterator[None]:
    """Setup, call and teardown of one test: CPU and wall seconds, appended as a JSON line."""
    del nextitem
    cpu, wall = _cpu(), time.monotonic()
    yield
    path = os.environ.get(ENV)
    if path:
        line = {'test': item.nodeid, 'cpu_s': round(_cpu() - cpu, 3), 'wall_s': round(time.monotonic() - wall, 3)}
        with open(path, 'a', encoding='utf-8') as out:
            out.write(json.dumps(line) + '\n')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('record', type=Path)
    parser.add_argument('--top', type=int, default=40)
    args = parser.parse_args()
    rows = [json.loads(line) for line in args.record.read_text(encoding='utf-8').splitlines() if line]
    cpu, wall = sum(r['cpu_s'] for r in rows), sum(r['wall_s'] for r in rows)
    print(f'{len(rows)} tests: {cpu:.0f} CPU-s, {wall:.0f} s of the workers\' wall clock')
    by_file: collections.Counter[str] = collections.Counter()
    for r in rows:
        by_file[r['test'].split('::')[0]] += r['cpu_s']
    print('\nfiles by CPU-s:')
    for name, seconds in by_file.most_common(args.top):
        print(f'{seconds:8.1f} {100 * seconds / cpu:5.1f} %  {name}')
    print('\ntests by CPU-s (wall s):')
    for r in sorted(rows, key=lambda r: -r['cpu_s'])[:args.top]:
        print(f'{r["cpu_s"]:8.1f} ({r["wall_s"]:6.1f})  {r["test"]}')


if __name__ == '__main__':
    main()
