"""--grid and --perturb: parsed, expanded into cells, and refused before anything runs (issue 15.6)."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from rths_bringup.cli_study import sweep
from rths_study.errors import SweepSpecError
from rths_study.spec import parse_grid, plan
from tests.support import CONFIG, scenario


def refusal(*args, runs=1):
    with pytest.raises(SweepSpecError) as err:
        plan(scenario('npc', 'run.t_stop=0.2'), *args, runs=runs)
    return str(err.value)


def test_grid_values_ranges_and_spacings():
    base = scenario('npc')
    assert parse_grid('npc.g_p=100,200,400', base)[0].values == ('100', '200', '400')
    assert parse_grid('transfer.zeta.y=0.5:0.8:0.1', base)[0].values == ('0.5', '0.6', '0.7', '0.8')
    assert parse_grid('npc.g_p=log(100,1600,5)', base)[0].values == ('100', '200', '400', '800', '1600')
    assert parse_grid('transfer.f_n=lin(5,10,3)', base)[0].values == ('5', '7.5', '10')
    assert parse_grid('transfer.delay=[0,1,0],[0,2,0]', base)[0].values == ('[0,1,0]', '[0,2,0]')


def test_several_grids_make_a_product_and_a_dof_key_changes_one_dof():
    p = plan(scenario('npc', 'run.t_stop=0.2'), ['npc.g_p.y=100,200', 'run.exchange_every=1,2,4'], [])
    assert len(p.cells) == 6
    last = p.cells[-1].params
    assert last.npc.g_p == (800.0, 200.0, 800.0) and last.run.exchange_every == 4
    assert p.cells[-1].resolved() == {'npc.g_p': [800.0, 200.0, 800.0], 'run.exchange_every': 4}
    assert len({c.ident for c in p.cells}) == 6


def test_a_plans_cells_are_the_base_with_their_overrides():
    """The plan parses each grid value once and reads the base's flat parameters once: the same parameters."""
    from rths_common.paramfiles import with_overrides

    base = scenario('npc', 'run.t_stop=0.2')
    p = plan(base, ['npc.g_p=100,200', 'transfer.delay=[0,1,0],[0,2,0]', 'compensation.method=none,lead'],
             ['transfer.f_n=normal(10,1)'], seed=2, runs=3)
    assert len(p.cells) == 24
    for cell in p.cells:
        assert cell.params == with_overrides(base, **dict(cell.overrides))
    assert p.cells[0].params.transfer.delay == (0, 1, 0) and p.cells[-1].params.transfer.delay == (0, 2, 0)


def test_monte_carlo_draws_are_seeded():
    args = ([], ['transfer.f_n=normal(10,1)', 'contact.k_y=uniform(5e5,1e6)'])
    a, b = plan(scenario('npc'), *args, seed=3, runs=20), plan(scenario('npc'), *args, seed=3, runs=20)
    c = plan(scenario('npc'), *args, seed=4, runs=20)
    draws = [cell.params.transfer.f_n[0] for cell in a.cells]
    assert draws == [cell.params.transfer.f_n[0] for cell in b.cells]
    assert draws != [cell.params.transfer.f_n[0] for cell in c.cells]
    assert len(set(draws)) == 20 and all(5e5 <= cell.params.contact.k_y <= 1e6 for cell in a.cells)
    assert all(cell.params.transfer.f_n[0] == cell.params.transfer.f_n[2] for cell in a.cells)


def test_an_integer_parameter_draws_whole_numbers_inclusive():
    draws = plan(scenario('npc'), [], ['transfer.delay=integers(0,2)'], seed=1, runs=40).cells
    values = [cell.params.transfer.delay for cell in draws]
    assert {v[0] for v in values} == {0, 1, 2} and all(v[0] == v[1] == v[2] for v in values)
    assert [dict(cell.overrides)['transfer.delay'] for cell in draws[:3]] == [str(v[0]) for v in values[:3]]
    again = plan(scenario('npc'), [], ['transfer.delay=integers(0,2)'], seed=1, runs=40).cells
    assert [cell.params.transfer.delay for cell in again] == values


def test_unknown_key_is_refused_with_the_schemas_suggestion():
    message = refusal(['npc.gp=100,200'], [])
    assert 'npc.gp: unknown parameter' in message and 'npc.g_p' in message
    assert 'transfer.fn' in refusal([], ['transfer.fn=normal(10,1)'])
    assert 'run.dt is not per DoF' in refusal(['run.dt.x=1e-4'], [])


def test_value_outside_its_rule_is_refused_naming_it():
    message = refusal(['npc.g_p=100,-5'], [])
    assert 'npc.g_p' in message and 'must not be negative' in message
    assert 'run.exchange_every' in refusal(['run.exchange_every=1,3'], [])  # 3 does not divide 2000 steps
    assert 'transfer.mode' in refusal(['transfer.mode=lag,fast'], [])
    # a draw outside the rule is refused too, naming the run it belongs to
    assert 'transfer.zeta' in refusal([], ['transfer.zeta=normal(0,1)'], runs=20)


@pytest.mark.parametrize(('entry', 'says'), [
    ('transfer.f_n=normal(10)', 'expected 2 numbers'),
    ('transfer.f_n=normal(10,-1)', 'standard deviation'),
    ('transfer.f_n=uniform(3,2)', 'low < high'),
    ('transfer.f_n=gauss(10,1)', 'expected normal(mean,sd), uniform(low,high) or integers(low,high)'),
    ('transfer.delay=uniform(0,50)', 'a int parameter cannot be perturbed by uniform (integers(low,high) draws'),
    ('transfer.delay=integers(0,2.5)', 'integers(low,high) needs whole numbers, low <= high'),
    ('transfer.delay=integers(5,1)', 'integers(low,high) needs whole numbers, low <= high'),
    ('transfer.f_n=normal(a,b)', 'not numbers'),
    ('transfer.mode=normal(1,2)', 'cannot be perturbed'),
])
def test_malformed_distribution_is_refused(entry, says):
    assert says in refusal([], [entry])


def test_every_problem_at_once():
    message = refusal(['npc.gp=1', 'npc.g_p=lin(1,2)'], ['x=normal(1,2)'])
    assert 'npc.gp' in message and 'lin(1,2)' in message and 'x: unknown' in message


def test_command_refuses_before_anything_runs(tmp_path):
    out = tmp_path / 'sweep'
    result = CliRunner().invoke(sweep, ['--config-dir', str(CONFIG), '--grid', 'npc.g_p=100,abc', '-o', str(out)])
    assert result.exit_code == 2 and 'npc.g_p' in result.output
    assert not out.exists()


def test_command_refuses_an_unknown_map_measure_before_anything_runs(tmp_path):
    out = tmp_path / 'sweep'
    result = CliRunner().invoke(sweep, ['--config-dir', str(CONFIG), '--grid', 'npc.g_p=100,200', '--measure',
                                        'deviation_z', '-o', str(out)])
    assert result.exit_code == 2 and '--measure deviation_z' in result.output and not out.exists()


def test_derived_values_join_each_cells_overrides_and_a_refused_one_names_its_run():
    """The platform's cascade: its gains follow from each cell's drawn servo f_n and ζ (rths_study.compensation)."""
    from rths_stewart.legs import cascade_design
    from rths_study.compensation import PARTS, actuators, cascade_designed
    from rths_study.spec import derived

    base = scenario('npc', 'run.rig=stewart', 'stewart.servo=cascade')
    servos = [a for a in actuators(base, PARTS[2]) if not a.startswith('stewart.delay')]
    p = plan(base, ['stewart.tau_drive=0.0005,0.005'], servos, seed=3, runs=2)
    d = derived(p, cascade_designed)
    assert len(d.cells) == 4 and d.describe() == p.describe()
    for cell, was in zip(d.cells, p.cells, strict=True):
        s = cell.params.stewart
        assert cell.overrides[:len(was.overrides)] == was.overrides and cell.ident != was.ident
        assert (s.k_pos, s.k_vel, s.k_i_vel, s.k_i_force) == cascade_design(s.f_n, s.zeta, s.m_leg, s.c_leg,
                                                                             s.tau_drive, s.k_force)
        assert 8 <= s.f_n <= 12 and s.k_pos != base.stewart.k_pos
    with pytest.raises(SweepSpecError, match=r'stewart\.k_pos.*in the run stewart\.tau_drive=0\.0005'):
        derived(p, lambda params: {'stewart.k_pos': '-1'})
