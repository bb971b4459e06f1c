"""The study's figures from runs read back from their bags (MODEL.md §10, the study's Figs. 5.3-5.6).

Every figure is drawn with matplotlib's object API on its own ``Figure`` (rendered by
Agg for PNG, by the SVG backend for SVG; pyplot and its global figure state are never
used), saved into one folder, one file per figure, and freed. Each run is one labelled
line in the same colour in every figure; a run that is the reference is drawn in black.
Positions are in mm, angles in rad, forces in N and moments in N m, every sample is
drawn (no resampling; matplotlib's path simplification keeps the rendering fast).

A run whose range in a panel is many times that of the others (the unstable no_npc run
against the stable ones) would flatten them into a line: such a panel is scaled to the
other runs and names the run that leaves it, with its range, above the panel.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.layout_engine import ConstrainedLayoutEngine
from matplotlib.lines import Line2D
from matplotlib.typing import RcKeyType

from rths_bringup.findings import contact_heights, tracking_error
from rths_bringup.rundata import Array, RunData

FIGURES: dict[str, str] = {
    'fig5_3_disc': 'Fig. 5.3 – Disc (numerical substructure): centre and angle',
    'fig5_3_disc_path': 'Fig. 5.3 – Path of the disc centre',
    'fig5_4_errors_x': 'Fig. 5.4 – Tracking and reference errors in x',
    'fig5_5_beam': 'Fig. 5.5 – Beam (experimental substructure) and its contact points',
    'fig5_6_interface_wrench': 'Fig. 5.6 – Measured interface wrench',
    'ground_reaction': 'Ground reaction forces at heel and toe',
    'npc_damping': 'NPC smoothed damping force',
    'npc_power_ratio': 'NPC normalised power error',
}

NPC_ARRAYS: dict[str, Literal['damping', 'power_ratio']] = {'npc_damping': 'damping', 'npc_power_ratio': 'power_ratio'}
DPI = 200
SINGLE = (7.2, 4.5)
STACK3 = (7.2, 6.6)
STACK4 = (7.2, 8.4)
GRID2X2 = (7.2, 5.6)
OUTLIER_FACTOR = 6.0  # a run spanning this many times the others' range is scaled out of a panel
MM = 1e3
STYLE: dict[RcKeyType, Any] = {
    'font.size': 9.0,
    'axes.labelsize': 9.0,
    'axes.titlesize': 8.0,
    'xtick.labelsize': 8.0,
    'ytick.labelsize': 8.0,
    'legend.fontsize': 8.0,
    'figure.titlesize': 10.0,
    'axes.grid': True,
    'grid.color': '0.88',
    'grid.linewidth': 0.5,
    'axes.linewidth': 0.6,
    'lines.linewidth': 1.0,
    'axes.axisbelow': True,
    'legend.frameon': False,
    'path.simplify': True,
    'path.simplify_threshold': 0.5,
    'agg.path.chunksize': 20000,
}
T_LABEL = r'$t$ (s)'
NOTE_COLOUR = '0.35'
GROUND_COLOUR = '0.78'


@dataclass
class _Scale:
    """What each run spans in one panel (or one row of panels sharing y), to keep outliers from flattening it."""

    axes: list[Axes]
    unit: str
    spans: dict[str, tuple[float, float]] = field(default_factory=dict)
    keep: list[float] = field(default_factory=list)  # values that must stay in view (the ground)

    def add(self, run: str, *values: Array) -> None:
        """Record the finite range of ``values`` as run ``run``'s."""
        finite = [v[np.isfinite(v)] for v in values]
        finite = [v for v in finite if v.size]
        if not finite:
            return
        lo, hi = min(float(v.min()) for v in finite), max(float(v.max()) for v in finite)
        old = self.spans.get(run)
        self.spans[run] = (lo, hi) if old is None else (min(lo, old[0]), max(hi, old[1]))


def _outliers(spans: dict[str, tuple[float, float]]) -> list[str]:
    """Runs whose range is over OUTLIER_FACTOR times the median range of the other runs with a non-zero range."""
    out = []
    for name, (lo, hi) in spans.items():
        others = [h - l for n, (l, h) in spans.items() if n != name and h > l]
        if others and hi - lo > OUTLIER_FACTOR * float(np.median(others)):
            out.append(name)
    return out


def _number(value: float) -> str:
    """Three significant digits, no exponent, a true minus sign."""
    digits = 0 if value == 0.0 else max(0, 2 - int(np.floor(np.log10(abs(value)))))
    return f'{value:.{digits}f}'.replace('-', '\u2212')


def _apply(scale: _Scale, colours: dict[str, str]) -> None:
    """Scale the panel to the runs that are not outliers and name the outliers above it."""
    outliers = _outliers(scale.spans)
    core = [span for name, span in scale.spans.items() if name not in outliers]
    if not outliers or not core:
        return
    lo = min([s[0] for s in core] + scale.keep)
    hi = max([s[1] for s in core] + scale.keep)
    pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.1
    for ax in scale.axes:
        ax.set_ylim(lo - pad, hi + pad)
    top = scale.axes[-1]
    notes = [f'{name} off scale, {_number(scale.spans[name][0])} to {_number(scale.spans[name][1])} {scale.unit}'
             for name in outliers]
    colour = colours[outliers[0]] if len(outliers) == 1 else NOTE_COLOUR
    top.set_title('; '.join(notes), loc='right', color=colour, fontsize=7.5)


@contextmanager
def _figure(path: Path, fmt: str, size: tuple[float, float], title: str) -> Iterator[Figure]:
    """A fresh figure with the house style, saved to ``path`` and freed on leaving."""
    with mpl.rc_context(STYLE):
        fig = Figure(figsize=size, dpi=DPI, layout='constrained')
        FigureCanvasAgg(fig)
        fig.suptitle(title)
        try:
            yield fig
            fig.savefig(path, format=fmt, dpi=DPI)
        finally:
            fig.clear()


def _stack(fig: Figure, rows: int) -> list[Axes]:
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)
    out = [ax for (ax,) in axes]
    for ax in out[:-1]:
        ax.tick_params(labelbottom=False)
    out[-1].set_xlabel(T_LABEL)
    return out


def _time_axis(axes: Sequence[Axes], runs: Sequence[RunData]) -> None:
    end = max(float(run.t[-1]) for run in runs)
    start = min(float(run.t[0]) for run in runs)
    for ax in axes:
        ax.set_xlim(start, end if end > start else start + 1.0)


def _legend(fig: Figure, runs: Sequence[Line2D], styles: Sequence[Line2D] = ()) -> None:
    """One legend for the figure, below the panels where it hides no data: the runs in rows, then the line styles."""
    ncols = max(min(len(runs), 5), len(styles))
    blank = Line2D([], [], color='none', label=' ')
    rows: list[list[Line2D]] = []
    for group in (list(runs), list(styles)):
        for start in range(0, len(group), ncols):
            row = group[start:start + ncols]
            rows.append(row + [blank] * (ncols - len(row)))
    ordered = [row[c] for c in range(ncols) for row in rows]  # matplotlib fills a legend column by column
    fig.legend(handles=ordered, loc='outside lower center', ncols=ncols, handlelength=2.2, columnspacing=1.6)


def _note(ax: Axes, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha='center', va='center', color=NOTE_COLOUR, fontsize=10)


class _Painter:
    """Colours, line styles and legend entries shared by every figure of one call."""

    def __init__(self, runs: Sequence[RunData], reference: RunData | None) -> None:
        self.runs = list(runs)
        self.reference = reference
        cycle = mpl.color_sequences['tab10']
        self.colours: dict[str, str] = {}
        index = 0
        for run in self.runs:
            if self.is_reference(run):
                self.colours[run.name] = 'black'
            else:
                self.colours[run.name] = mpl.colors.to_hex(cycle[index % len(cycle)])
                index += 1

    def is_reference(self, run: RunData) -> bool:
        """Whether ``run`` is the reference (the same object, or a run of the same name)."""
        return self.reference is not None and (run is self.reference or run.name == self.reference.name)

    def kw(self, run: RunData, **extra: Any) -> dict[str, Any]:  # noqa: ANN401 - matplotlib keywords
        """Keywords of a run's line: its colour, the reference under the others."""
        out: dict[str, Any] = {'color': self.colours[run.name], 'zorder': 1.9 if self.is_reference(run) else 2.0}
        out.update(extra)
        return out

    def handles(self, runs: Sequence[RunData] | None = None) -> list[Line2D]:
        """Legend entries of the runs (every run by default)."""
        return [Line2D([], [], label=run.name, **self.kw(run)) for run in (self.runs if runs is None else runs)]


def _pose_panels(axes: Sequence[Axes], p: _Painter, pose: Callable[[RunData], Array], body: str) -> None:
    """x, y (mm) and φ (rad) of a body's pose over time, one panel each."""
    labels = (rf'$x_{body}$ (mm)', rf'$y_{body}$ (mm)', rf'$\varphi_{body}$ (rad)')
    for i, (factor, unit) in enumerate(((MM, 'mm'), (MM, 'mm'), (1.0, 'rad'))):
        ax = axes[i]
        scale = _Scale([ax], unit)
        for run in p.runs:
            values = pose(run)[:, i] * factor
            ax.plot(run.t, values, **p.kw(run))
            scale.add(run.name, values)
        ax.set_ylabel(labels[i])
        _apply(scale, p.colours)


def _disc(fig: Figure, p: _Painter) -> None:
    axes = _stack(fig, 3)
    _pose_panels(axes, p, lambda run: run.disc, 'N')
    _time_axis(axes, p.runs)
    _legend(fig, p.handles())


def _disc_path(fig: Figure, p: _Painter) -> None:
    ax = fig.subplots()
    for run in p.runs:
        x, y = run.disc[:, 0] * MM, run.disc[:, 1] * MM
        ax.plot(x, y, **p.kw(run))
        ax.plot(x[:1], y[:1], marker='o', ms=4, ls='none', **p.kw(run))
        ax.plot(x[-1:], y[-1:], marker='s', ms=4, ls='none', mfc='white', **p.kw(run))
    ax.set_xlabel(r'$x_N$ (mm)')
    ax.set_ylabel(r'$y_N$ (mm)')
    ax.set_aspect('equal', adjustable='box')
    marks = [Line2D([], [], marker='o', ms=4, ls='none', color=NOTE_COLOUR, label=f'start, t = {p.runs[0].t[0]:g} s'),
             Line2D([], [], marker='s', ms=4, ls='none', mfc='white', color=NOTE_COLOUR, label='end')]
    _legend(fig, p.handles(), marks)


def _errors(fig: Figure, p: _Painter) -> None:
    reference = p.reference
    axes = _stack(fig, 2 if reference is not None else 1)
    track = axes[0]
    scale = _Scale([track], 'mm')
    for run in p.runs:
        values = tracking_error(run, 'x') * MM
        track.plot(run.t, values, **p.kw(run))
        scale.add(run.name, values)
    track.set_ylabel(r'$e_{\mathrm{track},x}$ (mm)')
    track.set_title(r"$e_{\mathrm{track},x} = q_{\mathrm{IP},x} - q'_{\mathrm{IP},x}$", loc='left')
    _apply(scale, p.colours)
    if reference is None:
        track.set_title('no reference run given: $e_{\\mathrm{ref},x}$ not shown', loc='right', color=NOTE_COLOUR)
    else:
        ax = axes[1]
        scale = _Scale([ax], 'mm')
        skipped = []
        for run in p.runs:
            n = min(len(run.t), len(reference.t))
            if not np.allclose(run.t[:n], reference.t[:n], rtol=0.0, atol=1e-9):
                skipped.append(run.name)
                continue
            values = (reference.q_ip[:n, 0] - run.q_ip_actual[:n, 0]) * MM
            ax.plot(run.t[:n], values, **p.kw(run))
            scale.add(run.name, values)
        ax.set_ylabel(r'$e_{\mathrm{ref},x}$ (mm)')
        against = '' if reference.name == 'reference' else f', reference run: {reference.name}'
        definition = r"$e_{\mathrm{ref},x} = q^{\mathrm{ref}}_{\mathrm{IP},x} - q'_{\mathrm{IP},x}$"
        ax.set_title(definition + against, loc='left')
        _apply(scale, p.colours)
        if skipped:
            ax.set_title(f'not sampled like the reference: {", ".join(skipped)}', loc='right', color=NOTE_COLOUR)
    _time_axis(axes, p.runs)
    _legend(fig, p.handles())


def _beam(fig: Figure, p: _Painter) -> None:
    with_params = [run for run in p.runs if run.params is not None]
    axes = _stack(fig, 4 if with_params else 3)
    _pose_panels(axes, p, lambda run: run.beam, 'E')
    if with_params:
        ax = axes[3]
        scale = _Scale([ax], 'mm', keep=[0.0])
        for run in with_params:
            heel, toe = (h * MM for h in contact_heights(run))
            ax.plot(run.t, heel, **p.kw(run))
            ax.plot(run.t, toe, **p.kw(run, ls='--'))
            scale.add(run.name, heel, toe)
        ax.axhline(0.0, color=GROUND_COLOUR, lw=2.4, zorder=1.2, solid_capstyle='butt')
        ax.set_ylabel('contact-point\nheight (mm)')
        missing = [run.name for run in p.runs if run.params is None]
        if missing:
            ax.set_title(f'not drawn, no exp.l (no params.yaml): {", ".join(missing)}', loc='left',
                         color=NOTE_COLOUR)
        _apply(scale, p.colours)
        styles = [Line2D([], [], color=NOTE_COLOUR, label='heel CP1'),
                 Line2D([], [], color=NOTE_COLOUR, ls='--', label='toe CP2'),
                 Line2D([], [], color=GROUND_COLOUR, lw=2.4, label='ground (y = 0)')]
        ax.legend(handles=styles, loc='upper center', ncols=3, frameon=True, framealpha=0.85, edgecolor='none')
    _time_axis(axes, p.runs)
    _legend(fig, p.handles())


def _wrench(fig: Figure, p: _Painter) -> None:
    axes = _stack(fig, 3)
    labels = (r'$F_x$ (N)', r'$F_y$ (N)', r'$M_z$ (N m)')
    units = ('N', 'N', 'N m')
    npc = [run for run in p.runs if run.npc_enabled]
    for i, ax in enumerate(axes):
        scale = _Scale([ax], units[i])
        for run in p.runs:
            ax.plot(run.t, run.f_measured[:, i], **p.kw(run))
            scale.add(run.name, run.f_measured[:, i])
        for run in npc:
            ax.plot(run.t, run.f_npc[:, i], **p.kw(run, ls='--', lw=0.9, zorder=2.1))
            scale.add(run.name, run.f_npc[:, i])
        ax.set_ylabel(labels[i])
        _apply(scale, p.colours)
    styles = [Line2D([], [], color=NOTE_COLOUR, label=r'$F_m$')]
    if npc:
        styles.append(Line2D([], [], color=NOTE_COLOUR, ls='--', label=r'$F_m^{\mathrm{NPC}}$'))
    _time_axis(axes, p.runs)
    _legend(fig, p.handles(), styles)


def _ground(fig: Figure, p: _Painter) -> None:
    grid = fig.subplots(2, 2, sharex=True, sharey='row', squeeze=False)
    engine = fig.get_layout_engine()
    if isinstance(engine, ConstrainedLayoutEngine):
        engine.set(wspace=0.06)  # keeps the columns' end and start ticks (4.0, 0.0) apart
    names = ('heel CP1', 'toe CP2')
    rows = ((1, r'$F_y$ (N), vertical'), (0, r'$F_x$ (N), horizontal'))
    axes: list[Axes] = []
    for r, (component, label) in enumerate(rows):
        row: list[Axes] = [grid[r][0], grid[r][1]]
        scale = _Scale(row, 'N')
        for c, ax in enumerate(row):
            for run in p.runs:
                values = (run.heel if c == 0 else run.toe)[:, component]
                ax.plot(run.t, values, **p.kw(run))
                scale.add(run.name, values)
            if r == 0:
                ax.set_title(names[c], loc='left', fontsize=9.0)
            else:
                ax.set_xlabel(T_LABEL)
            if c == 0:
                ax.set_ylabel(label)
            else:
                ax.tick_params(labelleft=False)
            axes.append(ax)
        _apply(scale, p.colours)
    for ax in axes[:2]:
        ax.tick_params(labelbottom=False)
    _time_axis(axes, p.runs)
    _legend(fig, p.handles())


def _npc_series(p: _Painter, attribute: Literal['damping', 'power_ratio']) -> list[tuple[RunData, Array]]:
    """The runs with NPC enabled that recorded ``attribute``, each with that array."""
    out = []
    for run in p.runs:
        values: Array | None = getattr(run, attribute)
        if run.npc_enabled and values is not None:
            out.append((run, values))
    return out


def _no_npc(fig: Figure) -> None:
    ax = fig.subplots()
    ax.set_axis_off()
    _note(ax, 'no run with NPC')


NpcAttribute = Literal['damping', 'power_ratio']


def _npc_panels(fig: Figure, p: _Painter, attribute: NpcAttribute) -> tuple[list[tuple[RunData, Array]], list[Axes]]:
    """The runs with NPC and their recorded ``attribute``, on three panels; a note alone if there is none."""
    series = _npc_series(p, attribute)
    if not series:
        _no_npc(fig)
        return [], []
    return series, _stack(fig, 3)


def _npc_damping(fig: Figure, p: _Painter) -> None:
    series, axes = _npc_panels(fig, p, 'damping')
    if not series:
        return
    runs = [run for run, _ in series]
    labels = (r'$\tilde F_{d,x}$ (N)', r'$\tilde F_{d,y}$ (N)', r'$\tilde M_{d,z}$ (N m)')
    units = ('N', 'N', 'N m')
    for i, ax in enumerate(axes):
        scale = _Scale([ax], units[i])
        for run, damping in series:
            ax.plot(run.t, damping[:, i], **p.kw(run))
            scale.add(run.name, damping[:, i])
        ax.set_ylabel(labels[i])
        _apply(scale, p.colours)
    _time_axis(axes, runs)
    _legend(fig, p.handles(runs))


def _npc_ratio(fig: Figure, p: _Painter) -> None:
    series, axes = _npc_panels(fig, p, 'power_ratio')
    if not series:
        return
    runs = [run for run, _ in series]
    for i, (ax, dof) in enumerate(zip(axes, ('x', 'y', r'\varphi'), strict=True)):
        for run, ratio in series:
            ax.plot(run.t, ratio[:, i], **p.kw(run, lw=0.8))
        ax.set_ylim(0.0, 1.05)
        ax.set_ylabel(rf'$\tilde P_{{\mathrm{{err}}}}/\tilde P_{{\mathrm{{tot}}}}$, ${dof}$')
    axes[0].set_title(r'$\tilde P_{\mathrm{err}} / \tilde P_{\mathrm{tot}}$ per DoF, dimensionless', loc='left')
    _time_axis(axes, runs)
    _legend(fig, p.handles(runs))


_DRAW: dict[str, tuple[Callable[[Figure, _Painter], None], tuple[float, float]]] = {
    'fig5_3_disc': (_disc, STACK3),
    'fig5_3_disc_path': (_disc_path, SINGLE),
    'fig5_4_errors_x': (_errors, (7.2, 5.4)),
    'fig5_5_beam': (_beam, STACK4),
    'fig5_6_interface_wrench': (_wrench, STACK3),
    'ground_reaction': (_ground, GRID2X2),
    'npc_damping': (_npc_damping, STACK3),
    'npc_power_ratio': (_npc_ratio, STACK3),
}


def plot_runs(runs: Sequence[RunData], out: Path, fmt: Literal['png', 'svg'] = 'png', *,
              reference: RunData | None = None, progress: Callable[[str], None] | None = None) -> list[Path]:
    """Write every figure of FIGURES for ``runs`` into ``out`` (created if missing), in that order; their paths.

    ``reference`` is the run the reference error e_ref is taken against (MODEL.md §10);
    it may be one of ``runs`` (then drawn in black) or not (then used for e_ref only).
    ``progress`` is told each file as it is written.
    """
    if fmt not in ('png', 'svg'):
        raise ValueError(f"format {fmt!r}: 'png' or 'svg'")
    if not runs:
        raise ValueError('no runs to plot')
    if any(len(run.t) < 2 for run in runs):
        raise ValueError('every run needs at least two samples')
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    painter = _Painter(runs, reference)
    paths = []
    for index, (stem, title) in enumerate(FIGURES.items(), start=1):
        draw, size = _DRAW[stem]
        path = out / f'{stem}.{fmt}'
        if stem == 'fig5_5_beam' and not any(run.params is not None for run in runs):
            size = STACK3
        npc = NPC_ARRAYS.get(stem)
        if npc is not None and not _npc_series(painter, npc):
            size = SINGLE  # the note 'no run with NPC'
        with _figure(path, fmt, size, title) as fig:
            draw(fig, painter)
        paths.append(path)
        if progress is not None:
            progress(f'{path} ({index}/{len(FIGURES)})')
    return paths
