"""The figures' house style and the tools every figure draws with: one painter per call, scales that keep outliers out.

Every figure is drawn with matplotlib's object API on its own ``Figure`` (rendered by Agg for
PNG, by the SVG backend for SVG; pyplot and its global figure state are never used), saved and
freed. A run whose range in a panel is many times that of the others (the unstable no_npc run
against the stable ones) would flatten them into a line: such a panel is scaled to the other
runs, and every panel it leaves names it, with its range there, above the panel.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.typing import RcKeyType

from rths_analysis.rundata import Array, RunData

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
class Scale:
    """What each run spans in one panel (or one row of panels sharing y), to keep outliers from flattening it."""

    axes: list[Axes]
    unit: str
    spans: dict[str, tuple[float, float]] = field(default_factory=dict)
    keep: list[float] = field(default_factory=list)  # values that must stay in view (the ground)
    panel_spans: dict[int, dict[str, tuple[float, float]]] = field(default_factory=dict)
    """Each run's range in each panel (by index into ``axes``), for the note of every panel it leaves."""

    def add(self, run: str, *values: Array, panel: int = 0) -> None:
        """Record the finite range of ``values`` as run ``run``'s, drawn in panel ``panel`` of ``axes``."""
        finite = [v[np.isfinite(v)] for v in values]
        finite = [v for v in finite if v.size]
        if not finite:
            return
        lo, hi = min(float(v.min()) for v in finite), max(float(v.max()) for v in finite)
        for spans in (self.spans, self.panel_spans.setdefault(panel, {})):
            old = spans.get(run)
            spans[run] = (lo, hi) if old is None else (min(lo, old[0]), max(hi, old[1]))


def outlier_runs(spans: dict[str, tuple[float, float]]) -> list[str]:
    """Runs whose range is over OUTLIER_FACTOR times the median range of the other runs with a non-zero range."""
    out = []
    for name, (lo, hi) in spans.items():
        others = [h - l for n, (l, h) in spans.items() if n != name and h > l]
        if others and hi - lo > OUTLIER_FACTOR * float(np.median(others)):
            out.append(name)
    return out


def number(value: float) -> str:
    """Three significant digits, no exponent, a true minus sign."""
    digits = 0 if value == 0.0 else max(0, 2 - math.floor(math.log10(abs(value))))
    return f'{value:.{digits}f}'.replace('-', '\u2212')


def apply_scale(scale: Scale, colours: dict[str, str]) -> None:
    """Scale the panel to the runs that are not outliers and name the outliers above it."""
    outliers = outlier_runs(scale.spans)
    core = [span for name, span in scale.spans.items() if name not in outliers]
    if not outliers or not core:
        return
    lo = min([s[0] for s in core] + scale.keep)
    hi = max([s[1] for s in core] + scale.keep)
    pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.1
    low, high = lo - pad, hi + pad
    for index, ax in enumerate(scale.axes):
        ax.set_ylim(low, high)
        spans = scale.panel_spans.get(index, {})
        clipped = [name for name in outliers if name in spans and (spans[name][0] < low or spans[name][1] > high)]
        if not clipped:
            continue
        notes = [f'{name} off scale, {number(spans[name][0])} to {number(spans[name][1])} {scale.unit}'
                 for name in clipped]
        colour = colours[clipped[0]] if len(clipped) == 1 else NOTE_COLOUR
        ax.set_title('; '.join(notes), loc='right', color=colour, fontsize=7.5)


def off_scale_notes(ax: Axes) -> str:
    """The off-scale note above a panel ('' if it has none)."""
    return ax.get_title(loc='right') if 'off scale' in ax.get_title(loc='right') else ''


@contextmanager
def figure(path: Path, fmt: str, size: tuple[float, float], title: str) -> Iterator[Figure]:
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


def stack(fig: Figure, rows: int) -> list[Axes]:
    """``rows`` panels one above the other sharing the time axis, labelled on the lowest only."""
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)
    out = [ax for (ax,) in axes]
    for ax in out[:-1]:
        ax.tick_params(labelbottom=False)
    out[-1].set_xlabel(T_LABEL)
    return out


def time_axis(axes: Sequence[Axes], runs: Sequence[RunData]) -> None:
    """Every panel over the time the runs span together."""
    end = max(float(run.t[-1]) for run in runs)
    start = min(float(run.t[0]) for run in runs)
    for ax in axes:
        ax.set_xlim(start, end if end > start else start + 1.0)


def legend(fig: Figure, runs: Sequence[Line2D], styles: Sequence[Line2D] = ()) -> None:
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


def note(ax: Axes, text: str) -> None:
    """A grey note in the middle of an empty panel: what the figure would show and why it does not."""
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha='center', va='center', color=NOTE_COLOUR, fontsize=10)


class Painter:
    """Colours, line styles and legend entries shared by every figure of one call."""

    def __init__(self, runs: Sequence[RunData], reference: RunData | None,
                 references: dict[str, RunData] | None = None,
                 notes: Mapping[tuple[str, str], str] | None = None) -> None:
        self.runs = list(runs)
        self.reference = reference
        self.references = dict(references or {})
        """Each run's own reference for the deviation figure, by run name."""
        self.notes = dict(notes or {})
        """By (run, reference) name: what a figure comparing the two must say (a reference of another plant)."""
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
        """Keywords of a run's line: its colour; the reference dashed and on top, where it would be hidden."""
        out: dict[str, Any] = {'color': self.colours[run.name], 'zorder': 2.0}
        if self.is_reference(run):
            out.update(ls=(0, (4, 2)), lw=0.9, zorder=2.6)
        out.update(extra)
        return out

    def notes_of(self, pairs: Sequence[tuple[RunData, RunData]]) -> list[str]:
        """The notes of these (run, reference) pairs, each once, in order."""
        found = (self.notes.get((run.name, ref.name)) for run, ref in pairs)
        return list(dict.fromkeys(f'{run.name}: {text}' for (run, _), text in zip(pairs, found, strict=True) if text))

    def handles(self, runs: Sequence[RunData] | None = None) -> list[Line2D]:
        """Legend entries of the runs (every run by default)."""
        return [Line2D([], [], label=run.name, **self.kw(run)) for run in (self.runs if runs is None else runs)]


def pose_panels(axes: Sequence[Axes], p: Painter, pose: Callable[[RunData], Array], body: str) -> None:
    """x, y (mm) and φ (rad) of a body's pose over time, one panel each."""
    labels = (rf'$x_{body}$ (mm)', rf'$y_{body}$ (mm)', rf'$\varphi_{body}$ (rad)')
    for i, (factor, unit) in enumerate(((MM, 'mm'), (MM, 'mm'), (1.0, 'rad'))):
        ax = axes[i]
        scale = Scale([ax], unit)
        for run in p.runs:
            values = pose(run)[:, i] * factor
            ax.plot(run.t, values, **p.kw(run))
            scale.add(run.name, values)
        ax.set_ylabel(labels[i])
        apply_scale(scale, p.colours)


DEVIATION_FLOOR = 1e-4
"""Lowest value of the deviation figures' log axes (mm, mrad): 0.1 µm, below which a deviation is rounding."""
