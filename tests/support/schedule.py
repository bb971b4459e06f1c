"""How `./run test` hands the tests to its pytest-xdist workers: the longest work first, the heaviest files spread.

Under ``--dist loadgroup --no-loadscope-reorder`` a work unit is an xdist_group, given to the next worker with
room in the order the tests were collected. Each test file is one unit (its module fixtures made once, as
under ``--dist loadfile``), except a file marked ``spread``, whose tests are a unit each; the units are put
longest first by their tests' seconds in tests/durations.json (measured in a whole run), so that no long test
starts last while the other worker has nothing left to do. Which worker runs a test changes nothing it checks.
"""

from __future__ import annotations

import json
import sys
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import pytest

DURATIONS = Path(__file__).resolve().parents[1] / 'durations.json'
"""Seconds (setup, call and teardown) of the tests that take more than a moment, by node id."""
UNKNOWN_S = 0.5
"""A test not in DURATIONS: one of the many that take less than a second or two."""
LISTED_S = 2.0
"""The shortest a test must take to be listed in DURATIONS (the rest are UNKNOWN_S)."""


def load_durations(path: Path = DURATIONS) -> dict[str, float]:
    """The recorded seconds by node id; none when the file is missing (every test then UNKNOWN_S)."""
    try:
        return {str(k): float(v) for k, v in json.loads(path.read_text(encoding='utf-8')).items()}
    except FileNotFoundError:
        return {}


def unit_of(item: pytest.Item) -> str:
    """The work unit of a test: its file, or the test itself in a file marked ``spread``."""
    return item.nodeid if item.get_closest_marker('spread') else item.nodeid.split('::', 1)[0]


def arrange(items: list[pytest.Item], durations: Mapping[str, float]) -> None:
    """Mark each test with its unit's xdist_group and order the units longest first (in place).

    Within a unit the tests keep their order; units of equal length keep theirs (a stable sort).
    """
    units: dict[str, list[pytest.Item]] = {}
    for item in items:
        units.setdefault(unit_of(item), []).append(item)
    seconds = {name: sum(durations.get(i.nodeid, UNKNOWN_S) for i in tests) for name, tests in units.items()}
    ordered = sorted(units, key=lambda name: -seconds[name])
    items[:] = [item for name in ordered for item in units[name]]
    for item in items:
        item.add_marker(pytest.mark.xdist_group(unit_of(item)))


def from_junit(paths: Sequence[Path]) -> dict[str, float]:
    """Each test's seconds in pytest's JUnit XML reports (``--junitxml``), the later report winning."""
    out: dict[str, float] = {}
    for path in paths:
        for case in ET.parse(path).getroot().iter('testcase'):
            module = case.get('classname', '').replace('.', '/') + '.py'
            out[f'{module}::{case.get("name", "")}'] = float(case.get('time', '0'))
    return out


def main(argv: Sequence[str]) -> None:
    """``python -m tests.support.schedule REPORT.xml...``: rewrite tests/durations.json from whole runs' reports."""
    measured = from_junit([Path(a) for a in argv])
    kept = {k: round(v, 1) for k, v in sorted(measured.items(), key=lambda kv: -kv[1]) if v >= LISTED_S}
    DURATIONS.write_text(json.dumps(kept, indent=1, ensure_ascii=False) + '\n', encoding='utf-8')
    print(f'{DURATIONS}: {len(kept)} of {len(measured)} tests, {sum(measured.values()):.0f} s in all',
          file=sys.stderr)


if __name__ == '__main__':
    main(sys.argv[1:])
