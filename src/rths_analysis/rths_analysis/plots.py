"""The study's figures from runs read back from their bags (docs/MODEL.md §10, the study's Figs. 5.3-5.6).

Every figure is saved into one folder, one file per figure. Each run is one labelled line in
the same colour in every figure; the reference run is drawn black and dashed on top of the
others, which follow it so closely that it would be hidden beneath them. Positions are in mm,
angles in rad (mrad for deviations), forces in N and moments in N m; every sample is drawn (no
resampling; matplotlib's path simplification keeps it fast). The study's Figs. 5.3-5.6 are
drawn here, the forces in `rths_analysis.plots_forces`, the deviations in
`rths_analysis.plots_deviation`, all in the house style of `rths_analysis.plot_style`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Literal

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from rths_analysis.findings import contact_heights, tracking_error
from rths_analysis.plot_style import (
    GRID2X2,
    GROUND_COLOUR,
    MM,
    NOTE_COLOUR,
    SINGLE,
    STACK3,
    STACK4,
    Painter,
    Scale,
    apply_scale,
    figure,
    legend,
    pose_panels,
    stack,
    time_axis,
)
from rths_analysis.plots_deviation import against_words, draw_deviation
from rths_analysis.plots_forces import draw_ground, draw_npc_damping, draw_npc_ratio, npc_series
from rths_analysis.rundata import RunData

FIGURES: dict[str, str] = {
    'fig5_3_disc': 'Disc (numerical substructure): centre and angle (the study\'s Fig. 5.3)',
    'fig5_3_disc_path': 'Path of the disc centre (the study\'s Fig. 5.3)',
    'fig5_4_errors_x': 'Tracking and reference errors in x (the study\'s Fig. 5.4)',
    'fig5_5_beam': 'Beam (experimental substructure) and its contact points (the study\'s Fig. 5.5)',
    'fig5_6_interface_wrench': 'Measured interface wrench (the study\'s Fig. 5.6)',
    'ground_reaction': 'Ground reaction forces at heel and toe',
    'npc_damping': 'NPC smoothed damping force',
    'npc_power_ratio': 'NPC normalised power error',
    'deviation': 'Deviation of the disc from its reference run',
}

CAPTIONS: dict[str, str] = {
    'fig5_3_disc': 'The disc\'s centre and angle over time (the study\'s Fig. 5.3); the reference dashed on top.',
    'fig5_3_disc_path': 'The path of the disc\'s centre (the study\'s Fig. 5.3), from the circle to the square.',
    'fig5_4_errors_x': 'Tracking error e_track,x and reference error e_ref,x (the study\'s Fig. 5.4).',
    'fig5_5_beam': 'The beam\'s pose and the heights of its contact points (the study\'s Fig. 5.5); the ground '
                   'at y = 0.',
    'fig5_6_interface_wrench': 'The measured interface wrench F_m (the study\'s Fig. 5.6), and F_m^NPC where NPC '
                               'acts (dotted).',
    'ground_reaction': 'Ground reaction at the heel (CP1) and the toe (CP2). A panel that a run leaves names it '
                       'with its range there.',
    'npc_damping': 'NPC\'s smoothed damping force F̃_d per DoF (docs/MODEL.md §8).',
    'npc_power_ratio': 'The normalised power error P̃_err/P̃_tot as NPC applies it (docs/MODEL.md §8). Its plateau at 0 '
                       'is NPC idle: P̃_err ≤ 0 (the transfer system adds no energy) or P̃_tot ≤ ε, so F_d = 0. '
                       'Its plateau at 1 is NPC saturated: P̃_NUM ≤ 0 ≤ P̃_EXP, the two ports carry power in '
                       'opposite directions and F_d = G_p·ż_IP, the most NPC damps. In between it damps in '
                       'proportion to the excess power.',
    'deviation': '|q_N − q_N^ref| per DoF, each run against its own reference run (the study\'s runs: no_npc and '
                 'npc against reference, high_damping against high_damping_reference), on a log scale so that '
                 'centimetres and tenths of a millimetre show side by side; the grey lines are the thresholds of '
                 'findings 2, 3 and 5 (docs/MODEL.md §10), the marks each run\'s maximum and the box in each panel its '
                 'value.',
}
"""One line under each figure in the report: what it shows and how to read it."""

NPC_ARRAYS: dict[str, Literal['damping', 'power_ratio']] = {'npc_damping': 'damping', 'npc_power_ratio': 'power_ratio'}


def draw_disc(fig: Figure, p: Painter) -> None:
    """The disc's centre and angle over time (the study's Fig. 5.3)."""
    axes = stack(fig, 3)
    pose_panels(axes, p, lambda run: run.disc, 'N')
    time_axis(axes, p.runs)
    legend(fig, p.handles())


def draw_disc_path(fig: Figure, p: Painter) -> None:
    """The path of the disc's centre in the plane, its start and end marked (the study's Fig. 5.3)."""
    ax = fig.subplots()
    for run in p.runs:
        x, y = run.disc[:, 0] * MM, run.disc[:, 1] * MM
        ax.plot(x, y, **p.kw(run))
        ax.plot(x[:1], y[:1], marker='o', ms=4, **p.kw(run, ls='none'))
        ax.plot(x[-1:], y[-1:], marker='s', ms=4, mfc='white', **p.kw(run, ls='none'))
    ax.set_xlabel(r'$x_N$ (mm)')
    ax.set_ylabel(r'$y_N$ (mm)')
    ax.set_aspect('equal', adjustable='box')
    marks = [Line2D([], [], marker='o', ms=4, ls='none', color=NOTE_COLOUR, label=f'start, t = {p.runs[0].t[0]:g} s'),
             Line2D([], [], marker='s', ms=4, ls='none', mfc='white', color=NOTE_COLOUR, label='end')]
    legend(fig, p.handles(), marks)


def draw_errors(fig: Figure, p: Painter) -> None:
    """The tracking error in x and, with a reference run, the reference error (the study's Fig. 5.4)."""
    reference = p.reference
    axes = stack(fig, 2 if reference is not None else 1)
    track = axes[0]
    scale = Scale([track], 'mm')
    for run in p.runs:
        values = tracking_error(run, 'x') * MM
        track.plot(run.t, values, **p.kw(run))
        scale.add(run.name, values)
    track.set_ylabel(r'$e_{\mathrm{track},x}$ (mm)')
    track.set_title(r"$e_{\mathrm{track},x} = q_{\mathrm{IP},x} - q'_{\mathrm{IP},x}$", loc='left')
    apply_scale(scale, p.colours)
    if reference is None:
        track.set_title('no reference run given: $e_{\\mathrm{ref},x}$ not shown', loc='right', color=NOTE_COLOUR)
    else:
        ax = axes[1]
        scale = Scale([ax], 'mm')
        skipped = []
        pairs = [(run, p.references.get(run.name, reference)) for run in p.runs]  # each against its own
        for run, ref in pairs:
            n = min(len(run.t), len(ref.t))
            if not np.allclose(run.t[:n], ref.t[:n], rtol=0.0, atol=1e-9):
                skipped.append(run.name)
                continue
            values = (ref.q_ip[:n, 0] - run.q_ip_actual[:n, 0]) * MM
            ax.plot(run.t[:n], values, **p.kw(run))
            scale.add(run.name, values)
        ax.set_ylabel(r'$e_{\mathrm{ref},x}$ (mm)')
        against = [(run, ref) for run, ref in pairs if run.name not in skipped and ref.name != run.name]
        definition = r"$e_{\mathrm{ref},x} = q^{\mathrm{ref}}_{\mathrm{IP},x} - q'_{\mathrm{IP},x}$"
        words = against_words(against) if any(ref.name != 'reference' for _, ref in against) else ''
        ax.set_title('\n'.join([definition + (f': {words}' if words else ''), *p.notes_of(against)]), loc='left')
        apply_scale(scale, p.colours)
        if skipped:
            ax.set_title(f'not sampled like the reference: {", ".join(skipped)}', loc='right', color=NOTE_COLOUR)
    time_axis(axes, p.runs)
    legend(fig, p.handles())


def draw_beam(fig: Figure, p: Painter) -> None:
    """The beam's pose and, where the parameters are known, its contact points' heights (the study's Fig. 5.5)."""
    with_params = [run for run in p.runs if run.params is not None]
    axes = stack(fig, 4 if with_params else 3)
    pose_panels(axes, p, lambda run: run.beam, 'E')
    if with_params:
        ax = axes[3]
        scale = Scale([ax], 'mm', keep=[0.0])
        for run in with_params:
            heel, toe = (h * MM for h in contact_heights(run))
            ax.plot(run.t, heel, **p.kw(run))
            ax.plot(run.t, toe, **p.kw(run, ls=':'))
            scale.add(run.name, heel, toe)
        ax.axhline(0.0, color=GROUND_COLOUR, lw=2.4, zorder=1.2, solid_capstyle='butt')
        ax.set_ylabel('contact-point\nheight (mm)')
        missing = [run.name for run in p.runs if run.params is None]
        if missing:
            ax.set_title(f'not drawn, no exp.l (no params.yaml): {", ".join(missing)}', loc='left',
                         color=NOTE_COLOUR)
        apply_scale(scale, p.colours)
        styles = [Line2D([], [], color=NOTE_COLOUR, label='heel CP1'),
                 Line2D([], [], color=NOTE_COLOUR, ls=':', label='toe CP2'),
                 Line2D([], [], color=GROUND_COLOUR, lw=2.4, label='ground (y = 0)')]
        ax.legend(handles=styles, loc='upper center', ncols=3, frameon=True, framealpha=0.85, edgecolor='none')
    time_axis(axes, p.runs)
    legend(fig, p.handles())


def draw_wrench(fig: Figure, p: Painter) -> None:
    """The measured interface wrench, and the fed-back one where NPC acts (the study's Fig. 5.6)."""
    axes = stack(fig, 3)
    labels = (r'$F_x$ (N)', r'$F_y$ (N)', r'$M_z$ (N m)')
    units = ('N', 'N', 'N m')
    npc = [run for run in p.runs if run.npc_enabled]
    for i, ax in enumerate(axes):
        scale = Scale([ax], units[i])
        for run in p.runs:
            ax.plot(run.t, run.f_measured[:, i], **p.kw(run))
            scale.add(run.name, run.f_measured[:, i])
        for run in npc:
            ax.plot(run.t, run.f_npc[:, i], **p.kw(run, ls=':', lw=0.9, zorder=2.1))
            scale.add(run.name, run.f_npc[:, i])
        ax.set_ylabel(labels[i])
        apply_scale(scale, p.colours)
    styles = [Line2D([], [], color=NOTE_COLOUR, label=r'$F_m$')]
    if npc:
        styles.append(Line2D([], [], color=NOTE_COLOUR, ls=':', label=r'$F_m^{\mathrm{NPC}}$'))
    time_axis(axes, p.runs)
    legend(fig, p.handles(), styles)

_DRAW: dict[str, tuple[Callable[[Figure, Painter], None], tuple[float, float]]] = {
    'fig5_3_disc': (draw_disc, STACK3),
    'fig5_3_disc_path': (draw_disc_path, SINGLE),
    'fig5_4_errors_x': (draw_errors, (7.2, 5.4)),
    'fig5_5_beam': (draw_beam, STACK4),
    'fig5_6_interface_wrench': (draw_wrench, STACK3),
    'ground_reaction': (draw_ground, GRID2X2),
    'npc_damping': (draw_npc_damping, STACK3),
    'npc_power_ratio': (draw_npc_ratio, STACK3),
    'deviation': (draw_deviation, STACK3),
}


def plot_runs(runs: Sequence[RunData], out: Path, fmt: Literal['png', 'svg'] = 'png', *,
              reference: RunData | None = None, references: dict[str, RunData] | None = None,
              progress: Callable[[str], None] | None = None,
              notes: Mapping[tuple[str, str], str] | None = None, stems: Sequence[str] | None = None) -> list[Path]:
    """Write every figure of FIGURES for ``runs`` into ``out`` (created if missing), in that order; their paths.

    ``reference`` is the run the reference error e_ref is taken against (docs/MODEL.md §10);
    it may be one of ``runs`` (then drawn black and dashed) or not (then used for e_ref only).
    ``references`` maps a run's name to its own reference for the deviation figure (by default
    ``reference`` for every other run). ``progress`` is told each file as it is written. ``notes``
    are, by (run, reference) name, the words each figure comparing them carries (another plant).
    ``stems``: only these figures (still in FIGURES order; each the same whichever others are drawn).
    """
    if fmt not in ('png', 'svg'):
        raise ValueError(f"format {fmt!r}: 'png' or 'svg'")
    if not runs:
        raise ValueError('no runs to plot')
    if any(len(run.t) < 2 for run in runs):
        raise ValueError('every run needs at least two samples')
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if references is None:
        references = {run.name: reference for run in runs if reference is not None and run.name != reference.name}
    painter = Painter(runs, reference, references, notes)
    paths = []
    unknown = sorted(set(stems or ()) - set(FIGURES))
    if unknown:
        raise ValueError(f'figure(s) {", ".join(unknown)}: not one of {", ".join(FIGURES)}')
    for index, (stem, title) in enumerate(FIGURES.items(), start=1):
        if stems is not None and stem not in stems:
            continue
        draw, size = _DRAW[stem]
        path = out / f'{stem}.{fmt}'
        if stem == 'fig5_5_beam' and not any(run.params is not None for run in runs):
            size = STACK3
        npc = NPC_ARRAYS.get(stem)
        if npc is not None and not npc_series(painter, npc):
            size = SINGLE  # the note 'no run with NPC'
        if stem == 'deviation' and not painter.references:
            size = SINGLE  # the note 'no reference run given'
        with figure(path, fmt, size, title) as fig:
            draw(fig, painter)
        paths.append(path)
        if progress is not None:
            progress(f'{path} ({index}/{len(FIGURES)})')
    return paths
