"""J1–J9 and the frequency evaluation index on signals whose answer is known (docs/ANALYSIS.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rths_study.benchmark import correlation_delay, criteria, frequency_evaluation_index

DT = 1e-4
T = np.arange(40001) * DT


def sine(f, delay=0.0, offset=0.0, amplitude=1.0):
    return offset + amplitude * np.sin(2 * math.pi * f * (T - delay))


@pytest.mark.parametrize('delay', [0.0, 0.0022, 0.0223, 0.1537])
def test_j1_finds_a_pure_delay_beyond_the_benchmarks_12_ms(delay):
    assert correlation_delay(sine(0.25, offset=0.08), sine(0.25, delay, offset=0.08), DT) == pytest.approx(delay,
                                                                                                           abs=DT)


def test_fei_gives_the_transfer_function_at_the_signals_frequency():
    """A 2 Hz sine through the actuator's lag (10 Hz, ζ = 0.7): |G|, arg G and −arg G/ω from the FEI."""
    omega, zeta, f = 2 * math.pi * 10, 0.7, 2.0
    s = 2j * math.pi * f
    gain = omega ** 2 / (s ** 2 + 2 * zeta * omega * s + omega ** 2)
    command = sine(f)
    executed = abs(gain) * np.sin(2 * math.pi * f * T + np.angle(gain))
    amplitude, phase, delay, f_eq = frequency_evaluation_index(command, executed, DT)
    assert f_eq == pytest.approx(f, rel=1e-2)
    assert amplitude == pytest.approx(abs(gain), rel=1e-3)
    assert phase == pytest.approx(np.angle(gain), abs=1e-3)
    assert delay == pytest.approx(-np.angle(gain) / (2 * math.pi * f), rel=1e-2)


def test_criteria_conventions():
    motion = np.column_stack([sine(0.125), sine(0.25), sine(0.125)])
    q = motion + np.array([0.004, 0.074, 0.39])  # the interface's offsets
    executed = q + 0.01 * motion  # 1 % of the amplitude, in phase
    disc, beam = q + 0.1, q - 0.2
    j = criteria(q, executed, q, disc, disc, beam, beam * 1.5, DT)
    for dof in ('x', 'y', 'phi'):
        assert j[f'J2_{dof}'] == pytest.approx(1.0, rel=1e-3)  # % of the command's std, offsets removed
        assert j[f'J4_{dof}'] == pytest.approx(1.0, rel=1e-3)  # the reference is the command here
        assert j[f'J6_{dof}'] == 0 and j[f'J8_{dof}'] == 0
        assert j[f'J1_{dof}'] == 0
    assert j['J3_y'] == pytest.approx(1.0, rel=1e-3)  # peak error over the peak excursion: 0.01 / 1
    assert j['J7_y'] == pytest.approx(100 * np.std(beam[:, 1] * 0.5) / np.std(beam[:, 1] * 1.5), rel=1e-9)


def test_least_squares_delay_is_rths_analyzes():
    from rths_analysis.analysis import delay
    from rths_study.benchmark import delays

    omega = 2 * math.pi * 10
    command = 0.074 + 0.0075 * np.cos(2 * math.pi * 0.25 * T)
    executed, q, v = [], command[0], 0.0  # the actuator's lag by forward Euler
    for u in command:
        executed.append(q)
        q, v = q + DT * v, v + DT * (omega ** 2 * (u - q) - 1.4 * omega * v)
    executed = np.array(executed)
    assert delays(command, executed, DT)[1] == pytest.approx(delay(command, executed, DT), abs=1e-9)
    assert 0.021 < delays(command, executed, DT)[1] < 0.024


def test_criteria_from_bags_equal_the_fast_engines(tmp_path):
    """The same J1–J9 and FEI from the scalar engine's bags (rths sim) as from the fast engine's rows."""
    from rths_analysis.rundata import load_run
    from rths_bringup.runs import simulate as record
    from rths_engine.fast import simulate
    from rths_study.benchmark import of_bags, of_runs
    from rths_study.sweep import reference_of
    from tests.support import scenario

    params = scenario('npc', 'run.t_stop=0.4', 'safety.enabled=false')
    reference = reference_of(params)
    for name, p in (('npc', params), ('reference', reference)):
        (tmp_path / name).mkdir()
        record(p, tmp_path / name, scenario=name, storage='mcap', parameter_files=[], overrides=[])
    from_bags = of_bags(load_run(tmp_path / 'npc'), load_run(tmp_path / 'reference'))
    from_fast = of_runs(simulate(params), simulate(reference))
    assert from_bags.keys() == from_fast.keys()
    for key, value in from_fast.items():
        assert from_bags[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
    assert 20 < from_bags['J1_y'] < 25 and from_bags['J2_y'] > 0


def test_running_sums_are_numpys_cumulative_sums_bit_for_bit():
    """The four sums of the delays in one compiled pass: numpy's cumulative sums' very bits (the criteria stay)."""
    from rths_study.benchmark import _running_sums

    rng = np.random.default_rng(7)
    c, e = (1e-3 * np.cumsum(rng.standard_normal(40001)) for _ in range(2))
    lags, n = np.arange(2001), len(c)
    expected = (np.cumsum(e[::-1])[::-1][lags], np.cumsum((e * e)[::-1])[::-1][lags], np.cumsum(c)[n - lags - 1],
                np.cumsum(c * c)[n - lags - 1])
    for got, want in zip(_running_sums(c, e, 2000), expected, strict=True):
        assert got.tobytes() == want.tobytes()


def test_kept_reference_scales_give_the_criteria_computed_afresh():
    """A sweep keeps a reference's own half of J4–J9 for all its cells: the same bits, a run shorter or longer."""
    from rths_study.benchmark import ReferenceScales

    rng = np.random.default_rng(3)
    reference = [np.cumsum(rng.standard_normal((20001, 3)), axis=0) for _ in range(3)]
    scales = ReferenceScales(*reference)
    for samples in (20001, 12000, 25000):  # a diverged run stops early; a reference may be the shorter
        run = [np.cumsum(rng.standard_normal((samples, 3)), axis=0) for _ in range(4)]
        kept = criteria(run[0], run[1], reference[0], run[2], reference[1], run[3], reference[2], DT, scales)
        afresh = criteria(run[0], run[1], reference[0], run[2], reference[1], run[3], reference[2], DT)
        assert np.array(list(kept.values())).tobytes() == np.array(list(afresh.values())).tobytes()
        n = min(samples, 20001)
        m, ref = run[1][:n, 1], reference[0][:n, 1]
        assert kept['J4_y'] == 100.0 * float(np.std(m - ref)) / float(np.std(ref))  # the formula, unchanged
        assert kept['J5_y'] == 100.0 * float(np.max(np.abs(m - ref))) / float(np.max(np.abs(ref - ref[0])))
