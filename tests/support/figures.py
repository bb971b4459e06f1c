"""What every figure the bench makes must satisfy: its text inside it, at least 800 px wide, labels off the curves.

`checked_figures` wraps matplotlib's ``Figure.savefig`` so that each figure a command saves while it is
active is checked (`check_fits`) before it is written; the tests then read the files' sizes back.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib.image
import numpy as np
from matplotlib.axes import Axes
from matplotlib.axis import Axis
from matplotlib.backend_bases import RendererBase
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.text import Text
from matplotlib.transforms import Bbox

MIN_WIDTH_PX = 800


def _undrawn_tick_labels(fig: Figure) -> set[int]:
    """Tick labels matplotlib keeps but does not draw: those of ticks outside their axis' view."""
    out: set[int] = set()
    for axis in fig.findobj(Axis):
        low, high = sorted(axis.get_view_interval())
        slack = 1e-9 * max(abs(low), abs(high), 1e-300)
        for tick in [*axis.get_major_ticks(), *axis.get_minor_ticks()]:
            loc = tick.get_loc()
            if loc is None or not low - slack <= loc <= high + slack:
                out.update((id(tick.label1), id(tick.label2)))
    return out


def texts(fig: Figure) -> list[Text]:
    """Every text the figure draws: titles, labels, tick labels in view, legends, notes, colour bars."""
    undrawn = _undrawn_tick_labels(fig)
    return [t for t in fig.findobj(Text)
            if t.get_visible() and t.get_text().strip() and id(t) not in undrawn]


def _drawn(fig: Figure) -> RendererBase:
    """Draw ``fig`` as Agg would save it (on a fresh Agg canvas if pyplot closed it); its renderer."""
    if not hasattr(fig.canvas, 'get_renderer'):
        FigureCanvasAgg(fig)
    fig.canvas.draw()
    return fig.canvas.get_renderer()  # type: ignore[attr-defined,no-any-return]


def overflow(fig: Figure) -> list[str]:
    """The texts that extend beyond the figure once it is drawn (as it will be saved), with their extents."""
    renderer = _drawn(fig)  # texts() after the draw: the ticks are those the draw placed
    bounds = fig.bbox
    out = []
    for text in texts(fig):
        box = text.get_window_extent(renderer)
        if box.x0 < bounds.x0 - 1 or box.x1 > bounds.x1 + 1 or box.y0 < bounds.y0 - 1 or box.y1 > bounds.y1 + 1:
            out.append(f'{text.get_text()!r} at {box.bounds} beyond {bounds.bounds}')
    return out


def check_fits(fig: Figure) -> None:
    """No title or label of ``fig`` is cut by its edges."""
    beyond = overflow(fig)
    assert not beyond, '; '.join(beyond)


@dataclass
class Saved:
    """The figures saved within `checked_figures`, in order, the files they went to, and what was found in them.

    ``labels`` and ``on_curves``: per file, how many labels inside its panels were looked at and those that
    cover a line (with ``labels=True``), taken as it was saved: some figures are cleared right after.
    """

    figures: list[Figure] = field(default_factory=list)
    paths: list[Path] = field(default_factory=list)
    labels: dict[Path, int] = field(default_factory=dict)
    on_curves: dict[Path, list[str]] = field(default_factory=dict)


@contextmanager
def checked_figures(labels: bool = False) -> Iterator[Saved]:
    """Every figure saved within: `check_fits` first (and `labels_on_curves` with ``labels``), then saved as asked."""
    saved = Saved()
    original = Figure.savefig

    def savefig(self: Figure, fname: Any, *args: Any, **kwargs: Any) -> None:
        check_fits(self)
        path = Path(fname)
        if labels:
            saved.labels[path], saved.on_curves[path] = labels_on_curves(self)
        saved.figures.append(self)
        saved.paths.append(path)
        original(self, fname, *args, **kwargs)

    Figure.savefig = savefig  # type: ignore[method-assign]
    try:
        yield saved
    finally:
        Figure.savefig = original  # type: ignore[method-assign]


def png_width(path: Path) -> int:
    """A PNG's width in pixels, read back from the file."""
    return int(matplotlib.image.imread(path).shape[1])


def curve_points(ax: Axes, every_px: float = 1.0) -> np.ndarray:
    """Display points along each line of ``ax`` (its segments sampled every ``every_px``), for overlap tests.

    Each segment p→q gives p + (q − p)·linspace(0, 1, n + 1), n = ⌈|q − p|∞ / every_px⌉ within 1 … 4000: built for
    all segments at once (a loop over a full run's 40 000 segments per line took 90 s of a figure test).
    """
    out = []
    for line in ax.get_lines():
        v = line.get_transform().transform_path(line.get_path()).vertices
        a, b = v[:-1], v[1:]
        ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
        p, q = a[ok], b[ok]
        if len(p):
            n = np.clip(np.ceil(np.abs(q - p).max(axis=1) / every_px), 1, 4000).astype(np.int64)
            count = n + 1
            segment = np.repeat(np.arange(len(p)), count)
            j = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
            t = j * (1.0 / n)[segment]  # as linspace: j·step, its last point exactly 1
            t[np.cumsum(count) - 1] = 1.0
            out.append(p[segment] + (q - p)[segment] * t[:, None])
        out.append(v[np.isfinite(v).all(axis=1)])
    return np.vstack(out) if out else np.zeros((0, 2))


def labels_on_curves(fig: Figure) -> tuple[int, list[str]]:
    """Labels inside panels (texts, legends in a panel): how many, and those covering a point of a line there."""
    renderer = _drawn(fig)
    found = []
    count = 0
    for ax in fig.axes:
        points = curve_points(ax)
        boxes: list[tuple[str, Bbox]] = [(t.get_text(), t.get_window_extent(renderer)) for t in ax.texts
                                         if t.get_visible() and t.get_text().strip()]
        legend = ax.get_legend()
        if isinstance(legend, Legend):
            boxes.append((' / '.join(t.get_text() for t in legend.get_texts()), legend.get_window_extent(renderer)))
        count += len(boxes)
        for text, box in boxes:
            inside = ((points[:, 0] > box.x0) & (points[:, 0] < box.x1) & (points[:, 1] > box.y0)
                      & (points[:, 1] < box.y1))
            if inside.any():
                found.append(f'{text!r} covers {int(inside.sum())} points of its panel\'s lines')
    return count, found
