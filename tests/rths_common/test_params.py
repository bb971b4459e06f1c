"""Parameter files, overlays, overrides and the refusal of wrong values (docs/ARCHITECTURE.md, Configuration)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from rths_common.errors import ParameterError
from rths_common.fields import key_of
from rths_common.paramfiles import load, load_parameter_file, to_yaml, with_overrides
from rths_common.params import SCHEMA
from rths_common.validation import from_flat
from tests.support import CONFIG, scenario


def test_paper_holds_table_5_1(paper):
    assert (paper.excitation.a_x, paper.excitation.a_y, paper.excitation.f_d) == (0.015, 0.005, 0.25)
    assert paper.excitation.a_phi == pytest.approx(math.pi / 16, abs=1e-15)
    assert paper.num.phi_0 == pytest.approx(math.pi / 8, abs=1e-15)
    assert (paper.num.m, paper.num.r, paper.num.x_0, paper.num.y_0) == (9.6187, 0.01, 0.0, 0.0835)
    assert paper.num.k_p == (1e4, 1e4, 100.0)
    assert paper.num.k_d == (75.0, 75.0, 5.0)
    e = paper.exp
    assert (e.m, e.l, e.a, e.l_0) == (0.3813, 0.03, 0.005, 0.071)
    assert (e.k_p_par, e.k_d_par, e.k_p_per, e.k_d_per, e.k_p_rot, e.k_d_rot) == (8650, 10, 1e6, 500, 0.5, 0.01)
    assert (e.x_0, e.y_0, e.phi_0) == (0.0358, 0.01, 0.3581)
    c = paper.contact
    assert (c.k_y, c.v_y_max, c.k_x, c.v_x_max, c.mu_sl, c.mu_st, c.v_lim) == (784800, 0.03, 7848, 0.03, 0.8, 0.9, 0.01)
    assert (paper.run.dt, paper.run.t_stop, paper.run.steps, paper.run.dt_ns) == (1e-4, 4.0, 40000, 100_000)
    assert paper.world.g == 9.81
    assert paper.transfer.f_n == (10.0, 10.0, 10.0) and paper.transfer.zeta == (0.7, 0.7, 0.7)
    assert paper.transfer.delay == (0, 0, 0)
    assert paper.npc.g_p == (800.0,) * 3 and paper.npc.t_lp == (0.05,) * 3
    assert paper.npc.t_d == (0.005, 0.005, 0.05) and paper.npc.epsilon == 1e-9


def test_scenario_overlays():
    assert scenario('reference').transfer.mode == 'ideal' and not scenario('reference').npc.enabled
    assert scenario('no_npc').transfer.mode == 'lag' and not scenario('no_npc').npc.enabled
    assert scenario('npc').transfer.mode == 'lag' and scenario('npc').npc.enabled
    high = scenario('high_damping')
    assert high.num.k_d == (200.0, 200.0, 5.0) and not high.npc.enabled and high.transfer.mode == 'lag'
    high_ref = scenario('high_damping_reference')
    assert high_ref.num.k_d == (200.0, 200.0, 5.0) and high_ref.transfer.mode == 'ideal'


def test_overrides_scalar_sets_every_dof_and_lists_set_each():
    params = scenario('npc', 'npc.g_p=400', 'transfer.delay=[0, 2, 0]', 'npc.normalization=signed')
    assert params.npc.g_p == (400.0, 400.0, 400.0)
    assert params.transfer.delay == (0, 2, 0)
    assert params.npc.normalization == 'signed'
    assert scenario(None, 'num.k_d:=[1.0, 2.0, 3.0]').num.k_d == (1.0, 2.0, 3.0)  # the ROS spelling too


def refusal(*overrides: str) -> str:
    with pytest.raises(ParameterError) as err:
        scenario(None, *overrides)
    return str(err.value)


@pytest.mark.parametrize(('override', 'expected'), [
    ('npc.gp=400', 'npc.gp: unknown parameter (did you mean npc.g_p'),
    ('exp.m=heavy', "exp.m = 'heavy': must be a float"),
    ('exp.m=0', 'exp.m = 0: must be positive'),
    ('num.m=-9.6', 'num.m = -9.6: must be positive'),
    ('exp.l=0.0', 'exp.l = 0.0: must be positive'),
    ('num.r=-0.01', 'num.r = -0.01: must be positive'),
    ('run.dt=0', 'run.dt = 0: must be positive'),
    ('run.dt=-1e-4', 'run.dt = -0.0001: must be positive'),
    ('run.t_stop=4.00005', 'run.t_stop = 4.00005: must be a whole multiple of run.dt = 0.0001'),
    ('run.dt=1.5e-10', 'run.dt = 1.5e-10: must be a whole number of nanoseconds'),
    ('stewart.move_period=0.00015', 'stewart.move_period = 0.00015: must be a whole multiple of run.dt = 0.0001'),
    ('stewart.move_period=5.0', "stewart.move_period = 5.0: must be below 4.29 s (a move's span is a uint32 of ns"),
    ('num.k_p=nan', 'num.k_p = nan: every entry must be finite'),
    ('exp.a=.nan', 'exp.a = nan: must be finite'),
    ('transfer.delay=[0, 1.5, 0]', 'transfer.delay = [0, 1.5, 0]: every entry must be an integer'),
    ('transfer.delay=-1', 'transfer.delay = -1: every entry must not be negative'),
    ('transfer.f_n=[10, 10]', 'transfer.f_n = [10, 10]: must be one value or 3'),
    ('transfer.mode=fast', "transfer.mode = 'fast': must be one of 'lag', 'ideal'"),
    ('npc.enabled=1', 'npc.enabled = 1: must be true or false'),
    ('ros.frame_id=3', 'ros.frame_id = 3: must be a string'),
    ('run.exchange_every=0', 'run.exchange_every = 0: must be positive'),
    ('run.exchange_every=-2', 'run.exchange_every = -2: must be positive'),
    ('run.exchange_every=2.5', 'run.exchange_every = 2.5: must be an integer'),
    ('run.exchange_every=3', 'run.exchange_every = 3: must divide the 40000 steps of t_stop/dt'),
])
def test_wrong_values_are_refused_with_key_value_and_rule(override, expected):
    assert expected in refusal(override)


@pytest.mark.parametrize(('overrides', 'expected'), [
    (('contact.mu_st=0.1', 'contact.mu_sl=0.9'),
     'contact.mu_st = 0.1: must not be below contact.mu_sl = 0.9 (static friction is at least the sliding friction)'),
    (('exp.a=0.02',), 'exp.a = 0.02: must be within ±exp.l/2 = ±0.015 (the interface point is on the beam'),
    (('exp.a=-0.016',), 'exp.a = -0.016: must be within ±exp.l/2 = ±0.015'),
    (('run.state_bound=0.3',), 'num.phi_0 = 0.39269908169872414: must be within ±run.state_bound = ±0.3'),
    (('num.y_0=1.5',), 'num.y_0 = 1.5: must be within ±run.state_bound = ±1.0'),
    (('ros.timeout=20',), 'ros.idle_timeout = 15.0: must exceed ros.timeout = 20.0 (the nodes name a stop before the '
                          'recorder gives up)'),
])
def test_physically_impossible_pairs_are_refused_with_key_value_and_rule(overrides, expected):
    assert expected in refusal(*overrides)


def test_the_edges_of_the_pair_rules_are_accepted():
    scenario(None, 'contact.mu_st=0.8', 'contact.mu_sl=0.8', 'exp.a=-0.015')  # equal friction, a at the heel


@pytest.mark.parametrize(('overrides', 'expected'), [
    (('run.dt=4',), "run.dt = 4.0: above the stable step of forward Euler for the disc's rotation on its PD coupling "
                    'to the excitation, 0.000193 s'),
    (('run.dt=2e-4',), 'from num.m, num.r, num.k_p, num.k_d; docs/MODEL.md §9'),
    (('transfer.mode=ideal', 'npc.enabled=false', 'run.dt=1.25e-4'),
     "run.dt = 0.000125: above the stable step of forward Euler for the disc's rotation on the couplings, the "
     "foot's mass behind them (ideal transfer), 0.000121 s"),
    (('run.exchange_every=200',), "run.exchange_every = 200 (T_x = 0.02 s): above the stable step of forward Euler "
                                  "for NPC's low-pass filters (npc.t_d = [0.005, 0.005, 0.05]), 0.01 s"),
])
def test_a_step_the_model_cannot_take_is_refused_naming_the_part_and_its_limit(overrides, expected):
    assert expected in refusal(*overrides)


def test_every_problem_is_reported_at_once():
    message = refusal('exp.m=0', 'num.r=-1', 'bogus=1')
    assert 'exp.m = 0' in message and 'num.r = -1' in message and 'bogus: unknown parameter' in message


def test_missing_keys_and_bad_files_are_refused(tmp_path: Path):
    partial = tmp_path / 'partial.yaml'
    partial.write_text('/**:\n  ros__parameters:\n    run:\n      dt: 1.0e-4\n')
    with pytest.raises(ParameterError, match=r'run.t_stop: missing'):
        load([partial])
    not_ros = tmp_path / 'plain.yaml'
    not_ros.write_text('run:\n  dt: 1.0e-4\n')
    with pytest.raises(ParameterError, match='expected a ROS 2 parameter file'):
        load([CONFIG / 'paper.yaml', not_ros])
    with pytest.raises(ParameterError, match='cannot read'):
        load([tmp_path / 'absent.yaml'])
    with pytest.raises(ParameterError, match='must read key=value'):
        load([CONFIG / 'paper.yaml'], ['npc.g_p'])


def test_resolved_file_round_trips_exactly(paper, tmp_path: Path):
    tweaked = with_overrides(paper, **{'npc.g_p': '[123.456, 1e-3, 800]', 'exp.a': '0.01234567890123456789'})
    path = tmp_path / 'params.yaml'
    path.write_text(to_yaml(tweaked))
    assert load([path]) == tweaked
    assert from_flat(tweaked.flat()) == tweaked


def test_paper_yaml_sets_exactly_the_schema_and_every_key_is_documented():
    assert list(load_parameter_file(CONFIG / 'paper.yaml')) == list(SCHEMA)
    for spec in SCHEMA.values():
        assert spec.doc and (spec.unit or spec.kind in (bool, str) or spec.key.startswith('contact.mu')), spec.key


def test_flat_is_every_groups_fields_in_schema_order_with_tuples_as_lists():
    """`Parameters.flat` walks a layout found once per process; it is the sets' own fields, as they are."""
    for params in (scenario('npc'), scenario('no_npc', 'run.rig=stewart', 'stewart.servo=cascade'),
                   scenario('npc', 'npc.g_p=[100,200,300]', 'transfer.delay=[0,2,1]')):
        walked = {f'{section.name}.{key_of(f)}': getattr(getattr(params, section.name), f.name)
                  for section in dataclasses.fields(params)
                  for f in dataclasses.fields(getattr(params, section.name))}
        flat = params.flat()
        assert list(flat) == list(walked) == list(SCHEMA)
        assert flat == {k: list(v) if isinstance(v, tuple) else v for k, v in walked.items()}
        assert flat['npc.g_p'] == list(params.npc.g_p)


def test_the_exchange_period_in_samples_seconds_and_stamps():
    run = scenario(None, 'run.exchange_every=10').run
    assert (run.exchanges, run.dt_exchange, run.exchange_ns) == (4001, 10 * 1e-4, 1_000_000)
    one = scenario(None).run
    assert (one.exchanges, one.dt_exchange, one.exchange_ns) == (40001, one.dt, one.dt_ns)  # N = 1 is §9
