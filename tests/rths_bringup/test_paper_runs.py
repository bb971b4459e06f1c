"""`rths paper` over ROS 2: a run's bag, written by a helper process while the next run starts, is the engine's."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from rths_analysis.compare import compare_bags
from tests.support import ROOT
from tests.support.domains import run_env

pytestmark = pytest.mark.ros
RTHS = [sys.executable, '-m', 'rths_bringup']
DOMAINS = (150, 229)
"""As tests/rths_bringup/test_distributed.py's: each launcher takes a domain in this range no other run holds."""
SHORT = ('--set', 'run.t_stop=0.05')


def test_each_bag_written_beside_the_next_run_is_the_in_process_engine_s(tmp_path, clean_machine):
    out = tmp_path / 'paper'
    done = subprocess.run([*RTHS, 'paper', '--scenarios', 'reference,npc', *SHORT, '--no-platform',
                           '--no-compensation', '-o', str(out)], cwd=ROOT, capture_output=True, text=True,
                          timeout=600, check=False, env=run_env(*DOMAINS))
    assert done.returncode == 0, done.stderr[-3000:]  # two runs: the findings not decided, no failure
    for name in ('reference', 'npc'):
        sim = subprocess.run([*RTHS, 'sim', '-s', name, *SHORT, '-o', str(tmp_path / 'sim' / name)], cwd=ROOT,
                             capture_output=True, text=True, timeout=300, check=False)
        assert sim.returncode == 0, sim.stderr[-2000:]
        result = compare_bags(out / name, tmp_path / 'sim' / name)
        assert result.identical, (name, result.differences)
        assert result.messages == 501 * 11
        summary = json.loads((out / name / 'summary.json').read_text())
        assert summary['engine'] == 'distributed' and summary['status'] == 'finished', summary['reason']
        assert summary['extra']['bag_written_by'] == 'launcher, from the journals'
        assert summary['extra']['messages_per_topic']['ip/command'] == 501
        assert not (out / name / 'journals').exists()  # the bag whole: the journals removed
        assert f'{name}: finished - 501/501 samples' in done.stderr
    report = (out / 'report.md').read_text(encoding='utf-8')
    assert 'figures/deviation.png' in report and (out / 'figures' / 'deviation.png').stat().st_size > 10_000
