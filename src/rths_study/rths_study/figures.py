"""A sweep's figures: the stability map over two parameters, and the distributions of a Monte Carlo."""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib as mpl

mpl.use('Agg')
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.patches import Rectangle
from matplotlib.ticker import FuncFormatter, MaxNLocator

from rths_study.measures import Row

MAP_MEASURE = 'deviation_y'
"""The heat map's colour by default: the disc's peak vertical deviation from its reference (m; drawn in mm)."""
DISTRIBUTED = ('deviation_y', 'nrms_ref_x', 'nrms_ref_y', 'nrms_track_x', 'delay_ms_x', 'npc_energy_y')
"""The measures a Monte Carlo's distribution figure shows."""
DPI = 110
MIN_WIDTH = 8.0
"""Inches: at DPI, every figure is at least 880 px wide, legible beside the report's others."""
MAX_WIDTH = 14.0
"""Inches: a map of many columns stays within a page."""
TITLE_CHARS = 95
"""Characters per title line at 9 pt over MIN_WIDTH: a longer title wraps rather than leaving the figure."""
KEY = 'black with a red x: diverged; hatched grey: its reference run diverged'


def unit(measure: str) -> str:
    """The unit of a sweep's measure as stored (docs/ANALYSIS.md): SI, ms, J, % or 1."""
    dof = measure.rsplit('_', 1)[-1]
    if measure.startswith(('deviation_', 'peak_track_', 'rms_track_', 'peak_ref_', 'rms_ref_')):
        return 'rad' if dof == 'phi' else 'm'
    if measure.startswith(('delay_ms', 'fei_delay_ms', 'J1_')):
        return 'ms'
    if measure.startswith('npc_energy'):
        return 'J'
    if measure.startswith('fei_phase'):
        return 'rad'
    if measure.startswith('J'):
        return '%'
    return '1'


def shown_unit(measure: str) -> tuple[str, float]:
    """The unit a figure draws ``measure`` in and the factor from the stored one: lengths in mm, angles in mrad.

    The reports' one unit per quantity (rths_analysis.report); the sweep's table stays SI.
    """
    stored = unit(measure)
    if stored in ('m', 'rad') and not measure.startswith('fei_phase'):
        return {'m': 'mm', 'rad': 'mrad'}[stored], 1e3
    return stored, 1.0


def label(measure: str) -> str:
    """A measure with the unit it is drawn in: 'deviation_y (mm)'; a dimensionless one bare."""
    shown, _ = shown_unit(measure)
    return measure if shown == '1' else f'{measure} ({shown})'


def _plain(value: float, leading: tuple[int, ...] = tuple(range(1, 10))) -> str:
    """A log axis's tick as a plain number, if its leading digit is one of ``leading`` ('' otherwise)."""
    if value <= 0 or not math.isfinite(value):
        return ''
    digit = value / 10 ** math.floor(math.log10(value) + 1e-9)
    return f'{value:.3g}' if any(abs(digit - d) < 1e-6 * d for d in leading) else ''


def _title(text: str) -> str:
    return textwrap.fill(text, TITLE_CHARS)


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def _sorted_values(values: list[str]) -> list[str]:
    unique = list(dict.fromkeys(values))
    if all(_number(v) is not None for v in unique):
        return sorted(unique, key=float)
    return unique


def stability_map(rows: list[Row], x_key: str, y_key: str, path: Path, measure: str = MAP_MEASURE,
                  title: str = '') -> Path:
    """Heat map of ``measure`` over two varied parameters (lengths in mm, angles in mrad), diverged cells black.

    A diverged cell has a red cross.

    A stable cell whose reference run diverged (docs/MODEL.md §12: even the ideal loop diverges at exchange
    periods near a millisecond) has no reference measure: hatched grey.

    With a Monte Carlo inside each cell, the colour is the median and a cell counts as diverged
    when any of its runs did (its fraction is written in it).
    """
    xs = _sorted_values([r['overrides'][x_key] for r in rows])
    ys = _sorted_values([r['overrides'][y_key] for r in rows])
    values = np.full((len(ys), len(xs)), np.nan)
    diverged = np.zeros((len(ys), len(xs)))
    counts = np.zeros((len(ys), len(xs)))
    no_reference = np.zeros((len(ys), len(xs)))
    cells: dict[tuple[int, int], list[float]] = {}
    for row in rows:
        i, j = ys.index(row['overrides'][y_key]), xs.index(row['overrides'][x_key])
        counts[i, j] += 1
        if row['verdict'] != 'stable':  # diverged, or failed to start
            diverged[i, j] += 1
        elif row.get('reference_diverged'):
            no_reference[i, j] += 1
        value = row.get(measure)
        if isinstance(value, int | float) and math.isfinite(value):
            cells.setdefault((i, j), []).append(float(value))
    for (i, j), found in cells.items():
        if not diverged[i, j]:
            values[i, j] = float(np.median(found))
    _, scale = shown_unit(measure)
    values *= scale
    width = min(MAX_WIDTH, max(MIN_WIDTH, 2.5 + 0.6 * len(xs)))
    fig, ax = plt.subplots(figsize=(width, max(4.5, 2.0 + 0.45 * len(ys))), constrained_layout=True)
    positive = values[np.isfinite(values) & (values > 0)]
    norm = LogNorm(vmin=positive.min(), vmax=max(positive.max(), positive.min() * 1.0001)) if positive.size else None
    image = ax.imshow(np.ma.masked_invalid(values), origin='lower', aspect='auto', cmap='viridis', norm=norm)
    bar = fig.colorbar(image, ax=ax, label=label(measure))
    if norm is not None:  # plain numbers (0.6, not 6 × 10⁻¹), as many minor ones named as fit
        bar.ax.yaxis.set_major_formatter(FuncFormatter(lambda value, _position: _plain(value)))
        decades = math.log10(positive.max() / positive.min()) if positive.min() > 0 else math.inf
        named = (1, 2, 3, 4, 5, 6, 7, 8, 9) if decades < 1 else (2, 5) if decades < 3 else ()
        bar.ax.yaxis.set_minor_formatter(FuncFormatter(lambda value, _position: _plain(value, named)))
    for i in range(len(ys)):
        for j in range(len(xs)):
            if no_reference[i, j] and not diverged[i, j]:
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, facecolor='lightgrey', hatch='//',
                                       edgecolor='grey'))
                ax.text(j, i, 'ref.\ndiverged', ha='center', va='center', fontsize=7)
            if diverged[i, j]:
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, color='black'))
                ax.plot([j], [i], marker='x', color='red', markersize=10, mew=2)
                if counts[i, j] > 1:
                    ax.text(j, i - 0.3, f'{diverged[i, j]:.0f}/{counts[i, j]:.0f}', color='white', ha='center',
                            fontsize=7)
    ax.set_xticks(range(len(xs)), xs, rotation=45 if len(xs) > 8 else 0, ha='right' if len(xs) > 8 else 'center')
    ax.set_yticks(range(len(ys)), ys)
    ax.set_xlabel(x_key)
    ax.set_ylabel(y_key)
    fig.suptitle(_title(title or f'stability map: {measure}'), fontsize=10)
    ax.set_title(_title(KEY), fontsize=8, color='0.3')
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def distributions(rows: list[Row], path: Path, measures: tuple[str, ...] = DISTRIBUTED, title: str = '') -> Path:
    """Histograms of the measures over the stable runs of a Monte Carlo, and how many diverged."""
    stable = [r for r in rows if r['verdict'] == 'stable']
    fig, axes = plt.subplots(2, math.ceil(len(measures) / 2), figsize=(10, 5.5), constrained_layout=True)
    for ax, measure in zip(np.ravel(axes), measures, strict=False):
        _, scale = shown_unit(measure)
        data: list[Any] = [scale * r[measure] for r in stable if isinstance(r.get(measure), int | float)
                           and math.isfinite(r[measure])]
        ax.hist(data, bins=max(5, min(30, len(data) // 2 or 1)), color='tab:blue', alpha=0.8)
        ax.set_xlabel(label(measure))
        ax.set_ylabel('runs')
        ax.xaxis.set_major_locator(MaxNLocator(4))
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.ticklabel_format(axis='x', style='sci', scilimits=(-2, 3))
    for ax in np.ravel(axes)[len(measures):]:  # fewer measures than panels (a sweep without criteria): blank
        ax.set_axis_off()
    fig.suptitle(_title(title or f'{len(stable)} of {len(rows)} runs stable'), fontsize=10)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


Series = Sequence[tuple[str, bool, list[Row]]]
"""Per compensation method and NPC on (True) or off: its runs."""
COMPENSATION_MEASURES = ('deviation_y', 'peak_track_y')


def compensation_figure(nominal: Series, perturbed: Series, path: Path, title: str = '') -> Path:
    """Per method and NPC: peak y deviation and tracking error of each stable run; how many diverged or stopped."""
    fig, axes = plt.subplots(1, len(COMPENSATION_MEASURES), figsize=(MAX_WIDTH * 0.8, 4.8), constrained_layout=True)
    methods = list(dict.fromkeys(method for method, _, _ in perturbed))
    colours = {True: 'tab:blue', False: 'tab:orange'}
    for ax, measure in zip(axes, COMPENSATION_MEASURES, strict=True):
        _, scale = shown_unit(measure)
        for runs, marker in ((perturbed, 'o'), (nominal, 'D')):
            for method, npc, rows in runs:
                values = [scale * r[measure] for r in rows if r['verdict'] == 'stable'
                          and isinstance(r.get(measure), float) and math.isfinite(r[measure])]
                x = methods.index(method) + (-0.17 if npc else 0.17)
                jitter = np.linspace(-0.06, 0.06, len(values)) if marker == 'o' else np.zeros(len(values))
                ax.scatter(x + jitter, values, s=14 if marker == 'o' else 36, marker=marker, alpha=0.7 if
                           marker == 'o' else 1.0, color=colours[npc] if marker == 'o' else 'black', zorder=3,
                           label=(f'{"with" if npc else "without"} NPC' if marker == 'o' else
                                  ('nominal actuator' if npc else None)) if method == methods[0] else None)
                lost = len(rows) - len(values)
                if lost and marker == 'o':  # a platform's run can stop too: a leg commanded past its stroke
                    ended = [(sum(r['verdict'] == v for r in rows), v) for v in ('diverged', 'stopped')]
                    said = '\n'.join(f'{n}/{len(rows)} {v}' for n, v in ended if n) or f'{lost}/{len(rows)}\nlost'
                    ax.annotate(said, (x, 1.0), xycoords=('data', 'axes fraction'), ha='center', va='bottom',
                                fontsize=8, color='tab:red')
                elif lost:  # the nominal actuator's run diverged: a red cross on the axis
                    ax.scatter([x], [0.02], marker='x', s=50, color='tab:red', transform=ax.get_xaxis_transform(),
                               zorder=3, clip_on=False)
        ax.set_yscale('log')
        ax.set_xticks(range(len(methods)), methods)
        ax.set_xlim(-0.6, len(methods) - 0.4)
        ax.set_ylabel({'deviation_y': 'peak y deviation (mm)', 'peak_track_y': 'peak e_track,y (mm)'}.get(
            measure, label(measure)))
        ax.set_title({'deviation_y': "disc's peak y deviation from its reference (fidelity)",
                      'peak_track_y': 'peak y tracking error q_IP − q\'_IP'}.get(measure, measure), fontsize=9,
                     pad=26)
        ax.grid(True, axis='y', which='both', alpha=0.3)
    axes[0].legend(loc='lower left', fontsize=8)
    if title:
        fig.suptitle(_title(title), fontsize=10)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


ILC_SHOWN = (('peak_dev_y_mm', 'peak |y_N − y_N,ref|'), ('peak_e_track_y_mm', 'peak |e_track,y|'),
             ('rms_e_track_y_mm', 'RMS e_track,y'))


def ilc_figure(series: dict[bool, list[dict[str, Any]]], path: Path) -> Path:
    """ILC's error per trial, with NPC and without (one panel each), log scale; a diverged trial marked red."""
    fig, axes = plt.subplots(1, 2, figsize=(MIN_WIDTH * 1.2, 4.0), constrained_layout=True, sharey=True)
    count = max(int(r['trial']) for rows in series.values() for r in rows)
    for ax, npc in zip(axes, (True, False), strict=True):
        rows = series[npc]
        trials = [int(r['trial']) for r in rows]
        for key, text in ILC_SHOWN:
            ax.semilogy(trials, [r[key] for r in rows], marker='o', label=text)
        for r in rows:
            if r['diverged']:
                ax.scatter([r['trial']], [r['peak_dev_y_mm']], marker='x', s=80, color='tab:red', zorder=3)
                ax.annotate('diverged', (r['trial'], r['peak_dev_y_mm']), xytext=(0, 8), textcoords='offset points',
                            ha='center', va='bottom', color='tab:red', fontsize=8)
        ax.set_title(f'ILC {"with" if npc else "without"} NPC', fontsize=10)
        ax.set_xlabel('trial')
        ax.set_xticks(range(1, count + 1))
        ax.set_xlim(0.5, count + 0.5)
        ax.margins(y=0.15)
        ax.grid(True, which='both', alpha=0.3)
    axes[0].set_ylabel('mm')
    axes[0].legend(fontsize=8)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path
