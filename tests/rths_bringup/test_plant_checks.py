"""Every comparison checks what it compares: a reference of another plant is refused, or said so everywhere."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from rths_analysis.plot_style import Painter
from rths_analysis.plots import draw_errors
from rths_analysis.plots_deviation import draw_deviation
from rths_analysis.rundata import load_run
from tests.support import CONFIG, ROOT

RTHS = [sys.executable, '-m', 'rths_bringup']
SHORT = ('--set', 'run.t_stop=0.05')
DIFFERENCES = 'exp.m 0.5 ≠ 0.3813; contact.k_y 500000 ≠ 784800'
NOTE = f'against a reference of another plant: {DIFFERENCES}'


def canvas() -> Figure:
    """A figure drawn as the bench draws its own (on the Agg canvas the labels are placed with)."""
    figure = Figure()
    FigureCanvasAgg(figure)
    return figure


def rths(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*RTHS, *map(str, args)], cwd=ROOT, capture_output=True, text=True, timeout=600,
                          check=False)


@pytest.fixture(scope='module')
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A researcher's own foot (another mass, another ground), the study's reference, and the study's npc."""
    root = tmp_path_factory.mktemp('plants')
    made = {'mine': root / 'mine', 'reference': root / 'reference', 'npc': root / 'npc'}
    for args, out in ((('-s', 'npc', '--set', 'exp.m=0.5', '--set', 'contact.k_y=5e5'), made['mine']),
                      (('-s', 'reference'), made['reference']), (('-s', 'npc'), made['npc'])):
        done = rths('sim', *args, *SHORT, '-o', out)
        assert done.returncode == 0, done.stderr
    return made


def test_analyze_refuses_a_reference_of_another_plant_and_says_so_when_asked(runs):
    mine, reference = runs['mine'], runs['reference']
    refused = rths('analyze', mine, '-r', reference)
    assert refused.returncode == 2
    assert f'{reference} is a reference of another plant than {mine}: {DIFFERENCES}' in refused.stderr
    assert '--other-plant' in refused.stderr
    anyway = rths('analyze', mine, '-r', reference, '--other-plant', '--json')
    assert anyway.returncode == 0, anyway.stderr
    assert json.loads(anyway.stdout)['notes'] == [NOTE]
    table = rths('analyze', mine, '-r', reference, '--other-plant')
    assert f'against the reference: {NOTE}' in table.stdout and NOTE in table.stderr
    same = rths('analyze', runs['npc'], '-r', reference, '--json')  # the same plant: nothing to say
    assert same.returncode == 0 and json.loads(same.stdout)['notes'] == []


def test_plot_refuses_and_each_figure_against_the_reference_says_so(runs, tmp_path):
    mine, reference = runs['mine'], runs['reference']
    refused = rths('plot', mine, '-r', reference, '-o', tmp_path / 'figs')
    assert refused.returncode == 2 and DIFFERENCES in refused.stderr and not (tmp_path / 'figs').exists()
    anyway = rths('plot', mine, '-r', reference, '-o', tmp_path / 'figs', '--other-plant')
    assert anyway.returncode == 0 and NOTE in anyway.stderr
    run, ref = load_run(mine), load_run(reference)
    painter = Painter([run], ref, {run.name: ref}, {(run.name, ref.name): NOTE})
    deviation, errors = canvas(), canvas()
    draw_deviation(deviation, painter)
    assert deviation.axes[0].get_title(loc='left').splitlines() == ['mine against reference', f'mine: {NOTE}']
    draw_errors(errors, painter)
    assert errors.axes[1].get_title(loc='left').splitlines()[1:] == [f'mine: {NOTE}']


def test_the_deviation_figure_names_each_run_s_reference(runs):
    npc, reference, mine = (load_run(runs[name]) for name in ('npc', 'reference', 'mine'))
    figure = canvas()
    draw_deviation(figure, Painter([npc, mine], None, {'npc': reference, 'mine': npc}))
    assert figure.axes[0].get_title(loc='left') == 'npc against reference; mine against npc'


def test_compare_says_which_parameters_differ_before_whether_the_bags_do(runs, tmp_path):
    differ = rths('compare', runs['mine'], runs['npc'])
    assert differ.returncode == 1
    lines = differ.stdout.splitlines()
    assert lines[0] == f"parameters differ (2, A's value first): {DIFFERENCES}: two configurations compared"
    assert len(lines) > 1 and all(': ' in line for line in lines[1:])  # then the topics that differ
    copy = tmp_path / 'copy'
    shutil.copytree(runs['npc'], copy)
    same = rths('compare', runs['npc'], copy)
    assert same.returncode == 0 and same.stdout.splitlines()[0] == 'parameters: the same (params.yaml)'
    assert same.stdout.splitlines()[1].startswith('identical: ')


def test_paper_refuses_a_reference_of_another_plant_before_anything_runs(tmp_path):
    config = tmp_path / 'config'
    shutil.copytree(CONFIG, config)
    overlay = config / 'scenarios' / 'reference.yaml'
    overlay.write_text(overlay.read_text() + '    exp:\n      m: 0.5\n')
    out = tmp_path / 'paper'
    args = ('paper', '--config-dir', config, '--engine', 'inprocess', '--scenarios', 'reference,npc',
            '--no-platform', '--no-compensation', *SHORT, '-o', out)
    refused = rths(*args)
    assert refused.returncode == 2 and not out.exists()
    assert 'reference is a reference of another plant than npc: exp.m 0.3813 ≠ 0.5' in refused.stderr
    anyway = rths(*args, '--other-plant')
    assert anyway.returncode == 0, anyway.stderr  # two runs: the findings are not decided, no failure
    report = (out / 'report.md').read_text(encoding='utf-8')
    assert '> **Warning: compared against a reference of another plant** (`--other-plant`)' in report
    assert '> - `npc`: against a reference of another plant: exp.m 0.3813 ≠ 0.5' in report
    assert '*Against the reference:* against a reference of another plant: exp.m 0.3813 ≠ 0.5.' in report
