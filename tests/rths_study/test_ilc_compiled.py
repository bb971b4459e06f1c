"""ILC's compiled work between trials has the definitions' bits: the sums, the learning step, the poses, trials."""

from __future__ import annotations

import numpy as np
import pytest

from rths_analysis.rundata import planar_pose
from rths_common.paramfiles import with_overrides
from rths_common.planar import pose_to_fields
from rths_comp import ilc
from rths_engine.fast_rig import simulate_loop
from rths_study import ilc_compiled, ilc_trials
from tests.support import scenario

TRIAL = ('npc', 'run.t_stop=1.0', 'compensation.method=ilc', 'compensation.ilc.identify=true')
"""One second of the npc scenario under ILC: 10 001 exchanges of a real trial's q_IP, q'_IP and c."""


def bits(values) -> np.ndarray:
    """The float64s' bit patterns: equal only where every value is the same double (NaN's included)."""
    return np.asarray(values, dtype=np.float64).view(np.int64)


@pytest.fixture(scope='module')
def trial():
    """A trial's rows per exchange: q_IP, q'_IP and the command c as the fast engine gives them."""
    run = simulate_loop(scenario(*TRIAL))
    return run.block('q_ip_x'), run.block('q_ip_actual_x'), run.block('c_x')


def test_the_poses_are_encoded_as_pose_to_fields_does(trial):
    """math's sin and cos compiled are libm's: every field of every pose, and the decoded rows, the same doubles."""
    for poses in (*trial, np.array([[0.0, -0.0, np.pi], [1e300, -1e-300, -7.5], [0.0, 0.0, 1e6]])):
        want = np.array([pose_to_fields((float(x), float(y), float(phi))) for x, y, phi in poses])
        assert np.array_equal(bits(ilc_compiled.pose_fields(poses)), bits(want))
        assert np.array_equal(bits(ilc_trials.as_recorded(poses)), bits(planar_pose(want)))


def test_the_normal_equations_sums_are_numpys_for_every_delay(trial):
    """Each delay's six sums against `ilc.lag_sums` (numpy's pairwise sums) on a trial's c and q'_IP, per DoF."""
    _, q_act, command = (ilc_trials.as_recorded(p) for p in trial)
    t_x = scenario(*TRIAL).run.dt_exchange
    count = ilc.delays_tried(len(q_act), t_x)
    assert count == 501
    for i in range(3):
        c, x = np.ascontiguousarray(command[:, i]), np.ascontiguousarray(q_act[:, i])
        want = [ilc.lag_sums(c, x, n) for n in range(count)]
        assert np.array_equal(bits(ilc_compiled.lag_sums_all(c, x, count)), bits(want)), i
        assert ilc_compiled.identified_lag(command[:, i], q_act[:, i], t_x) == ilc.identified_lag(
            command[:, i], q_act[:, i], t_x)
    assert ilc_compiled.identified_lag(np.zeros(100), np.zeros(100), t_x) is None  # still: nothing to tell


def test_the_sums_are_numpys_at_every_length_of_a_pairwise_tree():
    """Short and long trials, values of every magnitude: the leaves, the eight accumulators and the halves."""
    rng = np.random.default_rng(14)
    for length in (*range(3, 300, 7), 1000, 4099, 8195, 40001):
        x = rng.standard_normal(length) * 10.0 ** rng.uniform(-6, 3, length)
        c = x + rng.standard_normal(length) * 10.0 ** rng.uniform(-6, 0, length)
        count = ilc.delays_tried(length, 1e-4)
        picked = sorted({0, min(1, count - 1), count // 2, count - 1})
        got = ilc_compiled.lag_sums_all(c, x, count)
        assert got.shape == (count, 6)
        assert np.array_equal(bits(got[picked]), bits([ilc.lag_sums(c, x, n) for n in picked])), length


def test_the_learning_step_is_learned_compiled(trial):
    """u_{k+1} of a trial's error against the pure-Python `ilc.learned`, with Q and without, the bound reached."""
    q_ip, q_act, _ = (ilc_trials.as_recorded(p) for p in trial)
    e = q_ip - q_act
    rng = np.random.default_rng(3)
    for i in range(3):
        u, error = rng.standard_normal(len(e)) * float(np.max(np.abs(e[:, i]))), [float(v) for v in e[:, i]]
        for alpha in (0.0628, 1.0):
            free = ilc.learned([float(v) for v in u], error, 0.8, 0.32, 0.013, alpha, np.inf)
            bound = 0.5 * max(abs(v) for v in free)
            want = ilc.learned([float(v) for v in u], error, 0.8, 0.32, 0.013, alpha, bound)
            got = ilc_compiled.learned_column(u, e[:, i], 0.8, 0.32, 0.013, alpha, bound)
            assert np.array_equal(bits(got), bits(want)), (i, alpha)
            assert max(abs(v) for v in got) == bound  # the clamp is exercised


def definitions(monkeypatch: pytest.MonkeyPatch) -> None:
    """run_trials' work between trials as it was: the pure-Python and numpy definitions."""
    def learned_column(u, error, *constants):
        return ilc.learned([float(v) for v in u], [float(v) for v in error], *constants)

    def pose_fields(poses):
        return np.array([pose_to_fields((float(x), float(y), float(phi))) for x, y, phi in poses])

    monkeypatch.setattr(ilc_trials, 'learned_column', learned_column)
    monkeypatch.setattr(ilc_trials, 'pose_fields', pose_fields)
    monkeypatch.setattr(ilc_trials, 'identified_lag', ilc.identified_lag)


@pytest.mark.parametrize('base', ['lead', 'inverse'])
def test_the_trials_corrections_and_rows_are_the_definitions(tmp_path, monkeypatch, base):
    """Three trials learning and identifying: each trial's correction file byte for byte, each row the same."""
    params = with_overrides(scenario(*TRIAL), **{'compensation.ilc.base': base})
    fast = ilc_trials.run_trials(params, 3, tmp_path / 'compiled')
    with monkeypatch.context() as patch:
        definitions(patch)
        slow = ilc_trials.run_trials(params, 3, tmp_path / 'definitions')
    assert [{k: bits(v).tobytes() if isinstance(v, float) else v for k, v in row.items()} for row in fast] == [
        {k: bits(v).tobytes() if isinstance(v, float) else v for k, v in row.items()} for row in slow]
    files = sorted(p.name for p in (tmp_path / 'compiled').iterdir())
    assert files == ['trial_02.npy', 'trial_03.npy']
    for name in files:
        assert (tmp_path / 'compiled' / name).read_bytes() == (tmp_path / 'definitions' / name).read_bytes()
    assert np.any(np.load(tmp_path / 'compiled' / 'trial_03.npy') != 0.0)
