"""The study on the Stewart platform as the report shows it: `rths paper`'s section read back from report.html.

One reproduction (the in-process engine, the study's full runs) is shared by the module. Every cell
of the section's measures tables must be `rths analyze --json` of that run on that transfer system;
the five findings must hold on the platform, and with the lag servo (identical legs: the Cartesian
twin to first order, docs/MODEL.md §13) give the Cartesian twin's numbers to within a few per cent,
except the chaotic no_npc run's x and φ (docs/MODEL.md §10: two correct codes drift apart there); the
legs' speeds must be the bag's, and the supervised run held where the unsupervised one first passes
the bound.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rths_analysis.bag import read_topics
from rths_analysis.findings import decide
from rths_analysis.report_tables import md_number
from rths_analysis.rundata import load_run
from rths_common.topics import RIG_LEGS_MEASURED
from tests.support import ROOT, STUDY
from tests.support.page import Page, read_page
from tests.support.reproduction import analysis_json, reproduction

pytestmark = pytest.mark.slow  # `rths paper` whole, shared by the module's tests

RTHS = [sys.executable, '-m', 'rths_bringup']
THROUGH = ('no_npc', 'npc', 'high_damping')
REFERENCE_OF = {'no_npc': 'reference', 'npc': 'reference', 'high_damping': 'high_damping_reference'}
SYSTEMS = {'Cartesian twin': '', 'platform, lag': 'platform/lag', 'platform, cascade': 'platform/cascade'}
"""Each transfer system's run folders under the reproduction."""
MEASURES: dict[str, tuple[tuple[str, ...], bool]] = {
    'delay': (('delay_ms',), False), 'RMS e_track': (('tracking', 'rms'), True),
    'RMS e_ref': (('reference', 'rms'), True), 'max |q_N − q_N^ref|': (('deviation_peak',), True)}
"""Label -> (path into one DoF of `rths analyze --json`, scaled like a pose: mm, φ in mrad)."""
FEW_PERCENT = 0.02
"""Lag platform against the Cartesian twin: measured within 0.5 % on the stable runs and no_npc's y."""


def rths(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*RTHS, *args], cwd=ROOT, capture_output=True, text=True, timeout=900, check=False)


@pytest.fixture(scope='module')
def paper(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The study reproduced by `rths paper` with the in-process engine, the platform's runs included (default);
    shared with test_report."""
    with reproduction(tmp_path_factory) as folder:
        yield folder


@pytest.fixture(scope='module')
def page(paper: Path) -> Page:
    return read_page(paper / 'report.html')


@pytest.fixture(scope='module')
def analysis(paper: Path) -> dict[tuple[str, str], Any]:
    """`rths analyze --json` of every run through the actuator on every transfer system, by (system, scenario)."""
    out = {}
    for system, folder in SYSTEMS.items():
        for scenario in THROUGH:
            run = paper / folder / scenario
            out[system, scenario] = analysis_json(run, paper / REFERENCE_OF[scenario])
    return out


def test_the_platform_tables_are_the_analysis_cell_by_cell(page, analysis):
    for scenario in THROUGH:
        rows = page.table(f'{scenario} on every transfer system, against {REFERENCE_OF[scenario]}')
        assert rows[0] == ['measure', 'transfer system', 'x', 'y', 'φ', 'unit']
        seen = set()
        for label, system, *cells in rows[1:]:
            assert len(cells) == 4, (scenario, label, cells)  # a '|' in a label splits no cell
            path, pose = MEASURES[label]
            assert cells[3] == ('mm (φ: mrad)' if pose else 'ms')
            for dof, cell in zip(('x', 'y', 'phi'), cells[:3], strict=True):
                value = analysis[system, scenario]['dofs'][dof]
                for key in path:
                    value = value[key]
                shown = value * 1e3 if pose else value
                assert float(cell) == pytest.approx(shown, rel=5e-4), (scenario, label, system, dof)
            seen.add((label, system))
        assert seen == {(label, system) for label in MEASURES for system in SYSTEMS}


def test_the_findings_hold_on_the_platform_and_the_lag_is_the_cartesian_twin(paper, page, analysis):
    rows = page.table('The findings on the platform')
    assert rows[0] == ['finding', 'measure', *SYSTEMS, 'unit']
    verdicts = [row for row in rows[1:] if row[1] == 'verdict']
    assert [row[0] for row in verdicts] == ['1', '2', '3', '4', '5']
    assert all(row[2:5] == ['holds'] * 3 for row in verdicts), verdicts
    runs = {name: load_run(paper / name) for name in STUDY}
    for system, folder in SYSTEMS.items():  # the table is findings.decide on those runs, in mm, mrad, s
        decided = decide({**runs, **{n: load_run(paper / folder / n) for n in THROUGH}}) if folder else decide(runs)
        column = 2 + list(SYSTEMS).index(system)
        shown = [row for row in rows[1:] if row[1] != 'verdict']
        numbers = [(f.number, v) for f in decided for v in f.numbers.values()]
        assert len(shown) == len(numbers) == 16
        for row, (number, value) in zip(shown, numbers, strict=True):
            scale = 1e3 if row[-1] in ('mm', 'mrad') else 1.0
            assert int(row[0]) == number and float(row[column]) == pytest.approx(value * scale, rel=5e-4), row
    cartesian = {(row[0], row[1]): float(row[2]) for row in rows[1:] if row[1] != 'verdict'}
    lag = {(row[0], row[1]): float(row[3]) for row in rows[1:] if row[1] != 'verdict'}
    for key, value in cartesian.items():
        if key[0] == '2' and key[1] != 'max |Δy_N|':
            continue  # no_npc's x and φ: chaotic, judged by the finding's criteria alone
        assert lag[key] == pytest.approx(value, rel=FEW_PERCENT), key
    for scenario in THROUGH:  # the measures too: delay, RMS errors, deviation
        for dof in ('x', 'y', 'phi'):
            if scenario == 'no_npc' and dof != 'y':
                continue
            ours, theirs = (analysis[s, scenario]['dofs'][dof] for s in ('platform, lag', 'Cartesian twin'))
            for key in ('delay_ms', 'deviation_peak'):
                assert ours[key] == pytest.approx(theirs[key], rel=FEW_PERCENT), (scenario, dof, key)
            for kind in ('tracking', 'reference'):
                assert ours[kind]['rms'] == pytest.approx(theirs[kind]['rms'], rel=FEW_PERCENT), (scenario, dof, kind)


def _leg_speeds(run: Path) -> tuple[np.ndarray, np.ndarray]:
    """The exchanges' times (s) and the measured legs' speeds (m/s) from each exchange to the next, of a run's bag."""
    names = [topic.resolve() for topic in RIG_LEGS_MEASURED]
    data, _ = read_topics(run, names)
    (stamps, first), (_, second) = data[names[0]], data[names[1]]
    t = stamps * 1e-9
    return t, np.abs(np.diff(np.hstack([first, second]), axis=0)) / np.diff(t)[:, None]


def test_the_legs_speeds_and_the_supervisor_that_would_hold_the_run_without_npc(paper, page):
    rows = page.table('The supervisor on the platform')
    assert rows[0] == ['run', 'max leg speed (mm/s)', 'leg', 'at (s)', 'first beyond the hold bound (s)',
                       'leg beyond it', 'first beyond the rating (s)']
    assert [row[0] for row in rows[1:]] == [f'platform/{s}/{n}' for s in ('lag', 'cascade') for n in THROUGH]
    hold = 0.9 * 0.5  # safety.leg_ratio × stewart.v_leg_max of config/paper.yaml
    for name, peak, leg, at, beyond, _, _ in rows[1:]:
        t, speeds = _leg_speeds(paper / name)
        k, fastest = np.unravel_index(int(np.argmax(speeds)), speeds.shape)
        assert (peak, at) == (md_number(speeds[k, fastest] * 1e3), md_number(t[k + 1])), name
        assert int(leg) == int(fastest) + 1
        assert (beyond == 'never') == (speeds.max() <= hold), name
    lag = next(row for row in rows if row[0] == 'platform/lag/no_npc')
    assert lag[4] != 'never'  # the lag's legs cannot follow the run without NPC
    assert all(row[4] == 'never' for row in rows[1:] if not row[0].endswith('no_npc'))
    summary = json.loads((paper / 'platform/lag/no_npc_supervised/summary.json').read_text())
    assert summary['status'] == 'held' and summary['samples'] < summary['samples_expected']
    (stop,) = summary['initial_state']['safety']['acted']
    assert stop['limit'] == f'leg_speed.{lag[5]}' and stop['bound'] == pytest.approx(hold)
    # held where the run without it first passes: the same exchange, its time unrounded, and the cell that time
    t, speeds = _leg_speeds(paper / 'platform/lag/no_npc')
    first = int(np.flatnonzero(np.any(speeds > hold, axis=1))[0]) + 1
    assert stop['sample'] == first * summary['exchange_every']
    assert stop['t'] == pytest.approx(t[first], rel=1e-12)
    assert lag[4] == md_number(t[first])
    (told,) = [p for p in page.paragraphs if p.startswith('platform/lag/no_npc_supervised, the same run as '
                                                           'platform/lag/no_npc with the supervisor on: held after ')]
    assert f'leg_speed.{lag[5]} = {stop["value"] * 1e3:.4g} mm/s beyond its hold bound of 450 mm/s' in told


def test_the_section_names_its_runs_engine_and_figure(paper, page):
    rows = page.table('Runs on the platform')
    assert [row[0] for row in rows[1:]] == [*(f'platform/{s}/{n}' for s in ('lag', 'cascade') for n in THROUGH),
                                           'platform/lag/no_npc_supervised']
    for name, files, overrides, t_stop, dt, exchange, status, _ in rows[1:]:
        servo = name.split('/')[1]
        supervised = name.endswith('supervised')
        assert overrides == (f'run.rig=stewart, stewart.servo={servo}, '
                             f'safety.enabled={"true" if supervised else "false"}')
        assert files.startswith('config/paper.yaml, config/scenarios/')
        assert (t_stop, dt, exchange) == ('4', '0.1', '1 (0.1 ms)')
        assert status.startswith('held after t = ') if supervised else status == 'finished'  # a stop says when
        assert json.loads((paper / name / 'summary.json').read_text())['engine'] == 'inprocess'
    (intro,) = [p for p in page.paragraphs if p.startswith("The study's runs through the actuator again")]
    assert 'in-process engine (no ROS)' in intro and 'whatever --engine says' in intro
    assert 'safety.enabled=false' in intro
    assert page.images.count('platform_deviation_y') == 1 and len(page.images) == 12  # and compensation's two
    assert (paper / 'figures' / 'platform_deviation_y.png').stat().st_size > 10_000


def test_an_earlier_reproduction_with_the_platform_is_replaced_and_nothing_else(tmp_path):
    out = tmp_path / 'paper'
    short = ('--engine', 'inprocess', '--scenarios', 'reference,npc', '--set', 'run.t_stop=0.01', '-o', str(out))
    done = rths('paper', *short)
    assert done.returncode == 0, done.stderr  # on two runs the findings are not decided: no failure
    assert sorted(p.name for p in (out / 'platform').iterdir()) == ['cascade', 'lag']
    assert sorted(p.name for p in (out / 'platform' / 'lag').iterdir()) == ['npc']
    assert (out / 'compensation' / 'table.csv').is_file()  # the tracking compensation section's, replaced too
    again = rths('paper', *short, '--overwrite', '--no-compensation')
    assert again.returncode == 0, again.stderr
    assert not (out / 'compensation').exists()
    (out / 'platform' / 'lag' / 'mine.txt').write_text('keep me')
    refused = rths('paper', *short, '--overwrite', '--no-compensation')
    assert refused.returncode == 2 and 'platform/lag/mine.txt' in refused.stderr
    assert (out / 'platform' / 'lag' / 'mine.txt').read_text() == 'keep me'
    text = (out / 'report.md').read_text(encoding='utf-8')
    assert 'platform, lag: no_npc, high_damping, high_damping_reference not run' in text
    assert not math.isnan(float(json.loads((out / 'platform/lag/npc/summary.json').read_text())['wall_time_s']))
