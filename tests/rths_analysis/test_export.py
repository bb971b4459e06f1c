"""rths export: a run's time series as CSV files and a .mat file, read back equal to the bag's doubles bit for bit."""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pytest
from scipy.io import loadmat

from rths_analysis.bag import read_topics
from rths_analysis.export import export, series_of
from rths_bringup.runs import create_run_dir, simulate
from rths_common.paramfiles import load
from rths_common.planar import pose_from_fields
from rths_common.topics import TOPICS
from tests.support import ROOT, scenario


@pytest.fixture(scope='module')
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('export') / 'npc'
    create_run_dir(out, overwrite=False)
    summary = simulate(scenario('npc', 'run.t_stop=0.2'), out, scenario='npc', storage='mcap', parameter_files=[],
                       overrides=[])
    assert summary.finished
    return out


def bag_signals(run):
    names = [f'/rths/{t.name}' if not t.name.startswith('/') else t.name for t in TOPICS]
    signals, truncated = read_topics(run, [], names)
    assert truncated is None
    return signals


def test_every_topic_is_a_csv_file_whose_doubles_are_the_bag_s(short_run, tmp_path):
    written = export(short_run, tmp_path / 'csv', 'csv')
    signals = bag_signals(short_run)
    series = {s.topic: s for s in series_of(short_run)[0]}
    assert set(series) == set(signals) and len(signals) >= 11
    assert (tmp_path / 'csv' / 'params.yaml') in written
    assert load([tmp_path / 'csv' / 'params.yaml']) == load([short_run / 'params.yaml'])
    for topic, (stamps, values) in signals.items():
        path = tmp_path / 'csv' / f'{series[topic].name}.csv'
        with path.open() as stream:
            rows = list(csv.reader(stream))
        header, body = rows[0], rows[1:]
        assert header[:2] == ['stamp_ns', 't']
        assert [int(r[0]) for r in body] == stamps.tolist()
        table = np.array([[float(v) for v in r[2:]] for r in body])
        assert np.array_equal(table[:, :values.shape[1]], values), topic  # bit for bit
        assert np.array_equal(np.array([float(r[1]) for r in body]), stamps * 1e-9)
        if header[-1] == 'phi':  # the planar angle, from the quaternion about z
            decoded = [pose_from_fields(tuple(row))[2] for row in values.tolist()]  # as a node decodes the pose
            assert np.array_equal(table[:, -1], np.array(decoded))


def test_the_mat_file_reads_back_with_scipy_bit_for_bit_with_the_parameters(short_run, tmp_path):
    (target,) = [p for p in export(short_run, tmp_path / 'mat', 'mat') if p.suffix == '.mat']
    mat = loadmat(target, simplify_cells=True)
    signals = bag_signals(short_run)
    series = {s.topic: s for s in series_of(short_run)[0]}
    for topic, (stamps, values) in signals.items():
        table = mat[series[topic].name]
        assert table['topic'] == topic
        assert np.array_equal(np.atleast_1d(table['stamp_ns']), stamps)
        for i, column in enumerate(series[topic].columns[1:1 + values.shape[1]]):
            assert np.array_equal(np.atleast_1d(table[column]), values[:, i]), (topic, column)
    assert mat['ip_command']['position_y'].dtype == np.float64
    flat = load([short_run / 'params.yaml']).flat()
    assert mat['params']['run']['dt'] == flat['run.dt'] and mat['params']['run']['rig'] == flat['run.rig']
    assert np.array_equal(mat['params']['npc']['g_p'], np.array(flat['npc.g_p'], dtype=float))


def test_the_export_command_writes_both_formats_and_refuses_an_unwritable_folder(short_run, tmp_path):
    rths = [sys.executable, '-m', 'rths_bringup', 'export', str(short_run)]
    done = subprocess.run([*rths, '--format', 'mat', '-o', str(tmp_path / 'm')], cwd=ROOT, capture_output=True,
                          text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in (tmp_path / 'm').iterdir()) == ['.rths-job', 'params.yaml', 'run.mat']
    done = subprocess.run([*rths, '-o', str(tmp_path / 'c')], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          check=False)
    assert done.returncode == 0 and len(list((tmp_path / 'c').glob('*.csv'))) == 11, done.stderr
    refused = subprocess.run([*rths, '-o', '/proc/nope'], cwd=ROOT, capture_output=True, text=True, timeout=120,
                             check=False)
    assert refused.returncode == 2 and '/proc/nope: cannot write there' in refused.stderr
