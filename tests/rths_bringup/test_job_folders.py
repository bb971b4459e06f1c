"""One job, one folder, through the commands: another kind refused naming what is there, --overwrite whole."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.support import CONFIG, ROOT

RTHS = [sys.executable, '-m', 'rths_bringup']
SHORT = ('--set', 'run.t_stop=0.02')


def rths(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*RTHS, *args], cwd=ROOT, capture_output=True, text=True, timeout=600, check=False)


@pytest.fixture(scope='module')
def run_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('jobs') / 'npc'
    done = rths('sim', '-s', 'npc', '-o', str(out), *SHORT)
    assert done.returncode == 0, done.stderr
    return out


def test_every_command_refuses_a_folder_of_another_kind_naming_it(run_folder):
    before = sorted(p.name for p in run_folder.iterdir())
    for args, command, theirs in (
            (('sweep', '-s', 'npc', *SHORT, '--grid', 'npc.g_p.y=0,800', '-o'), 'rths sweep', "a sweep's"),
            (('study', '--quick', *SHORT, '-o'), 'rths study', "a study's"),
            (('tune', 'npc', *SHORT, '--runs', '1', '-o'), 'rths tune npc', "a tuning's"),
            (('plot', str(run_folder), '-o'), 'rths plot', "a plot's"),
            (('export', str(run_folder), '-o'), 'rths export', "an export's"),
            (('paper', '--engine', 'inprocess', '--scenarios', 'npc', '--no-platform', *SHORT, '--overwrite', '-o'),
             'rths paper', "a paper reproduction's")):
        refused = rths(*args, str(run_folder))
        assert refused.returncode == 2, (command, refused.stderr)
        assert (f'{run_folder} holds a run; {command} writes only into an empty folder or {theirs}; choose another '
                '--out') in refused.stderr, refused.stderr
    assert sorted(p.name for p in run_folder.iterdir()) == before


def test_a_sweep_into_a_reproduction_is_refused_and_overwrite_leaves_nothing_of_the_earlier_sweep(tmp_path):
    paper = tmp_path / 'paper'
    assert rths('paper', '--engine', 'inprocess', '--scenarios', 'npc', '--no-platform', '--no-compensation', *SHORT,
                '-o', str(paper)).returncode == 0
    refused = rths('sweep', '-s', 'npc', *SHORT, '--grid', 'npc.g_p.y=0,800', '-o', str(paper), '--overwrite')
    assert refused.returncode == 2
    assert (f"{paper} holds a paper reproduction; rths sweep writes only into an empty folder or a sweep's"
            in refused.stderr)
    sweep = tmp_path / 'sweep'
    grid = ('sweep', '-s', 'npc', *SHORT, '--grid', 'npc.g_p.y=0,800', '--grid', 'run.exchange_every=1,2', '-j', '1')
    assert rths(*grid, '-o', str(sweep)).returncode == 0
    assert (sweep / 'stability_map.png').exists()
    again = rths('sweep', '-s', 'npc', *SHORT, '--grid', 'npc.g_p.y=0,400', '-j', '1', '-o', str(sweep), '--overwrite')
    assert again.returncode == 0, again.stderr
    assert sorted(p.name for p in sweep.iterdir()) == ['.rths-job', 'results.csv', 'results.json', 'results.jsonl',
                                                     'sweep.json']  # the earlier map is gone with its sweep
    assert json.loads((sweep / '.rths-job').read_text())['state'] == 'complete'


def test_plot_and_export_replace_only_their_own_kind_with_overwrite(run_folder, tmp_path):
    figures = tmp_path / 'figs'
    assert rths('plot', str(run_folder), '-o', str(figures)).returncode == 0
    refused = rths('plot', str(run_folder), '-o', str(figures), '--format', 'svg')
    assert refused.returncode == 2 and 'exists already, holding a plot (figures of rths plot)' in refused.stderr
    assert rths('plot', str(run_folder), '-o', str(figures), '--format', 'svg', '--overwrite').returncode == 0
    assert not list(figures.glob('*.png')) and list(figures.glob('*.svg'))  # no figure of the earlier plot left
    exported = tmp_path / 'csv'
    assert rths('export', str(run_folder), '-o', str(exported)).returncode == 0
    refused = rths('export', str(run_folder), '-o', str(figures), '--overwrite')
    assert refused.returncode == 2 and 'holds a plot (figures of rths plot); rths export writes only' in refused.stderr


def test_a_full_study_stopped_part_way_keeps_no_earlier_quick_report(tmp_path):
    out = tmp_path / 'study'
    quick = rths('study', '--config-dir', str(CONFIG), '--quick', '--set', 'run.t_stop=0.1', '-j', '1', '-o', str(out))
    assert quick.returncode == 0, quick.stderr
    assert (out / 'report.md').exists() and (out / 'npc_tuned.yaml').exists()
    process = subprocess.Popen([*RTHS, 'study', '--config-dir', str(CONFIG), '--set', 'run.t_stop=0.1', '-j', '1',
                                '-o', str(out)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert process.stderr is not None
        line = process.stderr.readline()  # the first map's sweep has started: the quick report is gone by now
        assert line.startswith('exchange_gp_x: 42 runs'), line
        time.sleep(1.0)
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=300)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 130, err
    left = {p.name for p in out.iterdir()}
    assert not left & {'report.md', 'report.html', 'npc_tuned.yaml', 'tune.json'}, left
    assert all('.partial' in p.name for p in out.glob('figures/*')), list(out.glob('figures/*'))
    record = json.loads((out / '.rths-job').read_text())
    assert record['kind'] == 'study' and record['state'] == 'partial' and 'no report' in err
