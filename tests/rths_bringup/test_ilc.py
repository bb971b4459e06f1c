"""``rths ilc`` (docs/MODEL.md §14, docs/COMPENSATION.md): trial folders in order, the correction learned between."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from rths_common.paramfiles import load
from rths_study.ilc_trials import run_trials
from tests.support import ROOT, scenario


def rths(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, '-m', 'rths_bringup', *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=600, check=False)


def test_ilc_runs_its_trials_as_run_folders_and_learns_from_each(tmp_path):
    out = tmp_path / 'ilc'
    done = rths('ilc', '-s', 'high_damping', '--trials', '4', '-o', str(out), '--set', 'run.t_stop=0.5')
    assert done.returncode == 0, done.stderr[-2000:]
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ['corrections', 'reference', 'trial_01',
                                                                     'trial_02', 'trial_03', 'trial_04']
    assert json.loads((out / '.rths-job').read_text())['state'] == 'complete'
    trials = ('trial_01', 'trial_02', 'trial_03', 'trial_04')
    for trial in trials:
        assert json.loads((out / trial / 'summary.json').read_text())['status'] == 'finished'
        assert (out / trial / 'bag').is_dir()
    params = [load([out / trial / 'params.yaml']).compensation for trial in trials]
    assert [p.method for p in params] == ['ilc'] * 4
    assert params[0].ilc_correction == ''  # the first trial has no correction
    assert params[0].model_f_n == (10.0, 10.0, 10.0) and params[0].lead_time == (0.0223, 0.0223, 0.0223)
    for later in params[1:]:  # the lag identified from the trial before: the twin's 10 Hz, 0.7, no delay
        assert later.model_f_n == pytest.approx((10.0,) * 3, rel=1e-6)
        assert later.model_zeta == pytest.approx((0.7,) * 3, rel=1e-6) and later.model_delay == (0.0, 0.0, 0.0)
        assert later.lead_time == pytest.approx((2 * 0.7 / (2 * np.pi * 10),) * 3, rel=1e-6)
    assert 'the actuator identified per DoF' in done.stdout + done.stderr
    assert params[2].ilc_correction == str((out / 'corrections' / 'trial_03.npy').resolve())
    correction = np.load(params[2].ilc_correction)
    assert correction.shape == (5001, 3) and correction[0].tolist() == [0.0, 0.0, 0.0] and np.any(correction != 0)
    with (out / 'ilc.csv').open(encoding='utf-8') as f:
        rows = list(csv.DictReader(f))
    assert [int(float(r['trial'])) for r in rows] == [1, 2, 3, 4]
    peaks = [float(r['peak_e_track_y_mm']) for r in rows]
    rms = [float(r['rms_e_track_y_mm']) for r in rows]
    # high_damping repeats itself: it learns, each trial less, by about 1 − γ = 0.7 per trial on a repeated error
    assert peaks[3] < peaks[2] < peaks[1] < peaks[0] and rms[3] < rms[2] < rms[1] < rms[0]
    assert peaks[3] < 0.5 * peaks[0] and rms[3] < 0.5 * rms[0]
    assert list(rows[0])[:2] == ['trial', 'peak_dev_y_mm']  # fidelity leads the table
    assert (out / 'ilc.png').stat().st_size > 0 and '% of the first' in (out / 'ilc.md').read_text()
    # the report's ILC (rths_study.ilc_trials, the fast engine, no bags) computes the same trials
    fast = run_trials(scenario('high_damping', 'run.t_stop=0.5', 'compensation.method=ilc'), 4, tmp_path / 'fast')
    for row, mine in zip(rows, fast, strict=True):
        assert not mine['diverged']
        for key, value in row.items():
            # the same arithmetic on the same numbers (the fast trials read φ as the bag holds it)
            assert float(value) == pytest.approx(mine[key], rel=1e-12), (row['trial'], key)
    again = rths('ilc', '-s', 'high_damping', '--trials', '1', '-o', str(out), '--set', 'run.t_stop=0.5')
    assert again.returncode == 2 and 'overwrite' in again.stderr + again.stdout


def test_on_an_actuator_with_a_delay_the_reference_has_none_and_the_next_trial_knows_it(tmp_path):
    out = tmp_path / 'ilc'
    done = rths('ilc', '-s', 'npc', '--trials', '2', '-o', str(out), '--set', 'run.t_stop=0.3', '--set',
                'transfer.delay=20')
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads((out / 'reference' / 'summary.json').read_text())['status'] == 'finished'
    assert load([out / 'reference' / 'params.yaml']).transfer.delay == (0, 0, 0)  # the ideal loop: no delay
    second = load([out / 'trial_02' / 'params.yaml']).compensation
    assert second.model_delay == pytest.approx((20e-4,) * 3, abs=1e-12)  # 20 samples, identified from trial_01
    assert second.model_f_n == pytest.approx((10.0,) * 3, rel=1e-6)


def test_trial_folders_sort_in_trial_order_however_many():
    from rths_bringup.cli_ilc import trial_names

    for trials in (3, 10, 120):
        names = trial_names(trials)
        assert len(names) == trials and sorted(names) == names and len(set(map(len, names))) == 1
