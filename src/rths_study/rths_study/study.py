"""`rths study`: stability maps, critical exchange period and delay, NPC tuning, Monte Carlo, as a report.

The report is in the style of `rths paper` (report.md and report.html), from many fast-engine runs.

Every map is a sweep in its own folder of the study's folder, so a rerun resumes where it stopped.
"""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from rths_analysis.report import html_page  # the report style of rths paper
from rths_common.paramfiles import with_overrides
from rths_common.params import DOFS, Parameters
from rths_study import compensation
from rths_study.errors import SweepIncompleteError, SweepStoreError
from rths_study.figures import distributions, label, shown_unit, stability_map
from rths_study.measures import Row, ended_early
from rths_study.spec import plan
from rths_study.sweep import Outcome, Runner
from rths_study.tune import GAINS, LAGS, PLANTS, Tuning, tune

Say = Callable[[str], None]


@dataclass(frozen=True)
class Layout:
    """The grids of a study: full-size for the report, or small for a quick look (and the tests)."""

    exchange: tuple[int, ...]
    gains: tuple[float, ...]
    f_n: tuple[float, ...]
    zeta: tuple[float, ...]
    delay: tuple[int, ...]
    delay_gains: tuple[float, ...]
    critical_exchange: tuple[int, ...]
    critical_delay: tuple[int, ...]
    plants: int
    tune_gains: tuple[float, ...]
    tune_lags: tuple[float, ...]
    cross_checks: int
    """Cells on each exchange-period map's stability boundary that the scalar engine computes again."""
    quick: bool = False
    """A quick look's grids (--quick), not the report's: the report says so."""
    ilc_trials: int = compensation.TRIALS
    """ILC's trials in the tracking compensation section."""


FULL = Layout(exchange=(1, 2, 4, 5, 8, 10), gains=(0, 100, 200, 400, 800, 1600, 3200),
              f_n=(4, 6, 8, 10, 14, 20), zeta=(0.3, 0.5, 0.7, 0.9, 1.2), delay=(0, 50, 100, 200, 400, 700, 1000),
              delay_gains=(0, 200, 800, 3200), critical_exchange=(1, 2, 4, 5, 8, 10, 16, 20, 25, 40),
              critical_delay=(0, 25, 50, 100, 150, 200, 300, 500, 700, 1000), plants=20,
              tune_gains=GAINS, tune_lags=LAGS, cross_checks=4)
"""The report's grids: exchange periods to 1 ms (and 4 ms on the critical line), delays to 100 ms."""
QUICK = Layout(exchange=(1, 5), gains=(0, 800), f_n=(5, 10), zeta=(0.5, 0.9), delay=(0, 100), delay_gains=(0, 800),
               critical_exchange=(1, 2, 5), critical_delay=(0, 100), plants=3, tune_gains=(0, 800),
               tune_lags=(0.05,), cross_checks=2, quick=True, ilc_trials=3)


def _values(values: tuple[float, ...]) -> str:
    return ','.join(repr(int(v)) if float(v).is_integer() else repr(float(v)) for v in values)


class Study:
    """One study: its folder, its runner and the figures and tables the report collects."""

    def __init__(self, base: Parameters, out: Path, runner: Runner, layout: Layout, seed: int, say: Say) -> None:
        self.base, self.out, self.runner, self.layout, self.seed, self.say = base, out, runner, layout, seed, say
        self.figures = out / 'figures'
        self.figures.mkdir(parents=True, exist_ok=True)
        self.maps: dict[str, tuple[Outcome, str, str]] = {}

    def sweep(self, name: str, grids: list[str], base: Parameters | None = None, perturbs: list[str] | None = None,
              runs: int = 1) -> Outcome:
        """One sweep of the study (resumed if its folder holds it, replaced if it holds another)."""
        p = plan(base or self.base, grids, perturbs or [], self.seed, runs)
        self.say(f'{name}: {len(p.cells)} runs')
        try:
            outcome = self.runner.sweep(p, self.out / name)
        except SweepStoreError:
            outcome = self.runner.sweep(p, self.out / name, overwrite=True)
        if not outcome.complete:
            raise SweepIncompleteError(f'{name}: {outcome.missing} runs did not finish; run the study again to end it',
                                       outcome.interrupted)
        early = ended_early(outcome.rows)
        if early:
            self.say(f'  {name}: {early}')
        return outcome

    def map(self, name: str, x: str, y: str, grids: list[str], title: str, base: Parameters | None = None) -> str:
        """A stability map's sweep and figure; its markdown image line and which of its runs diverged when."""
        outcome = self.sweep(name, grids, base)
        self.maps[name] = (outcome, x, y)
        stability_map(outcome.rows, x, y, self.figures / f'{name}.png', title=title)
        early, count = ended_early(outcome.rows), len(outcome.rows)
        said = f'Of its {count} runs {early}.' if early else f'None of its {count} runs diverged.'
        return f'![{title}](figures/{name}.png)\n\n{said}'


def boundary(rows: list[Row], x: str, y: str) -> list[Row]:
    """Pairs of grid neighbours of different verdicts (a stable cell, then its diverged neighbour), in order."""
    def axis(key: str) -> list[str]:
        return sorted({r['overrides'][key] for r in rows}, key=float)

    xs, ys = axis(x), axis(y)
    at = {(xs.index(r['overrides'][x]), ys.index(r['overrides'][y])): r for r in rows}
    chosen: list[Row] = []
    for (i, j), row in sorted(at.items(), key=lambda item: item[1]['index']):
        for neighbour in (at.get((i + 1, j)), at.get((i, j + 1))):
            if neighbour is not None and neighbour['verdict'] != row['verdict']:
                chosen += [r for r in (row, neighbour) if all(r['index'] != c['index'] for c in chosen)]
    return chosen


def _scalar_verdict(params: Parameters) -> tuple[str, float | None]:
    from rths_engine.engine import Simulation  # noqa: PLC0415 - the reference engine, only for the cross-check

    # the model's loop alone, as the fast engine
    sim = Simulation(with_overrides(params, **{'safety.enabled': 'false'}))
    sim.run()
    return ('diverged', sim.divergence.sample * params.run.dt) if sim.divergence else ('stable', None)


def _verdict_text(verdict: str, at: float | None) -> str:
    return f'{verdict} at {at:.4f} s' if at is not None else verdict


def _cross_check_section(s: Study) -> list[str]:
    lines = ['## Cross-check with the scalar engine', '',
             f'Up to {s.layout.cross_checks} cells on the stability boundary of each exchange-period map, computed '
             'again by the scalar engine (rths_engine.engine, the reference implementation; its safety '
             'supervisor off, as in the fast engine): verdict and time of divergence.', '',
             '| map | cell | fast engine | scalar engine | agree |', '|---|---|---|---|---|']
    agree = total = 0
    for name, (outcome, x, y) in s.maps.items():
        if not name.startswith('exchange_gp_'):
            continue
        for row in boundary(outcome.rows, x, y)[:s.layout.cross_checks]:
            fast = (row['verdict'], row['diverged_at_s'])
            scalar = _scalar_verdict(outcome.plan.cells[row['index']].params)
            same = fast[0] == scalar[0] and (fast[1] is None or (scalar[1] is not None and
                                             abs(fast[1] - scalar[1]) < 1e-9))
            agree, total = agree + same, total + 1
            cell = ', '.join(f'{k}={v}' for k, v in row['overrides'].items())
            lines.append(f'| {name} | {cell} | {_verdict_text(*fast)} | {_verdict_text(*scalar)} | '
                         f'{"yes" if same else "**no**"} |')
    s.say(f'cross-check: {agree} of {total} boundary cells agree with the scalar engine')
    return [*lines, '', f'{agree} of {total} cells agree.', '']


def critical(rows: list[Row], key: str, condition: dict[str, str]) -> str:
    """The smallest value of ``key`` that diverged among the rows matching ``condition`` ('none' if none did)."""
    chosen = [r for r in rows if all(r['overrides'].get(k) == v for k, v in condition.items())]
    diverged = sorted(float(r['overrides'][key]) for r in chosen if r['verdict'] == 'diverged')
    stable = sorted(float(r['overrides'][key]) for r in chosen if r['verdict'] == 'stable')
    if not diverged:
        return f'none up to {max(stable):g}' if stable else 'none'
    below = [v for v in stable if v < diverged[0]]
    return f'{diverged[0]:g} (stable up to {max(below):g})' if below else f'{diverged[0]:g}'


def spread(rows: list[Row], key: str) -> str:
    """Median and range of a measure over the stable runs, in the unit the figures draw it in (mm, mrad)."""
    _, scale = shown_unit(key)
    values = [scale * r[key] for r in rows
              if r['verdict'] == 'stable' and isinstance(r[key], float) and math.isfinite(r[key])]
    if not values:
        return '–'
    return f'{statistics.median(values):.4g} ({min(values):.3g}–{max(values):.3g})'


def _practice(plants: int) -> str:
    if plants >= 20:
        return 'the benchmark\'s practice: at least 20'
    return 'fewer than the benchmark\'s practice of at least 20: a look, not a judgement of robustness'


def _mc_table(default: list[Row], tuned: list[Row]) -> list[str]:
    lines = ['| measure | default gains | tuned gains |', '|---|---|---|',
             f'| stable plants | {sum(r["verdict"] == "stable" for r in default)}/{len(default)} | '
             f'{sum(r["verdict"] == "stable" for r in tuned)}/{len(tuned)} |']
    for key in ('deviation_y', *(f'nrms_ref_{d}' for d in DOFS), *(f'nrms_track_{d}' for d in DOFS), 'J4_y', 'J5_y',
                'J1_x', 'fei_delay_ms_x'):
        lines.append(f'| {label(key)} | {spread(default, key)} | {spread(tuned, key)} |')
    return lines


def run_study(base: Parameters, out: Path, runner: Runner, layout: Layout = FULL, seed: int = 0,
              say: Say = print) -> tuple[Path, Path]:
    """Every map, the critical lines, the tuning and the Monte Carlo; report.md and report.html in ``out``."""
    base = with_overrides(base, **{'npc.enabled': 'true', 'transfer.mode': 'lag'})
    s = Study(base, out, runner, layout, seed, say)
    lay, lines = layout, ['# Stability maps, NPC tuning and robustness', '',
                          f'All runs of the fast engine (rths_engine.fast, docs/ANALYSIS.md), {base.run.t_stop:g} s '
                          f'each at ΔT = {base.run.dt:g} s, from the npc scenario; every cell is compared with its '
                          'own reference run (ideal transfer, no delay, no NPC, the same exchange period). Black '
                          'cells with a red cross diverged; the colour is the disc\'s peak vertical deviation from '
                          'its reference (mm). Lengths are in mm and angles in mrad, in the figures and the tables '
                          'alike; the sweeps\' own tables (results.csv, JSON) keep SI units.', '']
    if layout.quick:
        lines += ['> **A quick look** (`rths study --quick`): grids of two values per parameter and '
                  f'{layout.plants} plants, not the report\'s maps; `rths study` without `--quick` draws those.', '']
    lines += ['## Exchange period × G_p, per DoF', '',
              'The loop exchanges every N samples (docs/MODEL.md §12); one DoF\'s gain varies, the others stay at '
              'their default.', '']
    for dof in DOFS:
        lines += [s.map(f'exchange_gp_{dof}', f'npc.g_p.{dof}', 'run.exchange_every',
                        [f'npc.g_p.{dof}={_values(lay.gains)}', f'run.exchange_every={_values(lay.exchange)}'],
                        f'exchange period (samples) × G_p of {dof}'), '']
    lines += ['## Actuator f_n × ζ', '']
    for enabled, loop_label in (('true', 'with NPC'), ('false', 'without NPC')):
        lines += [s.map(f'fn_zeta_npc_{enabled}', 'transfer.f_n', 'transfer.zeta',
                        [f'transfer.f_n={_values(lay.f_n)}', f'transfer.zeta={_values(lay.zeta)}'],
                        f'actuator f_n (Hz) × ζ, {loop_label}', with_overrides(base, **{'npc.enabled': enabled})), '']
    lines += ['## Delay × G_p', '', 'A pure delay of n samples before the lag on every DoF (1000 samples = 100 ms); '
              'G_p the same on every DoF.', '',
              s.map('delay_gp', 'npc.g_p', 'transfer.delay',
                    [f'npc.g_p={_values(lay.delay_gains)}', f'transfer.delay={_values(lay.delay)}'],
                    'delay (samples) × G_p'), '']
    lines += _cross_check_section(s)
    say('tuning NPC per DoF')
    tuning = tune(base, runner, out / 'tune', runs=lay.plants, seed=seed, gains=lay.tune_gains,
                  lags=lay.tune_lags, say=say)
    (out / 'npc_tuned.yaml').write_text(tuning.overlay(), encoding='utf-8')
    (out / 'tune.json').write_text(json.dumps(tuning.to_dict(), indent=1, allow_nan=True) + '\n', encoding='utf-8')
    tuned = with_overrides(base, **{'npc.g_p': json.dumps(list(tuning.g_p)), 'npc.t_lp': json.dumps(list(tuning.t_lp))})
    lines += _critical_section(s, tuned)
    lines += _tuning_section(s, tuning, tuned)
    lines += compensation.section(base, out, runner, lay.plants, lay.ilc_trials, seed, say, platform=True)
    md = out / 'report.md'
    text = '\n'.join(lines) + '\n'
    md.write_text(text, encoding='utf-8')
    html = out / 'report.html'
    html.write_text(html_page(text, out), encoding='utf-8')
    return md, html


def _critical_section(s: Study, tuned: Parameters) -> list[str]:
    lay = s.layout
    exchange = s.sweep('critical_exchange', [f'run.exchange_every={_values(lay.critical_exchange)}',
                                             'npc.enabled=true,false'])
    delay = s.sweep('critical_delay', [f'transfer.delay={_values(lay.critical_delay)}', 'npc.enabled=true,false'])
    exchange_tuned = s.sweep('critical_exchange_tuned', [f'run.exchange_every={_values(lay.critical_exchange)}'],
                             tuned)
    delay_tuned = s.sweep('critical_delay_tuned', [f'transfer.delay={_values(lay.critical_delay)}'], tuned)
    dt = s.base.run.dt
    rows = [('without NPC', critical(exchange.rows, 'run.exchange_every', {'npc.enabled': 'false'}),
             critical(delay.rows, 'transfer.delay', {'npc.enabled': 'false'})),
            ('NPC, default gains', critical(exchange.rows, 'run.exchange_every', {'npc.enabled': 'true'}),
             critical(delay.rows, 'transfer.delay', {'npc.enabled': 'true'})),
            ('NPC, tuned gains', critical(exchange_tuned.rows, 'run.exchange_every', {}),
             critical(delay_tuned.rows, 'transfer.delay', {}))]
    return ['## Critical exchange period and delay', '',
            f'The smallest exchange period N (samples of {dt:g} s) and the smallest pure delay (samples) at which '
            'the run diverges, on the grids of the lines below.', '',
            '| loop | critical exchange period N | critical delay |', '|---|---|---|',
            *(f'| {name} | {n} | {d} |' for name, n, d in rows), '']


def _tuning_section(s: Study, tuning: Tuning, tuned: Parameters) -> list[str]:
    lay = s.layout
    default_mc = s.sweep('montecarlo_default', [], s.base, list(PLANTS), lay.plants)
    tuned_mc = s.sweep('montecarlo_tuned', [], tuned, list(PLANTS), lay.plants)
    distributions(default_mc.rows, s.figures / 'montecarlo_default.png',
                  title=f'default gains: {sum(r["verdict"] == "stable" for r in default_mc.rows)} of '
                        f'{len(default_mc.rows)} plants stable')
    distributions(tuned_mc.rows, s.figures / 'montecarlo_tuned.png',
                  title=f'tuned gains: {sum(r["verdict"] == "stable" for r in tuned_mc.rows)} of '
                        f'{len(tuned_mc.rows)} plants stable')
    fmt = ', '.join
    return ['## Per-DoF NPC tuning', '',
             f'`rths tune npc`: coordinate descent, y then x then φ, over G_p ∈ {{{_values(lay.tune_gains)}}} '
             f'and T_LP ∈ {{{_values(lay.tune_lags)}}} s, for the smallest mean NRMS reference error with every '
             f'one of {lay.plants} perturbed plants stable ({"; ".join(PLANTS)}). The overlay is '
             '`npc_tuned.yaml` (use it with `--params-file`).', '',
             '| | G_p (x, y, φ) | T_LP (x, y, φ) s | stable plants | mean NRMS ref error (x, y, φ) |',
             '|---|---|---|---|---|',
             f'| default | {fmt(f"{v:g}" for v in tuning.default_g_p)} | {fmt(f"{v:g}" for v in tuning.default_t_lp)} '
             f'| {tuning.default.stable}/{tuning.default.runs} | '
             f'{fmt(f"{tuning.default.nrms_ref[d]:.4g}" for d in DOFS)} |',
             f'| tuned | {fmt(f"{v:g}" for v in tuning.g_p)} | {fmt(f"{v:g}" for v in tuning.t_lp)} '
             f'| {tuning.tuned.stable}/{tuning.tuned.runs} | {fmt(f"{tuning.tuned.nrms_ref[d]:.4g}" for d in DOFS)} |',
             '', '## Monte Carlo of perturbed plants', '',
             f'{lay.plants} plants drawn with seed {s.seed} ({_practice(lay.plants)}), with NPC at its '
             'default and at its tuned gains: median (range) over the stable plants.', '',
             *_mc_table(default_mc.rows, tuned_mc.rows), '',
             '![default gains](figures/montecarlo_default.png)', '', '![tuned gains](figures/montecarlo_tuned.png)', '']
