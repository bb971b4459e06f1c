"""The "Tracking compensation" section of `rths study` and `rths paper` (issue 20, docs/COMPENSATION.md).

Each method of `compensation.method`, with NPC and without, on the nominal actuator and on a seeded
Monte Carlo of perturbed ones, on the fast engine; then ILC's trials on the nominal one. The loops
are parts drawn by the same code: the Cartesian twin (its actuator twin's lag perturbed,
`transfer.*`), and in `rths study` the Stewart platform with each leg servo (the legs' servo
perturbed, `stewart.*`; docs/MODEL.md §14 says what and why). `section` runs the sweeps (resumed
from its folder), writes the figures and the full table (CSV) and returns the section's Markdown
lines: written once, for both reports.
"""

from __future__ import annotations

import csv
import math
import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rths_common.paramfiles import with_overrides
from rths_common.params import DOFS, Parameters
from rths_stewart.legs import cascade_design
from rths_study.errors import SweepIncompleteError, SweepStoreError
from rths_study.figures import compensation_figure, ilc_figure, label, shown_unit
from rths_study.ilc_trials import run_trials
from rths_study.measures import Row
from rths_study.spec import derived, plan
from rths_study.sweep import Outcome, Runner

Say = Callable[[str], None]
Derive = Callable[[Parameters], dict[str, str]]
COMPENSATORS = ('none', 'inverse', 'lead', 'ats')
"""The compensation methods compared over actuators (docs/MODEL.md §14); ILC learns over trials, after them."""
FOLDER = 'compensation'
"""The section's folder beside the report: its sweeps, ILC's corrections and the full table (table.csv)."""
F_N_SPREAD, ZETA_SPREAD, DELAY_MAX_S = 0.2, 0.3, 0.005
"""Issue 20's perturbed actuators: f_n ±20 %, ζ ±30 % about the base's, a pure delay of 0–5 ms (whole samples)."""
PLANTS, TRIALS = 20, 10
PER_DOF = ('deviation', 'peak_track', 'rms_track', 'peak_ref', 'rms_ref', 'npc_energy',
           *(f'J{i}' for i in range(1, 10)))
"""The full table's measures, per DoF: the disc's peak deviation from its reference first (fidelity)."""
SHOWN = {'deviation_y': 'peak y deviation (mm)', 'peak_track_y': 'peak e_track,y (mm)',
         'rms_track_y': 'RMS e_track,y (mm)', 'peak_ref_y': 'peak e_ref,y (mm)', 'rms_ref_y': 'RMS e_ref,y (mm)',
         'npc_energy_y': 'E_NPC,y (J)'}
"""The report's main table and its headers: the y DoF's (the contact's); every DoF, every range in table.csv."""


def cascade_designed(params: Parameters) -> dict[str, str]:
    """The cascade's gains for the cell's servo f_n and ζ (`rths_stewart.legs.cascade_design`, its drive as it is)."""
    p = params.stewart
    k_pos, k_vel, k_i_vel, k_i_force = cascade_design(p.f_n, p.zeta, p.m_leg, p.c_leg, p.tau_drive, p.k_force)
    return {'stewart.k_pos': repr(k_pos), 'stewart.k_vel': repr(k_vel), 'stewart.k_i_vel': repr(k_i_vel),
            'stewart.k_i_force': repr(k_i_force)}


@dataclass(frozen=True)
class Part:
    """One loop of the section: what it runs on, which actuator's parameters are perturbed, how it is named."""

    name: str
    """Its sweeps' folders (``{name}_nominal``, ``{name}_perturbed``; the twin's: ``nominal``, ``perturbed``)."""
    title: str
    overrides: dict[str, str] = field(default_factory=dict)
    section: str = 'transfer'
    """The perturbed actuator's parameters: the actuator twin's (``transfer``) or the legs' servo (``stewart``)."""
    derive: Derive | None = None
    """Parameters that follow from a cell's own (the cascade's gains from its drawn f_n and ζ)."""

    def folder(self, actuators: str) -> str:
        """A sweep's folder in the section's: 'nominal', 'perturbed' on the twin, prefixed by the part's name."""
        return f'{self.name}_{actuators}' if self.name else actuators

    def actuators(self, actuators: str) -> str:
        """The tables' first column: 'nominal', 'perturbed' on the twin, prefixed by the part's title elsewhere."""
        return f'{self.title}, {actuators}' if self.name else actuators

    @property
    def figure(self) -> str:
        """The part's figure's name in figures/."""
        return f'compensation_{self.name}' if self.name else 'compensation'


PLATFORM = {'run.rig': 'stewart', 'stewart.backend': 'sim', 'safety.enabled': 'false'}
"""The platform's loop on the fast rig engine, its supervisor off as the twin's: a verdict is the loop's own."""
TWIN = Part('', 'Cartesian twin')
PARTS = (TWIN, Part('platform_lag', 'platform, lag servo', {**PLATFORM, 'stewart.servo': 'lag'}, 'stewart'),
         Part('platform_cascade', 'platform, cascade servo', {**PLATFORM, 'stewart.servo': 'cascade'}, 'stewart',
              cascade_designed))
"""The Cartesian twin, then the Stewart platform with its lag servo and with its cascade (docs/MODEL.md §14)."""


def actuators(base: Parameters, part: Part = TWIN) -> tuple[str, ...]:
    """The --perturb entries of the Monte Carlo: every DoF (every leg) alike, about the base's (y) actuator."""
    if part.section == 'stewart':
        f_n, zeta, delay = base.stewart.f_n, base.stewart.zeta, 'stewart.delay'
    else:
        f_n, zeta, delay = base.transfer.f_n[1], base.transfer.zeta[1], 'transfer.delay'
    return (f'{part.section}.f_n=uniform({f_n * (1 - F_N_SPREAD):.6g},{f_n * (1 + F_N_SPREAD):.6g})',
            f'{part.section}.zeta=uniform({zeta * (1 - ZETA_SPREAD):.6g},{zeta * (1 + ZETA_SPREAD):.6g})',
            f'{delay}=integers(0,{round(DELAY_MAX_S / base.run.dt)})')


def swept(runner: Runner, base: Parameters, folder: Path, grids: list[str], perturbs: list[str], runs: int,
          seed: int, say: Say, derive: Derive | None = None) -> Outcome:
    """One sweep, resumed if ``folder`` holds it, replaced if it holds another; refused if runs are missing."""
    p = plan(base, grids, perturbs, seed, runs)
    if derive is not None:
        p = derived(p, derive)
    say(f'{folder.name}: {len(p.cells)} runs')
    try:
        outcome = runner.sweep(p, folder)
    except SweepStoreError:
        outcome = runner.sweep(p, folder, overwrite=True)
    if not outcome.complete:
        raise SweepIncompleteError(f'{folder.name}: {outcome.missing} runs did not finish; run again to end it',
                                   outcome.interrupted)
    return outcome


@dataclass(frozen=True)
class Group:
    """The runs of one method with NPC or without, on one set of actuators: a row of the tables."""

    actuators: str
    method: str
    npc: bool
    rows: list[Row]

    @property
    def stable(self) -> list[Row]:
        """The runs that ran to the end (a diverged or held run has no measure of its whole)."""
        return [r for r in self.rows if r['verdict'] == 'stable']

    def values(self, key: str) -> list[float]:
        """The measure over the stable runs (finite values only), as stored (SI)."""
        return [float(r[key]) for r in self.stable if isinstance(r.get(key), int | float) and math.isfinite(r[key])]

    def median(self, key: str) -> float | None:
        """The measure's median over the stable runs (None: none)."""
        values = self.values(key)
        return statistics.median(values) if values else None


def groups(outcome: Outcome, name: str) -> list[Group]:
    """The sweep's rows by method (in `COMPENSATORS` order), with NPC first."""
    return [Group(name, method, npc, [r for r in outcome.rows if r['overrides']['compensation.method'] == method
                                      and r['overrides']['npc.enabled'] == ('true' if npc else 'false')])
            for method in COMPENSATORS for npc in (True, False)]


def cell(group: Group, key: str, spread: bool = False) -> str:
    """A table cell in the report's units: one run's value, or the median of several ('–' if none ran to the end).

    With ``spread`` the median's range beside it.
    """
    _, scale = shown_unit(key)
    values = [scale * v for v in group.values(key)]
    if not values:
        return '–'
    if len(group.rows) == 1:
        return f'{values[0]:.4g}'
    median = f'{statistics.median(values):.4g}'
    return f'{median} ({min(values):.3g}–{max(values):.3g})' if spread else median


def _npc(group: Group) -> str:
    return 'on' if group.npc else 'off'


def _versus(group: Group, alone: Group) -> str:
    """The median peak y deviation over NPC alone's on the same actuators."""
    mine, theirs = group.median('deviation_y'), alone.median('deviation_y')
    return f'{100 * mine / theirs:.1f} %' if mine is not None and theirs else '–'


def write_table(path: Path, all_groups: Sequence[Group]) -> Path:
    """The full table: per row, its runs, stable ones, and median, min, max of every measure per DoF (SI)."""
    keys = [f'{m}_{d}' for m in PER_DOF for d in DOFS]
    with path.open('w', newline='', encoding='utf-8') as f:
        writer = csv.writer(f)
        writer.writerow(['actuators', 'method', 'npc', 'runs', 'stable',
                         *(f'{k}_{s}' for k in keys for s in ('median', 'min', 'max'))])
        for g in all_groups:
            out: list[Any] = [g.actuators, g.method, _npc(g), len(g.rows), len(g.stable)]
            for key in keys:
                values = g.values(key)
                out += [repr(statistics.median(values)), repr(min(values)), repr(max(values))] if values else [''] * 3
            writer.writerow(out)
    return path


def _span(values: list[float], unit: str) -> str:
    return f'{min(values):.3g}–{max(values):.3g} {unit}' if min(values) != max(values) else f'{values[0]:.3g} {unit}'


def _where(rows: list[Row], dt: float, section: str) -> str:
    """The actuators of these runs in words: 'f_n 8.3–11.9 Hz, ζ 0.52–0.9, delay 0–4.8 ms'."""
    f_n = [float(r['overrides'][f'{section}.f_n']) for r in rows]
    zeta = [float(r['overrides'][f'{section}.zeta']) for r in rows]
    delay = [1e3 * dt * int(r['overrides'][f'{section}.delay']) for r in rows]
    return f'f_n {_span(f_n, "Hz")}, ζ {_span(zeta, "")}, delay {_span(delay, "ms")}'.replace(' ,', ',')


def verdicts(nominal: list[Group], perturbed: list[Group], dt: float, section: str = 'transfer') -> list[str]:
    """Which methods diverge where, and which stays stable everywhere, in words from the runs."""
    lines = []
    for nom, per in zip(nominal, perturbed, strict=True):
        name = f'`{per.method}` {"with" if per.npc else "without"} NPC'
        lost = [r for r in per.rows if r['verdict'] != 'stable']
        if not lost:
            lines.append(f'- {name}: stable on all {len(per.rows)} actuators' +
                         (', but not on the nominal one' if not nom.stable else '') + '.')
            continue
        diverged = sum(r['verdict'] == 'diverged' for r in lost)
        others = ', '.join(f'{sum(r["verdict"] == v for r in lost)} {v}' for v in sorted({r['verdict'] for r in lost})
                           if v != 'diverged')  # a run that failed to start, or one the supervisor held
        said = (f'**{diverged} of {len(per.rows)} diverge**' if diverged else f'**{len(lost)} of {len(per.rows)} '
                'do not run to the end**') + (f' ({others})' if others else '')
        first = min((r['diverged_at_s'] for r in lost if r.get('diverged_at_s') is not None), default=None)
        when = f', the first at t = {first:.3g} s' if first is not None else ''
        kept = [r for r in per.rows if r['verdict'] == 'stable']
        on_nominal = '' if nom.stable else ' (and on the nominal one)'
        lines.append(f'- {name}: {said}{on_nominal}{when}, on {_where(lost, dt, section)}'
                     + (f'; stable on {_where(kept, dt, section)}.' if kept else '.'))
    robust = [p for p in perturbed if len(p.stable) == len(p.rows) and p.median('deviation_y') is not None]
    alone = next(p for p in perturbed if p.method == 'none' and p.npc)
    if robust:
        best = min(robust, key=lambda p: p.median('deviation_y') or math.inf)
        lines += ['', f'Stable on every actuator with the smallest median peak y deviation: `{best.method}` '
                  f'{"with" if best.npc else "without"} NPC, {_versus(best, alone)} of NPC alone\'s.']
    else:
        lines += ['', 'No method is stable on every actuator.']
    return lines


def part_groups(runner: Runner, base: Parameters, folder: Path, part: Part, plants: int, seed: int,
                say: Say) -> tuple[list[Group], list[Group]]:
    """A part's two sweeps, each method with NPC and without: on the nominal actuator, on ``plants`` drawn ones."""
    grid = [f'compensation.method={",".join(COMPENSATORS)}', 'npc.enabled=true,false']
    base = with_overrides(base, **part.overrides)
    return (groups(swept(runner, base, folder / part.folder('nominal'), grid, [], 1, seed, say, part.derive),
                   part.actuators('nominal')),
            groups(swept(runner, base, folder / part.folder('perturbed'), grid, list(actuators(base, part)), plants,
                         seed, say, part.derive), part.actuators('perturbed')))


def table_lines(part: Part, nominal: list[Group], perturbed: list[Group], dt: float) -> list[str]:
    """A part's main table (the y DoF's), its words on which methods diverge where, its figure."""
    lines = [f'| actuators | method | NPC | stable | {SHOWN["deviation_y"]} | vs NPC alone | '
             + ' | '.join(list(SHOWN.values())[1:]) + ' |', '|---|---|---|---|' + '---|' * (len(SHOWN) + 1)]
    for gs in (nominal, perturbed):
        alone = gs[0]  # none, with NPC
        lines += [f'| {g.actuators} | {g.method} | {_npc(g)} | {len(g.stable)}/{len(g.rows)} | '
                  f'{cell(g, "deviation_y", spread=True)} | {_versus(g, alone)} | '
                  + ' | '.join(cell(g, k) for k in list(SHOWN)[1:]) + ' |' for g in gs]
    return [*lines, '', *verdicts(nominal, perturbed, dt, part.section), '',
            f'![{part.figure}](figures/{part.figure}.png)', '']


def section(base: Parameters, out: Path, runner: Runner, plants: int = PLANTS, trials: int = TRIALS, seed: int = 0,
            say: Say = print, platform: bool = False) -> list[str]:
    """Run the section's sweeps and ILC's trials under ``out``/compensation; its figures in ``out``/figures; its lines.

    ``base``: the run with NPC through the actuator (the npc scenario); NPC is switched on and off.
    ``platform``: the Stewart platform's parts too (`rths study`; minutes of the fast rig engine).
    """
    folder, figures = out / FOLDER, out / 'figures'
    folder.mkdir(parents=True, exist_ok=True)
    figures.mkdir(parents=True, exist_ok=True)
    parts = PARTS if platform else (TWIN,)
    say(f'ILC: {trials} trials with NPC and {trials} without on each of {len(parts)} loops, beside the sweeps')
    series = {(part.name, npc): runner.submit(run_trials, ilc_base(base, part, npc), trials,
                                         folder / f'{part.folder("ilc")}_npc_{"on" if npc else "off"}')
              for part in parts for npc in (True, False)}
    drawn: list[tuple[Part, list[Group], list[Group]]] = []
    for part in parts:
        nominal, perturbed = part_groups(runner, base, folder, part, plants, seed, say)
        drawn.append((part, nominal, perturbed))
        compensation_figure([(g.method, g.npc, g.rows) for g in nominal],
                            [(g.method, g.npc, g.rows) for g in perturbed], figures / f'{part.figure}.png',
                            f'{part.title}: {plants} perturbed actuators per method (dots; the nominal one: a '
                            'black diamond)')
    write_table(folder / 'table.csv', [g for _, nominal, perturbed in drawn for g in (*nominal, *perturbed)])
    learned: dict[str, dict[bool, list[dict[str, Any]]]] = {}
    titles = {part.name: part for part in parts}
    for (name, npc), future in series.items():
        part = titles[name]
        rows = learned.setdefault(name, {})[npc] = future.result()
        say(f'ILC {"with" if npc else "without"} NPC ({part.title}): peak e_track,y '
            f'{rows[0]["peak_e_track_y_mm"]:.4g} mm in trial 1, {rows[-1]["peak_e_track_y_mm"]:.4g} mm in trial '
            f'{rows[-1]["trial"]}' + (' (diverged)' if rows[-1]['diverged'] else ''))
    for name, ilc in learned.items():
        ilc_figure(ilc, figures / f'{titles[name].figure}_ilc.png')
    (twin, nominal, perturbed), *platforms = drawn
    lines = ['## Tracking compensation', '',
             'A compensator between q_IP and the actuator (docs/MODEL.md §14; it knows only the nominal '
             f'{base.compensation.model_f_n[1]:g} Hz / {base.compensation.model_zeta[1]:g} lag), with NPC and '
             f'without, on the fast engine from the {base.run.t_stop:g} s npc run: on the nominal actuator '
             f'({base.transfer.f_n[1]:g} Hz, ζ {base.transfer.zeta[1]:g}), and on {plants} actuators drawn with '
             f'seed {seed} ({"; ".join(actuators(base))}; the delay in samples of {base.run.dt:g} s). Each run '
             'against its own reference (ideal transfer, no NPC, no compensator). One run\'s value, or the median '
             'over the stable runs (the peak y deviation\'s range beside it); "vs NPC alone": the median peak y '
             'deviation over that of no compensator with NPC on the same actuators; E_NPC: the energy NPC adds. '
             'Every DoF, every range, every measure: '
             f'[{FOLDER}/table.csv]({FOLDER}/table.csv).', '',
             *table_lines(twin, nominal, perturbed, base.run.dt),
             *criteria_lines([*nominal, *perturbed])]
    if not platforms:
        lines += ['', 'The Stewart platform\'s part (each method on the rig\'s loop with its lag servo and with its '
                  f'cascade, {plants} perturbed servos each) is in `rths study`\'s report: its '
                  f'{2 * len(COMPENSATORS) * 2 * (plants + 1)} runs of the rig\'s loop take a minute and more (the '
                  'first time, the fast rig engine\'s compile too).']
    lines += ['', *ilc_lines(learned[TWIN.name], trials), '', '![ILC](figures/compensation_ilc.png)']
    for part, nominal, perturbed in platforms:
        lines += ['', *platform_lines(base, part, plants, seed), '',
                  *table_lines(part, nominal, perturbed, base.run.dt),
                  *criteria_lines([*nominal, *perturbed], f'Benchmark criteria, y ({part.title})', '####'), '',
                  *ilc_lines(learned[part.name], trials, f'ILC, error per trial ({part.title})', '####'), '',
                  f'![ILC, {part.title}](figures/{part.figure}_ilc.png)']
    return [*lines, '']


def ilc_base(base: Parameters, part: Part, npc: bool) -> Parameters:
    """ILC's trials on a part's nominal actuator (the cascade's gains designed for it), with NPC or without."""
    params = with_overrides(base, **part.overrides, **{'npc.enabled': 'true' if npc else 'false'})
    return with_overrides(params, **part.derive(params)) if part.derive is not None else params


def platform_lines(base: Parameters, part: Part, plants: int, seed: int) -> list[str]:
    """A platform part's heading and what of its loop is perturbed (docs/MODEL.md §14)."""
    servo = ('the legs\' cascade, its gains designed for each drawn f_n and ζ (`rths_stewart.legs.cascade_design`)'
             if part.derive is not None else 'the legs\' lag servo')
    return [f'### Stewart platform, {part.overrides["stewart.servo"]} servo', '',
            f'The same on the rig\'s loop (`run.rig=stewart`, the fast rig engine; the compensator in the driver, '
            'on the planar command): its supervisor off as the twin\'s, so a verdict is the loop\'s own ("stopped": '
            f'a leg commanded past its stroke). The perturbed actuator is {servo}, every leg alike: {plants} drawn '
            f'with seed {seed} ({"; ".join(actuators(with_overrides(base, **part.overrides), part))}; the delay '
            'that of the legs\' setpoints). Each run against the Cartesian twin\'s reference, the disc on an '
            'ideal actuator.']


def criteria_lines(all_groups: Sequence[Group], heading: str = 'Benchmark criteria, y', level: str = '###'
                   ) -> list[str]:
    """J1–J9 of the y DoF per row, as the main table (the other DoF's in table.csv)."""
    keys = [f'J{i}_y' for i in range(1, 10)]
    return [f'{level} {heading}', '',
            'J1–J9 of the y DoF (docs/ANALYSIS.md, "Benchmark criteria"): one run\'s, or the median over the '
            'stable runs.', '',
            '| actuators | method | NPC | ' + ' | '.join(label(k) for k in keys) + ' |', '|---|---|---|' + '---|' * 9,
            *(f'| {g.actuators} | {g.method} | {_npc(g)} | ' + ' | '.join(cell(g, k) for k in keys) + ' |'
              for g in all_groups)]


def ilc_lines(ilc: dict[bool, list[dict[str, Any]]], trials: int, heading: str = 'ILC, error per trial',
              level: str = '###') -> list[str]:
    """ILC's table, trial by trial, with NPC and without, and the last trial over the first in words."""
    keys = ('peak_dev_y_mm', 'peak_e_track_y_mm', 'rms_e_track_y_mm')
    head = ['peak y deviation (mm)', 'peak e_track,y (mm)', 'RMS e_track,y (mm)']
    lines = [f'{level} {heading}', '',
             f'`compensation.method=ilc` on the nominal actuator, {trials} trials as `rths ilc` runs them (the '
             'correction learned from the trial before, docs/MODEL.md §14), on the fast engine.', '',
             '| trial | ' + ' | '.join(f'NPC on: {h}' for h in head) + ' | ' + ' | '.join(f'NPC off: {h}' for h in head)
             + ' |', '|---|' + '---|' * 6]
    for k in range(1, trials + 1):
        cells = []
        for npc in (True, False):
            row = next((r for r in ilc[npc] if r['trial'] == k), None)
            cells += ['–'] * 3 if row is None else [f'{row[key]:.4g}' + (' (diverged)' if row['diverged'] else '')
                                                    for key in keys]
        lines.append(f'| {k} | ' + ' | '.join(cells) + ' |')
    lines.append('')
    for npc in (True, False):
        rows, said = ilc[npc], 'With NPC' if npc else 'Without NPC'
        if rows[-1]['diverged']:
            lines.append(f'- {said}: **trial {rows[-1]["trial"]} diverged**; the series stopped there.')
            continue
        first, last = rows[0], rows[-1]
        track = 100 * last['peak_e_track_y_mm'] / first['peak_e_track_y_mm']
        fidelity = 100 * last['peak_dev_y_mm'] / first['peak_dev_y_mm']
        lines.append(f'- {said}: the peak y tracking error of trial {last["trial"]} is {track:.1f} % of the first\'s, '
                     f'its peak y deviation {fidelity:.1f} %.')
    return lines
