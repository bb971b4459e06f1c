"""The study reproduced once for the session, and `rths analyze --json` of its runs, for the report's tests.

`rths paper --engine inprocess` whole (the platform's runs included: its report is the Cartesian study's and
then the platform's section) is shared by tests/rths_analysis/test_report.py and test_platform_report.py:
one reproduction instead of one with the platform and one without.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from tests.support import ROOT
from tests.support.shared import shared_dir

RTHS = [sys.executable, '-m', 'rths_bringup']


def _reproduce(folder: Path) -> None:
    done = subprocess.run([*RTHS, 'paper', '--engine', 'inprocess', '--out', str(folder / 'paper')], cwd=ROOT,
                          capture_output=True, text=True, timeout=900, check=False)
    assert done.returncode == 0, done.stderr[-3000:]


@contextmanager
def reproduction(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The reproduction's folder: some 260 MB of bags, made once for the session (under xdist once for all its
    workers: `shared_dir`)."""
    with shared_dir(tmp_path_factory, 'paper', _reproduce) as folder:
        yield folder / 'paper'


def analysis_json(run: Path, reference: Path | None) -> dict[str, Any]:
    """What `rths analyze RUN [-r REFERENCE] --json` prints, the command run in this process (its imports paid
    once per worker, not once per call)."""
    from rths_bringup.cli import main

    args = ['analyze', str(run), *(['-r', str(reference)] if reference else []), '--json']
    done = CliRunner().invoke(main, args, catch_exceptions=False)
    assert done.exit_code == 0, done.output
    result: dict[str, Any] = json.loads(done.stdout)
    return result
