"""rths sweep on local processes and on a Dask cluster: the table, its verdicts, resuming, losing a worker."""

from __future__ import annotations

import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rths_common.paramfiles import with_overrides
from rths_engine.engine import Simulation
from rths_study.measures import CRITERIA
from rths_study.spec import plan
from rths_study.sweep import JOURNAL, reference_of, run_sweep
from tests.support import CONFIG, scenario
from tests.support.figures import MIN_WIDTH_PX, checked_figures, png_width

GRID = ['npc.g_p.y=0,800', 'run.exchange_every=1,5']
"""At T_x = 0.5 ms NPC's default gain diverges within 50 ms while no gain on y does not (docs/MODEL.md §12)."""


def small_plan():
    return plan(scenario('npc', 'run.t_stop=0.3'), GRID, [])


def measures(outcome):
    return [{k: v for k, v in row.items() if k not in ('overrides', 'parameters')} for row in outcome.rows]


def test_local_sweep_table_verdicts_and_figures(tmp_path):
    p = small_plan()
    outcome = run_sweep(p, tmp_path, jobs=2, batch=1)
    assert outcome.complete and len(outcome.rows) == 4
    for cell, row in zip(p.cells, outcome.rows, strict=True):
        unsupervised = {'safety.enabled': 'false'}  # the fast engine is the model's loop alone
        # the scalar engine decides the verdict independently
        sim = Simulation(with_overrides(cell.params, **unsupervised))
        sim_rows = sim.run()
        assert row['verdict'] == ('diverged' if sim.divergence else 'stable')
        if sim.divergence:
            assert row['diverged_at_s'] == pytest.approx(sim.divergence.sample * 1e-4)
        ref = Simulation(with_overrides(reference_of(cell.params), **unsupervised))
        ref_rows = ref.run()
        if not sim.divergence and not ref.divergence:
            disc = np.array([r[4] for r in sim_rows])
            disc_ref = np.array([r[4] for r in ref_rows])
            assert row['deviation_y'] == pytest.approx(np.max(np.abs(disc[:, 1] - disc_ref[:, 1])), abs=1e-12)
    verdicts = {tuple(r['overrides'].values()): r['verdict'] for r in outcome.rows}
    assert verdicts[('800', '5')] == 'diverged' and verdicts[('800', '1')] == 'stable'
    stable = next(r for r in outcome.rows if r['verdict'] == 'stable')
    assert 15 < stable['delay_ms_x'] < 30  # the lag's ~22 ms
    assert stable['nrms_track_x'] > 0 and stable['npc_energy_x'] >= 0
    with (tmp_path / 'results.csv').open() as stream:
        table = list(csv.DictReader(stream))
    assert [t['verdict'] for t in table] == [r['verdict'] for r in outcome.rows]
    assert table[0]['npc.g_p.y'] == '0' and table[3]['run.exchange_every'] == '5'
    saved = json.loads((tmp_path / 'results.json').read_text())
    assert saved['runs'][1]['parameters'] == {'npc.g_p': [800.0, 0.0, 800.0], 'run.exchange_every': 5}
    assert saved['complete'] and saved['sweep']['grid']['npc.g_p.y'] == ['0', '800']


def test_rerun_skips_what_is_done_and_completes_the_rest(tmp_path):
    p = small_plan()
    whole = run_sweep(p, tmp_path / 'a', jobs=1)
    folder = tmp_path / 'b'
    run_sweep(p, folder, jobs=1)
    lines = (folder / JOURNAL).read_text().splitlines()
    (folder / JOURNAL).write_text('\n'.join(lines[:2]) + '\n' + lines[2][:40])  # killed while writing line 3
    seen = []
    resumed = run_sweep(p, folder, jobs=1, progress=lambda done, total: seen.append(done))
    assert seen[0] == 2 and seen[-1] == 4  # two were kept, two computed
    assert measures(resumed) == measures(whole)
    again = []
    run_sweep(p, folder, jobs=1, progress=lambda done, total: again.append(done))
    assert again == [4]  # nothing left to do


def test_another_sweep_in_the_same_folder_is_refused(tmp_path):
    from rths_study.errors import SweepStoreError

    run_sweep(small_plan(), tmp_path, jobs=1)
    other = plan(scenario('npc', 'run.t_stop=0.3'), ['npc.g_p.y=0,400'], [])
    with pytest.raises(SweepStoreError):
        run_sweep(other, tmp_path, jobs=1)


def test_a_sweep_without_criteria_has_the_same_measures_bit_for_bit_and_none_of_the_criteria(tmp_path):
    from rths_study.errors import SweepStoreError

    p = small_plan()
    whole = run_sweep(p, tmp_path / 'with', jobs=2)
    bare = run_sweep(p, tmp_path / 'without', jobs=2, criteria=False)
    assert bare.complete and len(bare.rows) == len(whole.rows) == 4
    for full, row in zip(measures(whole), measures(bare), strict=True):
        assert set(full) - set(row) == set(CRITERIA)  # every criterion left out, nothing else
        assert json.dumps(row) == json.dumps({k: v for k, v in full.items() if k not in CRITERIA})  # the same bits
    header = next(csv.reader((tmp_path / 'without' / 'results.csv').open()))
    assert 'nrms_ref_y' in header and not set(header) & set(CRITERIA)
    assert 'J4_y' in next(csv.reader((tmp_path / 'with' / 'results.csv').open()))
    assert json.loads((tmp_path / 'without' / 'results.json').read_text())['criteria'] is False
    assert 'criteria' not in json.loads((tmp_path / 'with' / 'results.json').read_text())  # as before
    with pytest.raises(SweepStoreError, match='holds this sweep without the J-criteria'):
        run_sweep(p, tmp_path / 'without', jobs=1)  # not resumed into a table of rows with and without


def test_sweep_command_without_criteria_says_so_and_refuses_a_criterion_as_the_map(tmp_path):
    from click.testing import CliRunner

    from rths_bringup.cli_study import sweep

    out = tmp_path / 'sweep'
    args = ['--config-dir', str(CONFIG), '-s', 'npc', '--set', 'run.t_stop=0.05', '--grid', 'npc.g_p.y=0,800',
            '--grid', 'run.exchange_every=1,5', '--perturb', 'transfer.f_n=normal(10,1)', '--runs', '2', '-j', '2',
            '--no-criteria', '-o', str(out)]
    refused = CliRunner().invoke(sweep, [*args, '--measure', 'J4_y'])
    assert refused.exit_code == 2 and '--measure J4_y: a J-criterion, not computed with --no-criteria' in \
        refused.output
    assert not out.exists()  # refused before anything is made
    with checked_figures() as saved:
        result = CliRunner().invoke(sweep, args)
    assert result.exit_code == 0, result.output
    assert saved.paths == [out / 'stability_map.png', out / 'distributions.png']
    assert '(without the J-criteria)' in result.output and 'J-criteria not computed (--no-criteria)' in result.output
    table = list(csv.DictReader((out / 'results.csv').open()))
    assert len(table) == 8 and 'deviation_y' in table[0] and not set(table[0]) & set(CRITERIA)


def sweep_command(*args: str) -> list[str]:
    return [sys.executable, '-c', 'from rths_bringup.cli_study import sweep; sweep()', '--config-dir', str(CONFIG),
            *args]


def test_ctrl_c_keeps_what_is_done_and_a_rerun_completes_it(tmp_path):
    out = tmp_path / 'sweep'
    args = ['-s', 'npc', '--set', 'run.t_stop=0.5', '--grid', 'npc.g_p.x=lin(100,1600,12)', '-j', '1', '--batch', '1',
            '-o', str(out)]
    process = subprocess.Popen(sweep_command(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len((out / JOURNAL).read_text().splitlines() if (out / JOURNAL).exists()
                                                  else []) < 2:
            time.sleep(0.05)
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 130, err
    assert not (out / 'results.csv').exists()  # part of a sweep never goes by a whole one's name
    kept = list(csv.DictReader((out / 'results.partial.csv').open()))
    assert 2 <= len(kept) < 12
    assert json.loads((out / '.rths-job').read_text())['state'] == 'partial'
    done = subprocess.run(sweep_command(*args), capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    table = list(csv.DictReader((out / 'results.csv').open()))
    assert len(table) == 12 and table[:len(kept)] == kept
    assert not (out / 'results.partial.csv').exists() and not (out / 'results.partial.json').exists()
    assert (out / 'stability_map.png').exists() is False  # one grid axis: no map


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


@pytest.fixture
def cluster(tmp_path):
    """A Dask scheduler and two single-threaded workers, separate processes on 127.0.0.1."""
    port = free_port()
    dask = str(Path(sys.executable).parent / 'dask')
    env = {**os.environ, 'DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES': '0'}
    logs = [(tmp_path / f'{name}.log').open('w') for name in ('scheduler', 'worker0', 'worker1')]
    address = f'tcp://127.0.0.1:{port}'
    scheduler = subprocess.Popen([dask, 'scheduler', '--host', '127.0.0.1', '--port', str(port),
                                  '--dashboard-address', ':0'], stdout=logs[0], stderr=subprocess.STDOUT, env=env)
    workers = [subprocess.Popen([dask, 'worker', address, '--nworkers', '1', '--nthreads', '1', '--no-nanny',
                                 '--dashboard-address', ':0', '--name', f'w{i}'], stdout=logs[1 + i],
                                stderr=subprocess.STDOUT, env=env) for i in range(2)]
    try:
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        yield address, workers
    finally:
        for process in [*workers, scheduler]:
            if process.poll() is None:
                process.terminate()
        for process in [*workers, scheduler]:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        for log in logs:
            log.close()


def test_dask_cluster_gives_the_local_table_and_a_lost_worker_loses_only_its_cells(tmp_path, cluster):
    address, workers = cluster
    p = plan(scenario('npc', 'run.t_stop=0.3'), ['npc.g_p.y=0,400,800,1600', 'run.exchange_every=1,2,5'], [])
    local = run_sweep(p, tmp_path / 'local', jobs=2, batch=1)
    on_cluster = run_sweep(p, tmp_path / 'dask', cluster=address, batch=1)
    assert on_cluster.complete and measures(on_cluster) == measures(local)
    # a second sweep: one worker is killed once the first runs are in
    q = plan(scenario('npc', 'run.t_stop=0.5'), ['npc.g_p.x=lin(100,1600,16)'], [])
    folder = tmp_path / 'lossy'
    killed = []

    def kill_one(done, total):
        if done >= 2 and not killed:
            workers[0].kill()
            killed.append(done)

    first = run_sweep(q, folder, cluster=address, batch=1, progress=kill_one)
    assert killed and workers[0].wait(timeout=10) is not None
    assert len(first.rows) + first.missing == 16 and first.missing == first.lost  # only its cells are lost
    second = run_sweep(q, folder, cluster=address, batch=1)
    assert second.complete
    expected = run_sweep(q, tmp_path / 'lossless', jobs=2)
    assert measures(second) == measures(expected)


def test_a_run_whose_reference_diverged_has_no_reference_measures(tmp_path):
    """At T_x = 1 ms even the ideal loop diverges (docs/MODEL.md §12), while NPC without its φ gain holds the run."""
    p = plan(scenario('npc', 'run.t_stop=0.3', 'run.exchange_every=10'), ['npc.g_p.phi=0'], [])
    row = run_sweep(p, tmp_path, jobs=1).rows[0]
    assert row['verdict'] == 'stable' and row['reference_diverged'] is True
    assert all(np.isnan(row[k]) for k in ('deviation_y', 'nrms_ref_x', 'J4_y', 'J9_phi'))
    assert np.isfinite(row['nrms_track_y']) and np.isfinite(row['J2_y'])


def test_sweep_command_writes_the_map_and_the_distributions_without_a_bar_off_a_terminal(tmp_path):
    from click.testing import CliRunner

    from rths_bringup.cli_study import sweep

    out = tmp_path / 'sweep'
    args = ['--config-dir', str(CONFIG), '-s', 'npc', '--set', 'run.t_stop=0.2', '--grid', 'npc.g_p.y=0,800',
            '--grid', 'run.exchange_every=1,5', '--perturb', 'transfer.f_n=normal(10,1)', '--runs', '2', '-j', '2',
            '-o', str(out)]
    with checked_figures() as saved:  # every text inside its figure
        result = CliRunner().invoke(sweep, args)
    assert result.exit_code == 0, result.output
    assert saved.paths == [out / 'stability_map.png', out / 'distributions.png']
    assert all(png_width(path) >= MIN_WIDTH_PX for path in saved.paths)
    assert '8/8 runs done' in result.output and '━' not in result.output
    table = list(csv.DictReader((out / 'results.csv').open()))
    draws = {t['transfer.f_n'] for t in table}  # the same two plants in every cell
    assert len(table) == 8 and draws == {table[0]['transfer.f_n'], table[1]['transfer.f_n']} and len(draws) == 2


def test_a_maps_verdicts_agree_cell_for_cell_with_the_scalar_engine(tmp_path):
    """Exchange period × G_p of φ (the study's map): which cells diverge, and when, as the scalar engine says."""
    p = plan(scenario('npc', 'run.t_stop=0.3'), ['npc.g_p.phi=0,400,3200', 'run.exchange_every=1,4,10'], [])
    outcome = run_sweep(p, tmp_path, jobs=2)
    verdicts = []
    for cell, row in zip(p.cells, outcome.rows, strict=True):
        sim = Simulation(with_overrides(cell.params, **{'safety.enabled': 'false'}))
        sim.run()
        expected = sim.divergence.sample * 1e-4 if sim.divergence else None
        assert row['diverged_at_s'] == (pytest.approx(expected) if expected else None), cell.overrides
        verdicts.append(row['verdict'])
    assert 'stable' in verdicts and 'diverged' in verdicts


def test_a_journal_of_other_code_is_not_resumed(tmp_path, monkeypatch):
    from rths_study import sweep as module
    from rths_study.errors import SweepStoreError

    p = plan(scenario('npc', 'run.t_stop=0.2'), ['npc.g_p.y=0,800'], [])
    run_sweep(p, tmp_path, jobs=1)
    monkeypatch.setattr(module, 'code_version', lambda: 'another version')
    with pytest.raises(SweepStoreError, match='another version of the engine'):
        run_sweep(p, tmp_path, jobs=1)
    seen = []
    run_sweep(p, tmp_path, jobs=1, overwrite=True, progress=lambda done, total: seen.append(done))
    assert seen == [0, 1, 2]  # computed again from scratch


def test_each_run_is_compared_with_a_reference_of_its_own_plant():
    """A sweep's reference differs from its run only where the plant does not (rths_analysis.plant)."""
    from rths_analysis.plant import plant_differences

    grids = ['transfer.f_n=6,10', 'npc.g_p=0,800', 'run.exchange_every=1,5', 'transfer.delay=0,100']
    for cell in plan(scenario('npc', 'run.t_stop=0.3'), grids, ['exp.k_p_per=normal(1e6,1e5)'], runs=2).cells:
        reference = reference_of(cell.params)
        assert plant_differences(cell.params, reference) == [], cell.overrides
        assert (reference.transfer.mode, reference.npc.enabled) == ('ideal', False)


@pytest.mark.usefixtures('rig_kernel_compiled')
@pytest.mark.parametrize('rig', ['cartesian', 'stewart'])
def test_cells_that_share_a_reference_key_have_the_same_reference_run(rig):
    """A reference is computed once for the cells whose reference runs are equal, and only for those."""
    from rths_engine.fast_rig import simulate_loop
    from rths_study.sweep import reference_key

    base = scenario('npc', 'run.t_stop=0.2', *(['run.rig=stewart', 'safety.enabled=false'] if rig == 'stewart' else []))
    shared = plan(base, ['npc.g_p=0,800', 'transfer.f_n=8,12', 'transfer.zeta=0.5',
                         'compensation.method=none,lead,ats', 'npc.t_lp=0.01,0.05', 'transfer.delay=0,20',
                         'stewart.f_n=8,12', 'stewart.delay=0,20'], []).cells
    assert len({reference_key(c.params) for c in shared}) == 1
    assert {reference_of(c.params).run.rig for c in shared} == {'none'}  # a platform run's: the disc, ideal actuator
    first = simulate_loop(reference_of(shared[0].params)).rows
    for cell in (shared[-1], shared[len(shared) // 2]):
        assert np.array_equal(simulate_loop(reference_of(cell.params)).rows, first), cell.overrides
    other = plan(base, ['exp.k_p_per=1e6,2e6', 'num.k_d.x=50,200', 'run.exchange_every=1,5'], []).cells
    assert len({reference_key(c.params) for c in other}) == len(other)
    for cell in (*shared, *other):  # read off the run's parameters, the key is its reference run's own
        assert reference_key(reference_of(cell.params)) == reference_key(cell.params), cell.overrides


@pytest.mark.usefixtures('rig_kernel_compiled')
def test_a_platform_sweep_runs_the_platform_and_its_supervisor(tmp_path):
    """--set run.rig=stewart: each cell is the rig's loop (the scalar engine's rows); a supervised hold is 'stopped'."""
    from rths_engine.engine import ROW_TOPICS
    from rths_engine.fast_rig import simulate_loop as simulate

    base = scenario('no_npc', 'run.rig=stewart', 'stewart.servo=lag', 'run.t_stop=0.3')
    for params in (base, with_overrides(base, **{'stewart.servo': 'cascade', 'npc.enabled': 'true'})):
        sim = Simulation(params)
        rows = sim.run()
        at = [sim.topics.index(name) for name in ROW_TOPICS]
        expected = np.array([[v for i in at for v in row[i]] for row in rows])
        run = simulate(params)
        assert run.stopped is None and run.divergence is None
        assert np.array_equal(run.rows, expected)
        assert not np.array_equal(run.block('q_ip_actual_x'), simulate(with_overrides(
            params, **{'run.rig': 'none'})).block('q_ip_actual_x'))  # the platform's, not the Cartesian twin's
    held = plan(with_overrides(base, **{'run.t_stop': '4', 'safety.enabled': 'true'}), ['stewart.servo=lag'], [])
    row = run_sweep(held, tmp_path, jobs=1).rows[0]
    assert row['verdict'] == 'stopped' and 'leg_speed' in row['reason'] and 2.8 < row['samples'] * 1e-4 < 2.9
