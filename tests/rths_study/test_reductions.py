"""The sweep's compiled reductions give numpy's bits: each sum, norm and peak, and every measure of a run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rths_analysis.analysis import backward_rate
from rths_common.params import DOFS
from rths_engine.fast_rig import simulate_loop as simulate
from rths_study import reductions
from rths_study.benchmark import of_runs, reference_scales
from rths_study.measures import run_measures
from rths_study.sweep import reference_of
from tests.support import scenario

LENGTHS = (*range(1, 300), 1000, 4095, 8191, 8192, 8193, 20000, 40001, 43200, 100_003)
"""Below eight, the eight accumulators' block (up to 128), and the halves of longer arrays."""


def signals(n, rng):
    """Values of every magnitude: a sum's order shows in its last bits."""
    return rng.standard_normal(n) * 10.0 ** rng.uniform(-6, 6, n)


def same(got, want):
    return np.float64(got).tobytes() == np.float64(want).tobytes()


def test_sums_norms_and_peaks_are_numpys_bit_for_bit():
    """Each reduction against numpy's operations, the terms' arrays written out, at every length of a pairwise sum."""
    rng = np.random.default_rng(11)
    for n in LENGTHS:
        a, b, f = signals(n, rng), signals(n, rng), signals(n, rng)
        m = n // 2 + 1  # a prefix, as a run and a longer reference's
        tree, prefix, work = reductions.plan(n), reductions.plan(m), np.empty(n)
        assert same(reductions.total(a), np.sum(a)), n
        assert same(reductions.std(a, m, prefix, work), np.std(a[:m])), n
        assert same(reductions.std_of_difference(a, b, m, prefix, work), np.std(a[:m] - b[:m])), n
        assert same(reductions.rms(a, b, m, prefix, work), np.sqrt(np.mean(np.square(a[:m] - b[:m])))), n
        assert same(reductions.rms_from(a, a[0], n, tree, work), np.sqrt(np.mean(np.square(a - a[0])))), n
        assert same(reductions.peak(a, b, m), np.max(np.abs(a[:m] - b[:m]))), n
        assert same(reductions.excursion(a, m), np.max(np.abs(a[:m] - a[0]))), n
        for angle in (False, True):
            want = np.sum(f * backward_rate(a, 1e-4, angle=angle)) * 1e-4
            assert same(reductions.energy(a, f, 1e-4, angle, n, tree, work), want), (n, angle)
    empty = np.empty(0)
    assert reductions.total(empty) == 0.0 and math.isnan(reductions.peak(empty, empty, 0))
    assert math.isnan(reductions.rms(empty, empty, 0, reductions.plan(0), np.empty(1)))
    assert math.isnan(reductions.excursion(empty, 0))
    with_nan = signals(500, rng)
    with_nan[321] = math.nan
    assert math.isnan(reductions.peak(with_nan, np.zeros(500), 500))  # numpy's maximum propagates a NaN


def test_wrapped_angle_difference_is_numpys_remainder():
    rng = np.random.default_rng(5)
    d = np.concatenate([rng.uniform(-10, 10, 10_000), [0.0, -0.0, math.pi, -math.pi, 2 * math.pi, -3 * math.pi,
                                                       1e-300, -1e-300]])
    want = np.remainder(d + np.pi, 2 * np.pi) - np.pi
    assert all(same(reductions._wrapped(v), w) for v, w in zip(d, want, strict=True))


def numpy_measures(run, reference):
    """run_measures' numbers as numpy computed them before they were compiled (the formula, unchanged)."""
    t_x, n = run.dt * run.exchange_every, min(len(run.rows), len(reference.rows))
    disc, disc_ref = run.block('x_num')[:n].T, reference.block('x_num')[:n].T
    q_ip, q_act = run.block('q_ip_x').T, run.block('q_ip_actual_x').T
    q_ref, f_d = reference.block('q_ip_x')[:n].T, run.block('f_d_x').T
    out = {}
    for i, dof in enumerate(DOFS):
        e_track, e_ref = q_ip[i] - q_act[i], q_ref[i] - q_act[i, :n]
        out[f'deviation_{dof}'] = float(np.max(np.abs(disc[i] - disc_ref[i])))
        out[f'rms_track_{dof}'] = float(np.sqrt(np.mean(np.square(e_track))))
        out[f'nrms_track_{dof}'] = out[f'rms_track_{dof}'] / float(np.sqrt(np.mean(np.square(q_ip[i] - q_ip[i][0]))))
        out[f'rms_ref_{dof}'] = float(np.sqrt(np.mean(np.square(e_ref))))
        out[f'nrms_ref_{dof}'] = out[f'rms_ref_{dof}'] / float(np.sqrt(np.mean(np.square(q_ref[i] - q_ref[i][0]))))
        out[f'peak_track_{dof}'] = float(np.max(np.abs(e_track)))
        out[f'peak_ref_{dof}'] = float(np.max(np.abs(e_ref)))
        out[f'npc_energy_{dof}'] = float(np.sum(f_d[i] * backward_rate(q_ip[i], t_x, angle=dof == 'phi')) * t_x)
    if reference.diverged:
        out.update({k: math.nan for k in out if k.startswith(('deviation_', 'nrms_ref_', 'peak_ref_', 'rms_ref_'))})
    return out


@pytest.mark.parametrize('overrides', [
    ('run.t_stop=0.3',),
    ('run.t_stop=0.3', 'run.exchange_every=5'),  # diverges within 50 ms: shorter than its reference
    ('run.t_stop=0.3', 'compensation.method=lead'),
])
def test_a_runs_measures_and_criteria_are_numpys_bit_for_bit(overrides):
    params = scenario('npc', *overrides)
    run, reference = simulate(params), simulate(reference_of(params))
    scales = reference_scales(reference)
    got = run_measures(run, reference, scales)
    for key, want in numpy_measures(run, reference).items():
        assert same(got[key], want), key
    n = min(len(run.rows), len(reference.rows))
    c, m, disc, beam = (np.ascontiguousarray(run.block(name)[:n].T) for name in ('q_ip_x', 'q_ip_actual_x', 'x_num',
                                                                                   'x_exp'))
    ref, disc_ref, beam_ref = (np.ascontiguousarray(reference.block(name)[:n].T) for name in ('q_ip_x', 'x_num',
                                                                                              'x_exp'))
    j = of_runs(run, reference, scales)
    for i, dof in enumerate(DOFS):  # J2-J9 as numpy gave them
        c_std, c_peak = float(np.std(c[i])), float(np.max(np.abs(c[i] - c[i][0])))
        pairs = {'J2': (np.std(m[i] - c[i]), c_std), 'J3': (np.max(np.abs(m[i] - c[i])), c_peak),
                 'J4': (np.std(m[i] - ref[i]), np.std(ref[i])),
                 'J5': (np.max(np.abs(m[i] - ref[i])), np.max(np.abs(ref[i] - ref[i][0]))),
                 'J6': (np.std(disc[i] - disc_ref[i]), np.std(disc_ref[i])),
                 'J7': (np.std(beam[i] - beam_ref[i]), np.std(beam_ref[i])),
                 'J8': (np.max(np.abs(disc[i] - disc_ref[i])), np.max(np.abs(disc_ref[i] - disc_ref[i][0]))),
                 'J9': (np.max(np.abs(beam[i] - beam_ref[i])), np.max(np.abs(beam_ref[i] - beam_ref[i][0])))}
        for name, (error, scale) in pairs.items():
            want = 100.0 * float(error) / float(scale)
            assert (math.isnan(j[f'{name}_{dof}']) and reference.diverged) or same(j[f'{name}_{dof}'], want), name
