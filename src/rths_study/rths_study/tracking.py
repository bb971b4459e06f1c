"""The study's "Tracking compensation" section (issue 20): each compensator over perturbed actuators, twin and platform.

One part per loop, drawn by the same code: the Cartesian twin (its actuator twin's lag perturbed,
`transfer.*`) and the Stewart platform with each leg servo (the legs' servo perturbed, `stewart.*`,
docs/MODEL.md §14 says what and why). Each part: every method with NPC and without, on the nominal
actuator and on a seeded Monte Carlo of perturbed ones; stable runs, the disc's peak deviation from
its reference first, the tracking and reference errors, NPC's energy, J1–J9 per DoF, a figure.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from rths_common.paramfiles import with_overrides
from rths_common.params import DOFS, Parameters
from rths_stewart.legs import cascade_design
from rths_study.figures import compensation_figure, label, shown_unit
from rths_study.measures import Row

if TYPE_CHECKING:
    from rths_study.study import Study

COMPENSATORS = ('none', 'inverse', 'lead', 'ats')
"""The compensation methods the study compares (docs/MODEL.md §14)."""
ACTUATORS = ('transfer.f_n=uniform(8,12)', 'transfer.zeta=uniform(0.49,0.91)')
"""Issue 20's perturbed actuators: f_n ±20 % and ζ ±30 % about the model's 10 Hz / 0.7, every DoF alike (with the
delays of `ACTUATOR_DELAYS` as a grid: a delay is a whole number of samples, which a draw is not)."""
ACTUATOR_DELAYS = (0, 25, 50)
"""Samples of pure delay before the lag (on the platform: of the legs' setpoints, ``stewart.delay``): 0, 2.5 and 5 ms
at the study's ΔT."""
SERVOS = ('stewart.f_n=uniform(8,12)', 'stewart.zeta=uniform(0.49,0.91)')
"""The legs' servo perturbed alike on the platform: f_n ±20 %, ζ ±30 % (the cascade's gains designed for them)."""
KEYS = ('deviation_y', 'J3_y', 'J2_y', 'J5_y', 'J4_y', 'npc_energy_y')
"""The section's table: fidelity first (the disc's peak y deviation), then y's peak and RMS tracking error (J3,
J2: q'_IP against q_IP) and reference error (J5, J4: q'_IP against the reference's), NPC's energy."""
PER_DOF = (*(f'J{i}' for i in range(1, 10)), 'npc_energy')
"""The per-DoF table of each part: J1–J9 and NPC's energy, x / y / φ."""
Derive = Callable[[Parameters], dict[str, str]]


def cascade_designed(params: Parameters) -> dict[str, str]:
    """The cascade's gains for the cell's servo f_n and ζ (`rths_stewart.legs.cascade_design`, its drive as it is)."""
    p = params.stewart
    k_pos, k_vel, k_i_vel, k_i_force = cascade_design(p.f_n, p.zeta, p.m_leg, p.c_leg, p.tau_drive, p.k_force)
    return {'stewart.k_pos': repr(k_pos), 'stewart.k_vel': repr(k_vel), 'stewart.k_i_vel': repr(k_i_vel),
            'stewart.k_i_force': repr(k_i_force)}


@dataclass(frozen=True)
class Part:
    """One loop of the section: what it runs on, what of its actuator is perturbed, how it is named."""

    name: str
    """The sweeps' folders and the figure: ``{name}_nominal``, ``{name}_plants``, figures/``{name}``.png."""
    title: str
    overrides: dict[str, str]
    perturbs: tuple[str, ...]
    grids: tuple[str, ...]
    """Perturbed on a grid (each with every draw): the delay."""
    what: str
    """The perturbed actuator in words, for the report."""
    derive: Derive | None = None
    rows: dict[str, list[Row]] = field(default_factory=dict, compare=False)


def parts() -> tuple[Part, ...]:
    """The Cartesian twin, then the platform with its lag servo and with its cascade (docs/MODEL.md §14)."""
    samples = ",".join(str(d) for d in ACTUATOR_DELAYS)
    platform = {'run.rig': 'stewart', 'stewart.backend': 'sim', 'safety.enabled': 'false'}
    late = f'at each delay of {samples} samples'
    return (
        Part('compensation', 'Cartesian twin', {}, ACTUATORS, (f'transfer.delay={samples}',),
             f'the actuator twin\'s lag: {"; ".join(ACTUATORS)}, {late}'),
        Part('compensation_platform_lag', 'platform, lag servo', {**platform, 'stewart.servo': 'lag'}, SERVOS,
             (f'stewart.delay={samples}',), f'the legs\' lag servo: {"; ".join(SERVOS)}, {late} of the setpoints'),
        Part('compensation_platform_cascade', 'platform, cascade servo', {**platform, 'stewart.servo': 'cascade'},
             SERVOS, (f'stewart.delay={samples}',),
             f'the legs\' cascade: its gains designed for {"; ".join(SERVOS)}, {late} of the setpoints',
             cascade_designed))


def spread(rows: list[Row], key: str) -> str:
    """Median and range of a measure over the stable runs, in the unit the figures draw it in (mm, mrad)."""
    values = _stable(rows, key)
    if not values:
        return '–'
    return f'{statistics.median(values):.4g} ({min(values):.3g}–{max(values):.3g})'


def _stable(rows: list[Row], key: str) -> list[float]:
    _, scale = shown_unit(key)
    return [scale * r[key] for r in rows
            if r['verdict'] == 'stable' and isinstance(r.get(key), float) and math.isfinite(r[key])]


def _chosen(rows: list[Row], method: str, npc: str) -> list[Row]:
    return [r for r in rows if r['overrides'].get('compensation.method') == method
            and r['overrides'].get('npc.enabled') == npc]


def _median(rows: list[Row], key: str = 'deviation_y') -> float | None:
    values = _stable(rows, key)
    return statistics.median(values) if values else None


def _part_sweeps(s: Study, part: Part) -> None:
    methods = f'compensation.method={",".join(COMPENSATORS)}'
    base = with_overrides(s.base, **part.overrides)
    part.rows['nominal'] = s.sweep(f'{part.name}_nominal', [methods, 'npc.enabled=true,false'], base,
                                   derive=part.derive).rows
    part.rows['perturbed'] = s.sweep(f'{part.name}_plants', [methods, 'npc.enabled=true,false', *part.grids], base,
                                     list(part.perturbs), s.layout.plants, derive=part.derive).rows
    plants = part.rows['perturbed']
    compensation_figure(plants, COMPENSATORS, s.figures / f'{part.name}.png',
                        title=f'{part.title}: {len(plants) // (2 * len(COMPENSATORS))} perturbed actuators per '
                              "method, the disc's peak y deviation from its reference")


def _table(part: Part) -> list[str]:
    lines = []
    for name, rows in part.rows.items():
        alone = _median(_chosen(rows, 'none', 'true'))
        for method in COMPENSATORS:
            for npc in ('true', 'false'):
                chosen = _chosen(rows, method, npc)
                stable = sum(r['verdict'] == 'stable' for r in chosen)
                mine = _median(chosen)
                ratio = f'{100 * mine / alone:.1f} %' if mine is not None and alone else '–'
                actuators = name if part.name == 'compensation' else f'{part.title}, {name}'
                lines.append(f'| {actuators} | {method} | {"on" if npc == "true" else "off"} | {stable}/{len(chosen)} '
                             f'| {ratio} | ' + ' | '.join(spread(chosen, k) for k in KEYS) + ' |')
    return lines


def _per_dof(part: Part) -> list[str]:
    rows = part.rows['perturbed']
    lines = [f'Per DoF ({part.title}, perturbed actuators; median over the stable runs, x / y / φ):', '',
             '| method | NPC | ' + ' | '.join(label(f'{k}_x').replace('_x', '') for k in PER_DOF) + ' |',
             '|---|---|' + '---|' * len(PER_DOF)]
    for method in COMPENSATORS:
        for npc in ('true', 'false'):
            chosen = _chosen(rows, method, npc)
            cells = []
            for key in PER_DOF:
                medians = [_median(chosen, f'{key}_{dof}') for dof in DOFS]
                cells.append(' / '.join('–' if m is None else f'{m:.3g}' for m in medians))
            lines.append(f'| {method} | {"on" if npc == "true" else "off"} | ' + ' | '.join(cells) + ' |')
    return [*lines, '']


def _diverging(part: Part) -> list[str]:
    """Which methods did not stay stable, and on which actuators (the overrides of the first few)."""
    out = []
    for method in COMPENSATORS:
        for npc in ('true', 'false'):
            bad = [r for r in _chosen(part.rows['perturbed'], method, npc) if r['verdict'] != 'stable']
            if bad:
                where = '; '.join(', '.join(f'{k}={_short(v)}' for k, v in r['overrides'].items()
                                            if not k.startswith(('compensation.', 'npc.', 'stewart.k_')))
                                  + f' ({r["verdict"]})' for r in bad[:3])
                more = f' and {len(bad) - 3} more' if len(bad) > 3 else ''
                out.append(f'- {method}, NPC {"on" if npc == "true" else "off"}: {len(bad)} not stable: {where}{more}')
    return [f'Not stable ({part.title}):', '', *out, ''] if out else [f'Every run of {part.title} stayed stable.', '']


def _short(value: str) -> str:
    try:
        return f'{float(value):.4g}'
    except ValueError:
        return value


def compensation_section(s: Study) -> list[str]:
    """Each compensator with and without NPC, on nominal and perturbed actuators, on the twin and the platform."""
    every = parts()
    for part in every:
        _part_sweeps(s, part)
    lines = ['## Tracking compensation', '',
             'A compensator between q_IP and the actuator (docs/MODEL.md §14; it knows only the nominal 10 Hz / '
             '0.7 lag), with NPC and without: on the nominal actuator, then on '
             f'{s.layout.plants} actuators drawn with seed {s.seed}, on the Cartesian twin and on the Stewart '
             'platform (the fast rig engine, its supervisor off as the twin\'s: a verdict is the loop\'s own; '
             '"stopped" is a leg commanded past its stroke). The perturbed actuator:', '',
             *(f'- {part.title}: {part.what}' for part in every), '',
             'Every run is compared with the same reference, the disc on an ideal actuator (no delay, no NPC, no '
             'compensator). Median (range) over the stable runs; "vs NPC alone" is the median peak y deviation '
             'over that of no compensator with NPC on the same actuators; J2/J3 are the RMS/peak tracking error, '
             'J4/J5 the RMS/peak reference error (normalised, %).', '',
             '| actuators | method | NPC | stable | vs NPC alone | ' + ' | '.join(label(k) for k in KEYS) + ' |',
             '|---|---|---|---|---|' + '---|' * len(KEYS)]
    for part in every:
        lines += _table(part)
    lines.append('')
    for part in every:
        lines += [f'![{part.title}](figures/{part.name}.png)', '', *_per_dof(part), *_diverging(part)]
    return lines
