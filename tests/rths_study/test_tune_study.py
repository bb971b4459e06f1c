"""rths tune npc and rths study on short runs: the tuning's choice, the overlay, the report's parts."""

from __future__ import annotations

import json
import math

from click.testing import CliRunner

from rths_bringup.cli_study import study
from rths_common.paramfiles import load
from rths_study.sweep import Runner
from rths_study.tune import tune
from tests.support import CONFIG, scenario
from tests.support.figures import MIN_WIDTH_PX, checked_figures, png_width

PLANTS = ['transfer.f_n=normal(10,0.5)', 'exp.k_p_per=normal(1e6,5e4)']


def test_tuning_makes_every_plant_stable_where_the_default_gains_do_not(tmp_path):
    """At T_x = 0.5 ms NPC's default G_p = 800 diverges (docs/MODEL.md §12); the descent must find stable gains."""
    base = scenario('npc', 'run.t_stop=0.3', 'run.exchange_every=5')
    with Runner(2) as runner:
        result = tune(base, runner, tmp_path, PLANTS, runs=3, gains=(0.0, 100.0, 800.0), lags=(0.05, 0.1))
    assert result.default.stable < result.default.runs
    assert result.tuned.feasible and result.tuned.stable == 3
    for step in result.steps:  # each kept candidate is the feasible one with the smallest cost
        best = min(step.scores.values(), key=lambda s: s.cost)
        assert step.scores[step.kept].cost == best.cost
    assert [s.key for s in result.steps] == ['npc.g_p.y', 'npc.t_lp.y', 'npc.g_p.x', 'npc.t_lp.x', 'npc.g_p.phi',
                                             'npc.t_lp.phi']
    overlay = tmp_path / 'tuned.yaml'
    overlay.write_text(result.overlay())
    tuned = load([CONFIG / 'paper.yaml', CONFIG / 'scenarios' / 'npc.yaml', overlay])
    assert tuned.npc.g_p == result.g_p and tuned.npc.t_lp == result.t_lp


def test_tuning_without_the_criteria_chooses_and_scores_as_with_them(tmp_path):
    """The tuning's sweeps skip the J-criteria: its score reads none, so the same gains and the same scores."""
    base = scenario('npc', 'run.t_stop=0.1', 'run.exchange_every=5')
    with Runner(2) as runner:
        results = [tune(base, runner, tmp_path / str(criteria), PLANTS, runs=2, gains=(0.0, 800.0), lags=(0.05,),
                        criteria=criteria) for criteria in (False, True)]
    assert json.dumps(results[0].to_dict()) == json.dumps(results[1].to_dict())  # every score, bit for bit
    assert results[0].g_p != results[0].default_g_p  # a choice was made (800 diverges at T_x = 0.5 ms)
    with_j, without_j = ((tmp_path / str(c) / 'default' / 'results.csv').read_text() for c in (True, False))
    assert 'J4_y' in with_j and 'nrms_ref_y' in without_j and 'J4_y' not in without_j


def test_study_report_has_the_maps_the_critical_lines_the_tuning_and_the_monte_carlo(tmp_path):
    out = tmp_path / 'study'
    args = ['--config-dir', str(CONFIG), '--quick', '--set', 'run.t_stop=0.2', '-j', '2', '-o', str(out)]
    with checked_figures() as saved:  # every text inside its figure
        result = CliRunner().invoke(study, args)
    assert result.exit_code == 0, result.output
    report = (out / 'report.md').read_text()
    for section in ('## Exchange period × G_p, per DoF', '## Actuator f_n × ζ', '## Delay × G_p',
                    '## Cross-check with the scalar engine',
                    '## Critical exchange period and delay', '## Per-DoF NPC tuning', '## Monte Carlo of perturbed',
                    '## Tracking compensation'):
        assert section in report
    figures = ('exchange_gp_x', 'exchange_gp_y', 'exchange_gp_phi', 'fn_zeta_npc_true', 'fn_zeta_npc_false',
               'delay_gp', 'montecarlo_default', 'montecarlo_tuned', 'compensation', 'compensation_platform_lag',
               'compensation_platform_cascade', 'compensation_ilc', 'compensation_platform_lag_ilc',
               'compensation_platform_cascade_ilc')
    for figure in figures:
        assert f'figures/{figure}.png' in report and (out / 'figures' / f'{figure}.png').stat().st_size > 1000
    assert '> **A quick look** (`rths study --quick`): grids of two values per parameter and 3 plants' in report
    said = [line for line in report.splitlines() if line.startswith(('Of its ', 'None of its '))]
    assert len(said) == 6  # under each map: which of its runs diverged, and when
    assert 'Of its 4 runs 1 diverged (npc.g_p.phi=800, run.exchange_every=5 at t = 0.0422 s).' in report
    assert 'exchange_gp_phi: 1 diverged (npc.g_p.phi=800, run.exchange_every=5 at t = 0.0422 s)' in result.output
    assert "3 plants drawn with seed 0 (fewer than the benchmark's practice of at least 20" in report
    assert sorted(saved.paths) == sorted(out / 'figures' / f'{figure}.png' for figure in figures)
    assert all(png_width(path) >= MIN_WIDTH_PX for path in saved.paths)
    checked = [line for line in report.splitlines() if line.startswith('| exchange_gp_')]
    assert len(checked) >= 4 and all(line.endswith('| yes |') for line in checked)  # the scalar engine agrees
    assert any('diverged at' in line for line in checked) and any('| stable |' in line for line in checked)
    (deviation,) = [line for line in report.splitlines() if line.startswith('| deviation_y')]
    assert deviation.startswith('| deviation_y (mm) | 0.')  # in mm as its figures: tenths of a millimetre
    rows = [line for line in report.splitlines() if line.startswith(('| without NPC', '| NPC, '))]
    assert len(rows) == 3
    # N = 5 with the default gains diverges within 0.2 s, and the report says so
    assert rows[1].split('|')[2].strip().startswith('5')
    tuning = json.loads((out / 'tune.json').read_text())
    assert 'g_p' in (out / 'npc_tuned.yaml').read_text()
    assert all(math.isfinite(v) for v in tuning['g_p'])
    assert 'data:image/png;base64' in (out / 'report.html').read_text()
    compensated = [line for line in report.splitlines() if line.startswith(('| nominal |', '| perturbed |'))]
    assert len(compensated) == 32  # four methods, with NPC and without, nominal and perturbed; and their J1–J9
    assert all(' 1/1 |' in line for line in compensated[:8])  # 0.2 s: every run stable
    assert all(' 3/3 |' in line for line in compensated[8:16])  # the quick look's 3 actuators
    assert '### ILC, error per trial' in report and (out / 'compensation' / 'table.csv').is_file()
    for servo in ('lag', 'cascade'):  # the platform: the same tables, each servo a part of its own
        part = [line for line in report.splitlines() if line.startswith(f'| platform, {servo} servo, ')]
        assert len(part) == 32 and all(' 1/1 |' in line for line in part[:8])
        assert all('/3 |' in line for line in part[8:16])  # the quick look's 3 servos drawn
        assert f'### Stewart platform, {servo} servo' in report
        assert f'#### Benchmark criteria, y (platform, {servo} servo)' in report
        ilc = report.split(f'#### ILC, error per trial (platform, {servo} servo)')[1].split('\n\n')[2].splitlines()
        assert [line.split('|')[1].strip() for line in ilc[2:]] == ['1', '2', '3']  # the quick look's 3 trials
        assert all(float(line.split('|')[2]) > 0 for line in ilc[2:])  # the rig's own peak y deviation per trial
    assert "the legs' cascade, its gains designed for each drawn f_n and ζ" in report
    assert 'stewart.f_n=uniform(8,12); stewart.zeta=uniform(0.49,0.91); stewart.delay=integers(0,50)' in report
    assert "The Stewart platform's part" not in report  # that line is rths paper's, which has no platform part
    journals = {p: p.stat().st_size for p in out.rglob('results.jsonl')}
    assert len(journals) >= 15
    again = CliRunner().invoke(study, args)  # a rerun resumes: no journal gets a line more
    assert again.exit_code == 0 and 'report' in again.output
    assert {p: p.stat().st_size for p in out.rglob('results.jsonl')} == journals


def test_tune_npc_command_writes_the_overlay_and_refuses_bad_candidates(tmp_path):
    from rths_bringup.cli_study import tune as tune_group

    base = ['npc', '--config-dir', str(CONFIG), '--set', 'run.t_stop=0.2', '-o', str(tmp_path / 'tune'), '-j', '2']
    bad = CliRunner().invoke(tune_group, [*base, '--gains', '0,fast'])
    assert bad.exit_code == 2 and '--gains 0,fast' in bad.output and not (tmp_path / 'tune').exists()
    result = CliRunner().invoke(tune_group, [*base, '--runs', '2', '--gains', '0,800', '--lags', '0.05'])
    assert result.exit_code == 0, result.output
    assert 'default' in result.output and 'tuned' in result.output and '2/2 plants stable' in result.output
    overlay = load([CONFIG / 'paper.yaml', tmp_path / 'tune' / 'npc_tuned.yaml'])
    assert overlay.npc.g_p == tuple(json.loads((tmp_path / 'tune' / 'tune.json').read_text())['g_p'])


def test_a_step_says_kept_only_for_the_value_it_had():
    from rths_study.tune import Score, step_text

    scores = {'800': Score(2, 2, {'x': 0.1, 'y': 0.2, 'phi': 0.3}, 1e-4), '0': Score(2, 2, {'x': 0.1, 'y': 0.1,
                                                                                            'phi': 0.1}, 1e-4)}
    assert step_text('npc.g_p.phi', '800', '0', scores).startswith('npc.g_p.phi: chose 0 (was 800): mean NRMS')
    assert step_text('npc.g_p.phi', '800', '800', scores).startswith('npc.g_p.phi: kept 800: mean NRMS')
