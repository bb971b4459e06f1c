"""The report as a reader meets it: `rths paper`'s report.html read back table by table, cell by cell.

Every number in a measures table must be the one `rths analyze --json` gives for that run,
DoF and measure (a '|' in a row label once split the Markdown cell and shifted the numbers
under the wrong axis). The report must name its conditions and warn when they are not the
study's; a contact lasting to the run's end is no lift-off.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path

import pytest

from tests.support import ROOT, STUDY
from tests.support.page import read_page
from tests.support.reproduction import analysis_json, reproduction

pytestmark = pytest.mark.slow  # `rths paper` whole, shared by the module's tests

RTHS = [sys.executable, '-m', 'rths_bringup']
REFERENCE_OF = {'no_npc': 'reference', 'npc': 'reference', 'high_damping': 'high_damping_reference'}
# measure label -> (path into one DoF of `rths analyze --json`, scaled to mm / mrad like a pose)
MEASURES: dict[str, tuple[tuple[str, ...], bool]] = {
    'RMS e_track': (('tracking', 'rms'), True), 'peak e_track': (('tracking', 'peak'), True),
    'NRMS e_track': (('tracking', 'nrms'), False), 'NPeak e_track': (('tracking', 'npeak'), False),
    'delay': (('delay_ms',), False), 'E transfer system': (('transfer_energy_j',), False),
    'RMS e_ref': (('reference', 'rms'), True), 'peak e_ref': (('reference', 'peak'), True),
    'NRMS e_ref': (('reference', 'nrms'), False), 'NPeak e_ref': (('reference', 'npeak'), False),
    'r(e_track, e_ref)': (('error_correlation',), False),
    'max |q_N − q_N^ref|': (('deviation_peak',), True),
    'deviation: dominant f': (('deviation_frequency_hz',), False),
    'deviation: amplitude': (('deviation_amplitude',), True),
    'E dissipated by NPC': (('npc_dissipated_j',), False),
}


def text_of(path: Path) -> str:
    """The page's visible text, tags dropped."""
    return re.sub(r'<[^>]+>', '', re.sub(r'src="data:[^"]+"', '', path.read_text(encoding='utf-8')))


def rths(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*RTHS, *args], cwd=ROOT, capture_output=True, text=True, timeout=600, check=False)


@pytest.fixture(scope='module')
def paper(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The study reproduced by `rths paper` with the in-process engine, shared with test_platform_report."""
    with reproduction(tmp_path_factory) as folder:
        yield folder


def test_the_measures_tables_are_the_analysis_cell_by_cell(paper):
    page = read_page(paper / 'report.html')
    for name in STUDY:
        reference = REFERENCE_OF.get(name)
        expected = analysis_json(paper / name, paper / reference if reference else None)
        heading = f'{name} against {reference}' if reference else name
        (rows,) = [rows for title, rows in page.tables if title == heading and rows[0][0] == 'measure']
        assert rows[0] == ['measure', 'x', 'y', 'φ', 'unit']
        labels = [row[0] for row in rows[1:]]
        assert len(labels) == len(set(labels)) >= 6
        for label, *cells in rows[1:]:
            assert len(cells) == 4, (name, label, cells)  # three DoF cells and the unit: nothing split
            path, pose = MEASURES[label]
            assert cells[3] == ('mm (φ: mrad)' if pose else cells[3])
            for dof, cell in zip(('x', 'y', 'phi'), cells[:3], strict=True):
                value = expected['dofs'][dof]
                for key in path:
                    value = value[key] if value is not None else None
                if value is None or (isinstance(value, float) and math.isnan(value)):
                    assert cell == '-', (name, label, dof)
                    continue
                shown = value * 1e3 if pose else value
                assert float(cell) == pytest.approx(shown, rel=5e-4, abs=1e-12), (name, label, dof, cell, shown)
    # the number the split once put under the wrong axis: npc's deviation, x in mm and φ in mrad
    (npc,) = [rows for title, rows in page.tables if title == 'npc against reference' and rows[0][0] == 'measure']
    deviation = next(row for row in npc if row[0] == 'max |q_N − q_N^ref|')
    expected = analysis_json(paper / 'npc', paper / 'reference')['dofs']
    assert float(deviation[3]) == pytest.approx(expected['phi']['deviation_peak'] * 1e3, rel=5e-4)
    assert float(deviation[1]) == pytest.approx(expected['x']['deviation_peak'] * 1e3, rel=5e-4)


def test_the_compensation_section_s_loops_without_a_compensator_are_the_study_s_runs(paper):
    """Its nominal rows without a compensator are npc and no_npc (fast engine), as `rths analyze` gives them."""
    page = read_page(paper / 'report.html')
    headings = [title for title, _ in page.tables]
    assert headings.index('Tracking compensation') < headings.index('npc against reference')  # before Measures
    main = page.table('Tracking compensation')
    assert main[0][4:11] == ['peak y deviation (mm)', 'vs NPC alone', 'peak e_track,y (mm)', 'RMS e_track,y (mm)',
                             'peak e_ref,y (mm)', 'RMS e_ref,y (mm)', 'E_NPC,y (J)']
    for name, npc in (('npc', 'on'), ('no_npc', 'off')):
        y = analysis_json(paper / name, paper / 'reference')['dofs']['y']
        (row,) = [r for r in main if r[:3] == ['nominal', 'none', npc]]
        assert row[3] == '1/1'
        for cell, value in zip((row[4], *row[6:10]), (y['deviation_peak'], y['tracking']['peak'], y['tracking']['rms'],
                                                       y['reference']['peak'], y['reference']['rms']), strict=True):
            assert float(cell) == pytest.approx(1e3 * value, rel=5e-4), (name, cell, value)
    assert [r[0] for r in page.table('ILC, error per trial')[1:]] == [str(k) for k in range(1, 11)]
    assert (paper / 'compensation' / 'table.csv').is_file()
    assert {'compensation', 'ILC'} <= set(page.images)


def test_the_contact_tables_are_the_analysis(paper):
    page = read_page(paper / 'report.html')
    expected = analysis_json(paper / 'reference', None)['contact']
    tables = [rows for title, rows in page.tables if title == 'reference' and rows[0][0] == 'contact point']
    (rows,) = tables
    for point, first, last, touchdowns in rows[1:]:
        assert float(first) == pytest.approx(expected[point]['first_contact_s'], rel=5e-4)
        assert float(last) == pytest.approx(expected[point]['last_contact_s'], rel=5e-4)
        assert int(touchdowns) == expected[point]['touchdowns']


def test_the_report_names_its_conditions(paper):
    page = read_page(paper / 'report.html')
    assert not page.quotes  # the study's configuration: no warning
    made = next(item for item in page.items if item.startswith('Made: '))
    assert datetime.now(UTC).strftime('%Y-%m-%d') in made
    project = next(item for item in page.items if item.startswith('Project: rths_bringup '))
    match = re.search(r'commit ([0-9a-f]{40})', project)
    assert match, project  # the checkout's commit: HEAD then, so HEAD or an ancestor of it now
    assert subprocess.run(['git', '-C', str(ROOT), 'merge-base', '--is-ancestor', match.group(1), 'HEAD'],
                          check=False).returncode == 0
    assert any(item == 'Engine: in-process engine (no ROS).' for item in page.items)
    (conditions,) = [rows for title, rows in page.tables if title == 'Conditions']
    assert conditions[0] == ['run', 'parameter files (in order)', 'overrides', 't_stop (s)', 'ΔT (ms)',
                             'exchange period N (T_x)']
    assert [row[0] for row in conditions[1:]] == list(STUDY)
    for name, files, overrides, t_stop, dt, exchange in conditions[1:]:
        assert files == f'config/paper.yaml, config/scenarios/{name}.yaml'
        assert (overrides, t_stop, dt, exchange) == ('-', '4', '0.1', '1 (0.1 ms)')


def test_findings_in_one_unit_per_quantity_with_their_source(paper):
    text = text_of(paper / 'report.md')
    measured = re.findall(r'- Measured: (.*)\.', text)
    assert len(measured) == 5
    numbers = [re.findall(r' = [-0-9.e+]+( [a-z]+)?(?:, |$)', line) for line in measured]
    assert [len(n) for n in numbers] == [5, 4, 4, 2, 1]
    units = {unit.strip() for found in numbers for unit in found}
    assert units == {'', 's', 'mm', 'mrad'}  # never m or rad beside mm and mrad in the tables
    assert text.count('- Where from: ') == 5 and text.count('docs/MODEL.md §10') >= 5
    npc = analysis_json(paper / 'npc', paper / 'reference')['dofs']
    assert f'max |Δy_N| = {npc["y"]["deviation_peak"] * 1e3:.4g} mm' in text


def test_the_figures_show_the_findings(paper):
    page = read_page(paper / 'report.html')
    # the study's nine, the platform section's one, and the tracking compensation section's two (its methods,
    # ILC's trials)
    assert page.images == ['fig5_3_disc', 'fig5_3_disc_path', 'fig5_4_errors_x', 'fig5_5_beam',
                           'fig5_6_interface_wrench', 'ground_reaction', 'npc_damping', 'npc_power_ratio', 'deviation',
                           'platform_deviation_y', 'compensation', 'ILC']
    html = (paper / 'report.html').read_text(encoding='utf-8')
    assert html.count('src="data:image/png;base64,') == 12 and 'src="figures' not in html
    assert len(page.captions) >= 9
    ratio = next(c for c in page.captions if 'P̃_err/P̃_tot' in c)
    assert 'idle' in ratio and 'saturated' in ratio
    assert any('each run against its own reference' in c for c in page.captions)


def test_runs_off_the_study_s_configuration_are_named_and_a_contact_to_the_end_is_no_lift_off(tmp_path):
    out = tmp_path / 'off'
    done = rths('paper', '--engine', 'inprocess', '--no-platform', '--scenarios', 'reference,npc',
                '--set', 'run.t_stop=3.5', '--set', 'npc.g_p=400', '--set', 'run.exchange_every=2', '--out', str(out))
    assert done.returncode == 0, done.stderr[-3000:]
    page = read_page(out / 'report.html')
    (warning,) = page.quotes
    assert 'not the study\'s configuration' in warning
    assert 'npc.g_p = [400.0, 400.0, 400.0] (the study: [800.0, 800.0, 800.0])' in warning
    assert 'run.exchange_every = 2 (the study: 1)' in warning and 'run.t_stop = 3.5 (the study: 4.0)' in warning
    (conditions,) = [rows for title, rows in page.tables if title == 'Conditions']
    npc = next(row for row in conditions if row[0] == 'npc')
    assert npc[2:] == ['run.t_stop=3.5, npc.g_p=400, run.exchange_every=2', '3.5', '0.1', '2 (0.2 ms)']
    expected = analysis_json(out / 'reference', None)
    assert expected['contact']['foot']['until_end'] is True  # the study's lift-off is at 3.4-3.6 s
    assert expected['sample_spacing_s'] == pytest.approx(2e-4)
    (contact,) = [rows for title, rows in page.tables if title == 'reference' and rows[0][0] == 'contact point']
    foot = next(row for row in contact if row[0] == 'foot')
    assert foot[2] == 'in contact at the run\'s end: no lift-off within the run'
    text = text_of(out / 'report.md')
    assert 'Not decided: the run(s) no_npc, high_damping, high_damping_reference were not run' in text


def test_a_compensated_study_keeps_its_references_ideal(tmp_path):
    """--set compensation.* compensates the runs through the actuator, not the ideal reference (nothing to make up
    for there: the nominal lag's inverse of an ideal actuator diverges)."""
    out = tmp_path / 'compensated'
    done = rths('paper', '--engine', 'inprocess', '--no-platform', '--scenarios', 'reference,npc',
                '--set', 'run.t_stop=0.5', '--set', 'compensation.method=inverse', '--out', str(out))
    assert done.returncode == 0, done.stderr[-3000:]
    for name, method in (('reference', 'none'), ('npc', 'inverse')):
        summary = json.loads((out / name / 'summary.json').read_text())
        assert summary['status'] == 'finished', summary['reason']
        assert f"compensation:\n      method: '{method}'" in (out / name / 'params.yaml').read_text()
