"""The tracking compensation section (issue 20, item 2) as a reader meets it: report.html read back cell by cell.

Every number of its tables must be the runs' own, recomputed here from fresh runs of the fast engine
(the disc's deviation and the errors from the signals, J1–J9 by the benchmark's criteria); a method
that diverges on some actuators must be said to, on those actuators; ILC's table is its trials'.
"""

from __future__ import annotations

import csv
import statistics
from pathlib import Path

import numpy as np
import pytest

from rths_analysis.report import html_page
from rths_common.paramfiles import with_overrides
from rths_engine.fast_rig import simulate_loop
from rths_study.benchmark import of_runs
from rths_study.compensation import COMPENSATORS, FOLDER, actuators, section
from rths_study.ilc_trials import run_trials
from rths_study.spec import plan
from rths_study.sweep import Runner
from tests.support import scenario
from tests.support.figures import MIN_WIDTH_PX, checked_figures, png_width
from tests.support.page import read_page

PLANTS, TRIALS = 6, 3
"""Six of the seeded actuators: without NPC and compensator, five of them diverge within the 4 s and one does not."""
SHOWN = ('deviation', 'peak_track', 'rms_track', 'peak_ref', 'rms_ref', 'npc_energy')


def measures(run, reference) -> dict[str, float]:
    """The table's y measures of a run, from its signals: the disc's peak deviation, peak and RMS errors, E_NPC."""
    n = min(run.signals.shape[1], reference.signals.shape[1])
    q, q_act, q_ref = run.column('q_ip_y'), run.column('q_ip_actual_y'), reference.column('q_ip_y')[:n]
    e_track, e_ref = q - q_act, q_ref - q_act[:n]
    t_x = run.dt * run.exchange_every
    rate = np.diff(q, prepend=q[0]) / t_x
    return {'deviation': float(np.max(np.abs(run.column('y_num')[:n] - reference.column('y_num')[:n]))),
            'peak_track': float(np.max(np.abs(e_track))), 'rms_track': float(np.sqrt(np.mean(e_track ** 2))),
            'peak_ref': float(np.max(np.abs(e_ref))), 'rms_ref': float(np.sqrt(np.mean(e_ref ** 2))),
            'npc_energy': float(np.sum(run.column('f_d_y') * rate) * t_x)}


def shown(values: list[float], scale: float, single: bool, spread: bool = False) -> str:
    """A cell as the section writes it: a run's value, or the median (with the range, if ``spread``)."""
    values = [scale * v for v in values]
    if not values:
        return '–'
    if single:
        return f'{values[0]:.4g}'
    median = f'{statistics.median(values):.4g}'
    return f'{median} ({min(values):.3g}–{max(values):.3g})' if spread else median


def close(cell: str, expected: str) -> None:
    """The numbers of a cell against the recomputed ones, to the digits shown (the last one may round apart)."""
    got = [float(v) for v in cell.replace('(', ' ').replace(')', ' ').replace('–', ' ').split()]
    want = [float(v) for v in expected.replace('(', ' ').replace(')', ' ').replace('–', ' ').split()]
    assert len(got) == len(want), (cell, expected)
    for g, w in zip(got, want, strict=True):
        assert g == pytest.approx(w, rel=2e-3, abs=1e-12), (cell, expected)


@pytest.fixture(scope='module')
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[str], object]:
    """The section of the npc scenario (4 s) on 6 actuators, 3 ILC trials, rendered as a page."""
    out = tmp_path_factory.mktemp('compensation')
    base = scenario('npc')
    with checked_figures() as saved, Runner(2) as runner:
        lines = section(base, out, runner, plants=PLANTS, trials=TRIALS, say=lambda _: None)
    text = '\n'.join(lines) + '\n'
    (out / 'report.html').write_text(html_page(text, out), encoding='utf-8')
    return out, lines, saved


def test_the_tables_are_the_runs_cell_by_cell(report):
    out, _, _ = report
    base = scenario('npc')
    page = read_page(out / 'report.html')
    main = page.table('Tracking compensation')
    assert main[0] == ['actuators', 'method', 'NPC', 'stable', 'peak y deviation (mm)', 'vs NPC alone',
                       'peak e_track,y (mm)', 'RMS e_track,y (mm)', 'peak e_ref,y (mm)', 'RMS e_ref,y (mm)',
                       'E_NPC,y (J)']
    cells = plan(base, [f'compensation.method={",".join(COMPENSATORS)}', 'npc.enabled=true,false'],
                 list(actuators(base)), 0, PLANTS).cells
    assert len({c.params.transfer.f_n for c in cells}) == PLANTS  # the same actuators for every method
    criteria = page.table('Benchmark criteria, y')
    rows = iter(main[1:])
    j_rows = iter(criteria[1:])
    for actuators_of in ('nominal', 'perturbed'):
        medians: dict[tuple[str, str], float] = {}
        for method in COMPENSATORS:
            for npc in ('true', 'false'):
                row, j_row = next(rows), next(j_rows)
                assert row[:3] == [actuators_of, method, 'on' if npc == 'true' else 'off'] == j_row[:3]
                params = [with_overrides(base, **{'compensation.method': method, 'npc.enabled': npc})] \
                    if actuators_of == 'nominal' else \
                    [c.params for c in cells if dict(c.overrides)['compensation.method'] == method
                     and dict(c.overrides)['npc.enabled'] == npc]
                runs = []
                for p in params:
                    reference = simulate_loop(with_overrides(p, **{
                        'transfer.mode': 'ideal', 'transfer.delay': '0', 'npc.enabled': 'false',
                        'compensation.method': 'none'}))
                    runs.append((simulate_loop(p), reference))
                stable = [(r, ref) for r, ref in runs if not r.diverged]
                assert row[3] == f'{len(stable)}/{len(runs)}'
                got = [measures(r, ref) for r, ref in stable]
                for column, key in zip((4, *range(6, 11)), SHOWN, strict=True):
                    scale = 1.0 if key == 'npc_energy' else 1e3
                    close(row[column], shown([g[key] for g in got], scale, len(runs) == 1, key == 'deviation'))
                crit = [of_runs(r, ref) for r, ref in stable]
                for i, cell in enumerate(j_row[3:], start=1):
                    close(cell, shown([c[f'J{i}_y'] for c in crit], 1.0, len(runs) == 1))
                if got:
                    medians[(method, npc)] = statistics.median(g['deviation'] for g in got)
                alone, mine = medians.get(('none', 'true')), medians.get((method, npc))
                expected = f'{100 * mine / alone:.1f} %' if alone and mine is not None else '–'
                assert row[5] == expected
    # the full table: every DoF, its y medians the main table's
    with (out / FOLDER / 'table.csv').open(encoding='utf-8') as f:
        table = list(csv.DictReader(f))
    assert len(table) == 16 and {'deviation_x_median', 'peak_ref_phi_max', 'J9_x_min'} <= set(table[0])
    for line, row in zip(table, main[1:], strict=True):
        assert [line['actuators'], line['method'], line['npc']] == row[:3]
        if line['deviation_y_median']:
            assert float(row[4].split()[0]) == pytest.approx(1e3 * float(line['deviation_y_median']), rel=1e-3)


def test_a_method_that_diverges_is_said_to_where_it_does(report):
    out, lines, _ = report
    base = scenario('npc')
    cells = plan(base, ['compensation.method=none', 'npc.enabled=false'], list(actuators(base)), 0, PLANTS).cells
    diverged = [c for c in cells if simulate_loop(c.params).diverged]
    assert 0 < len(diverged) < PLANTS  # the case this test is for
    (said,) = [line for line in lines if line.startswith('- `none` without NPC')]
    assert f'**{len(diverged)} of {PLANTS} diverge**' in said
    f_n = [c.params.transfer.f_n[1] for c in diverged]
    assert f'f_n {min(f_n):.3g}–{max(f_n):.3g} Hz' in said
    delay = [1e3 * base.run.dt * c.params.transfer.delay[1] for c in diverged]
    assert f'delay {min(delay):.3g}–{max(delay):.3g} ms' in said
    main = read_page(out / 'report.html').table('Tracking compensation')
    (row,) = [r for r in main if r[:3] == ['perturbed', 'none', 'off']]
    assert row[3] == f'{PLANTS - len(diverged)}/{PLANTS}'
    for row in main[1:]:  # every method in words: stable everywhere, or how many diverge
        if row[0] != 'perturbed':
            continue
        loop = 'with' if row[2] == 'on' else 'without'
        (words,) = [line for line in lines if line.startswith(f'- `{row[1]}` {loop} NPC')]
        stable, runs = row[3].split('/')
        if stable == runs:
            assert f'stable on all {runs} actuators' in words and 'diverge' not in words
        else:
            assert f'**{int(runs) - int(stable)} of {runs} diverge**' in words


def test_ilc_table_is_its_trials(report):
    out, _, _ = report
    base = scenario('npc')
    table = read_page(out / 'report.html').table('ILC, error per trial')
    assert [r[0] for r in table[1:]] == [str(k) for k in range(1, TRIALS + 1)]
    for npc, first in (('true', 1), ('false', 4)):
        trials = run_trials(with_overrides(base, **{'npc.enabled': npc}), TRIALS, out / f'again_{npc}')
        for row in table[1:]:
            mine = next((t for t in trials if t['trial'] == int(row[0])), None)
            cells = row[first:first + 3]
            if mine is None:
                assert cells == ['–'] * 3
                continue
            mark = ' (diverged)' if mine['diverged'] else ''
            assert cells == [f'{mine[k]:.4g}{mark}' for k in ('peak_dev_y_mm', 'peak_e_track_y_mm',
                                                                'rms_e_track_y_mm')]
        (ended,) = [item for item in read_page(out / 'report.html').items
                    if item.startswith('With NPC:' if npc == 'true' else 'Without NPC:')]
        if trials[-1]['diverged']:
            assert f'trial {trials[-1]["trial"]} diverged' in ended
        else:
            assert f'trial {trials[-1]["trial"]} is ' in ended


def test_the_figures_are_embedded_and_legible(report):
    out, lines, saved = report
    assert '![compensation](figures/compensation.png)' in lines and '![ILC](figures/compensation_ilc.png)' in lines
    assert sorted(saved.paths) == [out / 'figures' / 'compensation.png', out / 'figures' / 'compensation_ilc.png']
    assert all(png_width(path) >= MIN_WIDTH_PX for path in saved.paths)
    assert read_page(out / 'report.html').images == ['compensation', 'ILC']
    assert (out / 'report.html').read_text(encoding='utf-8').count('src="data:image/png;base64,') == 2


def test_without_the_platform_the_section_says_where_its_part_is(report):
    """rths paper's section is the twin's: a line names `rths study` for the platform's, and no platform part runs."""
    out, lines, _ = report
    (said,) = [line for line in lines if line.startswith("The Stewart platform's part")]
    assert "is in `rths study`'s report" in said and f'{PLANTS} perturbed servos each' in said
    assert not any(line.startswith('### Stewart platform') for line in lines)
    assert sorted(p.name for p in (out / FOLDER).iterdir() if p.is_dir() and not p.name.startswith('ilc')) == \
        ['nominal', 'perturbed']
