"""ILC's run side and its learning law (docs/MODEL.md §14, `ilc`): a fixed correction per trial, learned between."""

from __future__ import annotations

import numpy as np
import pytest

from rths_common.planar import through_pose_codec
from rths_comp.errors import CorrectionFileError
from rths_comp.ilc import learned, model_inverse, save_correction, zero_phase_lowpass
from rths_engine.engine import Simulation, run_declared
from rths_engine.fast import simulate
from tests.support import scenario


def correction_file(tmp_path, exchanges: int):
    t = np.arange(exchanges) * 1e-4
    u = np.stack([1e-4 * np.sin(2 * np.pi * t), 2e-4 * np.sin(4 * np.pi * t), 1e-3 * t], axis=1)
    u[0] = 0.0
    path = tmp_path / 'u.npy'
    save_correction(path, u)
    return path, u


def test_the_correction_is_added_to_q_ip_in_both_engines(tmp_path):
    path, u = correction_file(tmp_path, 2001)
    params = scenario('npc', 'run.t_stop=0.2', 'compensation.method=ilc', f'compensation.ilc.correction={path}',
                      'compensation.ilc.base=none', 'safety.enabled=false')
    sim = Simulation(params)
    rows = sim.run()
    by = {t: np.array([r[i] for r in rows]) for i, t in enumerate(sim.topics)}
    decoded = np.array([through_pose_codec(tuple(q)) for q in by['ip/command']])  # q_IP as the transfer block reads it
    assert np.array_equal(by['ip/compensated'], decoded + u)  # c = q_IP + u(j), exactly
    declared = run_declared(params)
    assert all([r[i] for r in rows] == declared.values[t] for i, t in enumerate(sim.topics))
    fast = simulate(params)
    assert np.array_equal(fast.block('c_x'), by['ip/compensated'])
    assert np.array_equal(fast.block('q_ip_actual_x'), by['ip/actual'])


def test_without_a_file_or_a_base_the_first_trial_runs_uncompensated():
    plain, first = (Simulation(scenario('npc', 'run.t_stop=0.1', *extra)) for extra in
                    ((), ('compensation.method=ilc', "compensation.ilc.correction=''", 'compensation.ilc.base=none')))
    rows, rows_first = plain.run(), first.run()
    assert [r[0] for r in rows] == [r[first.topics.index('ip/command')] for r in rows_first]


def test_a_correction_of_another_run_is_refused_naming_the_file(tmp_path):
    path, _ = correction_file(tmp_path, 1001)
    with pytest.raises(CorrectionFileError, match=r"u\.npy'?: holds float64 of shape \(1001, 3\), where this run "
                                                  r'needs float64 of shape \(2001, 3\)'):
        simulate(scenario('npc', 'run.t_stop=0.2', 'compensation.method=ilc', f'compensation.ilc.correction={path}'))


def test_the_q_filter_has_no_phase_and_the_update_is_bounded():
    t = np.arange(4000) * 1e-4
    slow = np.sin(2 * np.pi * 1.0 * t)
    filtered = np.array(zero_phase_lowpass(list(slow + 0.3 * np.sin(2 * np.pi * 400 * t)), 2 * np.pi * 20 * 1e-4))
    middle = slice(1000, 3000)
    assert np.max(np.abs(filtered[middle] - slow[middle])) < 0.01  # the 400 Hz part gone, the 1 Hz one in phase
    u = [0.0] * 100
    e = [0.0] * 50 + [1.0] * 50
    out = learned(u, e, 0.5, 0.0, 0.0, 1.0, 0.3)
    assert out[0] == 0.0  # the actuator starts at rest at q_IP(0)
    assert out[49] == 0.0 and out[50] == 0.3 and max(out) == 0.3  # L = 1 (a_1 = a_2 = 0): γ·e = 0.5 clamped to 0.3


def test_the_learning_filter_is_the_forward_euler_lags_exact_inverse():
    from rths_comp.compensation import comp_constants
    from rths_transfer.actuator import lag_constants, lag_step

    dt, f_n, zeta = 1e-4, 10.0, 0.7
    k = comp_constants('inverse', f_n, zeta, 0.0, 100.0, 0.0, 1, 0.5, 0.0, 1e-3, 0.5, 2.0, 0.1, 0.01, dt, False)
    t = np.arange(3000) * dt
    wanted = [0.0, 0.0, *(1e-3 * np.sin(2 * np.pi * 3 * t) ** 2)]  # q'(0) = q'(1) = 0: the lag starts at rest
    command = model_inverse(wanted, k[1], k[2])
    q, v, lag, got = 0.0, 0.0, lag_constants(f_n, zeta), []
    for u in command:
        got.append(q)
        q, v = lag_step(q, v, u, lag, dt)
    assert np.max(np.abs(np.array(got[:-2]) - wanted[:-2])) < 1e-15  # L·P = 1: one trial learns it all


def test_ilc_adds_its_correction_to_the_base_compensators_command(tmp_path):
    path, u = correction_file(tmp_path, 2001)
    common = ('npc', 'run.t_stop=0.2', 'safety.enabled=false')
    lead = simulate(scenario(*common, 'compensation.method=lead'))
    ilc = simulate(scenario(*common, 'compensation.method=ilc', f'compensation.ilc.correction={path}'))
    zero = simulate(scenario(*common, 'compensation.method=ilc'))  # base lead by default, u = 0: lead exactly
    assert np.array_equal(zero.signals, lead.signals)
    first = 2  # c(0) and c(1) are the same commands; later the actuator's motion (hence q_IP) differs
    assert np.array_equal(ilc.block('c_x')[:first], lead.block('c_x')[:first] + u[:first])
    assert not np.array_equal(ilc.block('c_x'), lead.block('c_x'))
    params = scenario(*common, 'compensation.method=ilc', f'compensation.ilc.correction={path}')
    sim = Simulation(params)
    rows = sim.run()
    assert np.array_equal(np.array([r[sim.topics.index('ip/compensated')] for r in rows]), ilc.block('c_x'))
    declared = run_declared(params)
    assert all([r[i] for r in rows] == declared.values[t] for i, t in enumerate(sim.topics))


@pytest.mark.parametrize(('f_n', 'zeta', 'delay'), [(8.0, 0.9, 50), (12.0, 0.5, 0), (10.0, 0.7, 3)])
def test_the_lag_is_identified_from_a_trials_command_and_motion(f_n, zeta, delay):
    """The forward-Euler lag of MODEL.md §7 behind a delay of n samples: (14.4) finds it, to rounding."""
    from rths_comp.ilc import identified_lag
    from rths_transfer.actuator import lag_constants, lag_step

    dt = 1e-4
    t = np.arange(20001) * dt
    command = 1e-3 * np.sin(2 * np.pi * 0.5 * t) + 2e-4 * np.sin(2 * np.pi * 7 * t)
    k, q, v, motion = lag_constants(f_n, zeta), 0.0, 0.0, []
    for j in range(len(command)):
        motion.append(q)
        q, v = lag_step(q, v, float(command[max(j - delay, 0)]), k, dt)
    fit = identified_lag(command, np.array(motion), dt)
    assert fit is not None
    assert fit[0] == pytest.approx(f_n, rel=1e-9) and fit[1] == pytest.approx(zeta, rel=1e-9)
    assert fit[2] == pytest.approx(delay * dt, abs=1e-12)
    assert identified_lag(np.zeros(100), np.zeros(100), dt) is None  # a DoF that did not move tells nothing
