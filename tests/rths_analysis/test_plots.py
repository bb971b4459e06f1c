"""The figures: every file of FIGURES is written, in order, as a valid PNG or SVG, whatever runs are given."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from rths_analysis import plot_style, plots, plots_deviation, plots_forces
from rths_analysis.plots import FIGURES, plot_runs
from rths_analysis.rundata import RunData, load_run
from rths_common.params import Parameters
from tests.support import STUDY, scenario
from tests.support.figures import MIN_WIDTH_PX, checked_figures, labels_on_curves, png_width

N = 2001
DT = 2e-3
PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


def synthetic(name: str, params: Parameters | None, *, wobble: float = 0.0, npc: bool = False,
              samples: int = N) -> RunData:
    """A run shaped like the study's: the disc swings down and back, the beam lands; ``wobble`` adds an oscillation."""
    t = np.arange(samples) * DT
    s = t / t[-1] if samples > 1 else t
    grow = wobble * np.clip(s - 0.5, 0.0, None) * np.sin(2 * np.pi * 6.0 * t)
    disc = np.column_stack([0.03 * s**2, 0.0835 - 0.01 * np.sin(np.pi * s) + grow, np.pi / 8 * (1 - s)])
    q_ip = disc + np.array([0.01 * np.sin(np.pi / 8), -0.01 * np.cos(np.pi / 8), 0.0])
    lag = 0.0 if name.startswith('reference') else 2e-4
    q_ip_actual = q_ip - lag * np.column_stack([np.sin(np.pi * s), np.cos(np.pi * s), s])
    land = np.clip(1.0 - 2.0 * s, 0.0, None)
    beam = np.column_stack([0.0358 + 0.001 * s, 0.01 * land + np.abs(grow), 0.3577 * land])
    load = 50.0 * np.sin(np.pi * s) + 1e3 * grow
    f_measured = np.column_stack([-5.0 * s + 100 * grow, -load, -0.9 * np.sin(np.pi * s)])
    damping = np.column_stack([np.abs(np.sin(20 * t)), 0.5 * np.sin(15 * t), -np.abs(np.sin(9 * t))])
    damping = damping if npc else np.zeros_like(damping)
    ratio = np.abs(np.sin(np.column_stack([7 * t, 11 * t, 13 * t])))
    ratio = ratio if npc else np.zeros_like(ratio)
    heel = np.column_stack([4.0 * (land == 0), np.clip(load, 0.0, None) * 0.7])
    toe = np.column_stack([1.0 * (s > 0.6), np.clip(load, 0.0, None) * 0.3])
    return RunData(name=name, t=t, q_ip=q_ip, q_ip_actual=q_ip_actual, f_measured=f_measured,
                   f_npc=f_measured + damping, disc=disc, beam=beam, heel=heel, toe=toe, damping=damping,
                   power_ratio=ratio, params=params, summary=None, truncated=None)


@pytest.fixture(scope='module')
def study() -> dict[str, RunData]:
    return {'reference': synthetic('reference', scenario('reference')),
            'no_npc': synthetic('no_npc', scenario('no_npc'), wobble=0.02),
            'npc': synthetic('npc', scenario('npc'), npc=True)}


def check_files(paths, out, fmt):
    assert paths == [out / f'{stem}.{fmt}' for stem in FIGURES]
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in paths)
    for path in paths:
        data = path.read_bytes()
        assert len(data) > 10_000, path
        if fmt == 'png':
            assert data.startswith(PNG_MAGIC), path
        else:
            assert b'<svg' in data[:2000], path


def test_figures_are_the_study_s():
    assert list(FIGURES) == ['fig5_3_disc', 'fig5_3_disc_path', 'fig5_4_errors_x', 'fig5_5_beam',
                             'fig5_6_interface_wrench', 'ground_reaction', 'npc_damping', 'npc_power_ratio',
                             'deviation']
    assert all(FIGURES.values())
    assert set(plots.CAPTIONS) == set(FIGURES) and all(plots.CAPTIONS.values())


def test_png(study, tmp_path):
    out = tmp_path / 'nested' / 'figures'  # created, parents included
    told = []
    with checked_figures() as saved:  # every text inside its figure
        paths = plot_runs(list(study.values()), out, 'png', reference=study['reference'], progress=told.append)
    check_files(paths, out, 'png')
    assert saved.paths == paths and all(png_width(path) >= MIN_WIDTH_PX for path in paths)
    assert len(told) == len(FIGURES) and all(str(p) in m for p, m in zip(paths, told, strict=True))


def test_the_figures_drawn_in_groups_are_the_figures_drawn_at_once(study, tmp_path):
    """`rths paper` draws its figures in two processes (rths_bringup.paper_aside.FIGURE_GROUPS): the same files."""
    from rths_bringup.paper_aside import FIGURE_GROUPS

    runs, reference = list(study.values()), study['reference']
    whole = plot_runs(runs, tmp_path / 'whole', 'png', reference=reference)
    grouped = [plot_runs(runs, tmp_path / 'grouped', 'png', reference=reference, stems=g) for g in FIGURE_GROUPS]
    assert sorted(stem for group in FIGURE_GROUPS for stem in group) == sorted(FIGURES)  # each once
    for stems, paths in zip(FIGURE_GROUPS, grouped, strict=True):
        assert paths == [tmp_path / 'grouped' / f'{stem}.png' for stem in FIGURES if stem in stems]  # FIGURES order
    for path in whole:
        assert (tmp_path / 'grouped' / path.name).read_bytes() == path.read_bytes(), path.name
    with pytest.raises(ValueError, match='fig5_7'):
        plot_runs(runs, tmp_path, 'png', stems=['fig5_7'])


def test_svg(study, tmp_path):
    paths = plot_runs(list(study.values()), tmp_path, 'svg', reference=study['reference'])
    check_files(paths, tmp_path, 'svg')


def test_without_npc_the_npc_figures_are_still_written(study, tmp_path):
    runs = [study['reference'], synthetic('bare', None), synthetic('no_npc', scenario('no_npc'), wobble=0.02)]
    assert not any(run.npc_enabled for run in runs)
    paths = plot_runs(runs, tmp_path, 'png')  # no reference: the error figure has the tracking panel only
    check_files(paths, tmp_path, 'png')
    assert (tmp_path / 'npc_damping.png').is_file() and (tmp_path / 'npc_power_ratio.png').is_file()


def test_runs_without_params_or_npc_arrays_and_a_diverged_run(study, tmp_path):
    bare = synthetic('bare', None)
    bare.damping = bare.power_ratio = None
    short = synthetic('diverged', scenario('no_npc'), wobble=0.03, samples=1200)
    paths = plot_runs([bare, short], tmp_path, 'svg', reference=study['reference'])
    check_files(paths, tmp_path, 'svg')


def test_a_reference_outside_the_runs_and_one_run(study, tmp_path):
    paths = plot_runs([study['npc']], tmp_path, reference=study['reference'])
    check_files(paths, tmp_path, 'png')


def test_refuses_what_it_cannot_draw(study, tmp_path):
    with pytest.raises(ValueError, match='format'):
        plot_runs([study['npc']], tmp_path, 'pdf')  # type: ignore[arg-type]
    with pytest.raises(ValueError, match='no runs'):
        plot_runs([], tmp_path)


def test_colours_per_run_and_the_reference_in_black(study):
    painter = plot_style.Painter(list(study.values()), study['reference'])
    assert painter.colours['reference'] == 'black'
    assert len(set(painter.colours.values())) == len(study)


def test_an_outlier_is_scaled_out_of_a_panel_and_zero_lines_do_not_count():
    spans = {'ref': (0.0, 0.0), 'npc': (-1.0, 1.0), 'hd': (-0.5, 0.5), 'no_npc': (-100, 150)}
    assert plot_style.outlier_runs(spans) == ['no_npc']
    assert plot_style.outlier_runs({'ref': (70.0, 83.0), 'no_npc': (65.0, 99.0)}) == []  # three times: drawn whole
    assert plot_style.outlier_runs({'ref': (0.0, 0.0), 'lag': (0.0, 1.0)}) == []


def drawn(draw, painter: plot_style.Painter) -> Figure:
    """One figure drawn as plot_runs draws it, kept in memory to be looked at."""
    fig = Figure(figsize=plot_style.STACK3, layout='constrained')
    FigureCanvasAgg(fig)
    draw(fig, painter)
    fig.canvas.draw()
    return fig


def test_the_reference_is_dashed_and_on_top_where_the_others_would_hide_it(study):
    painter = plot_style.Painter(list(study.values()), study['reference'])
    fig = drawn(plots.draw_disc, painter)
    for ax in fig.axes:
        lines = {line.get_color(): line for line in ax.get_lines()}
        reference = lines['black']
        others = [line for colour, line in lines.items() if colour != 'black']
        assert reference.get_linestyle() == '--'
        assert all(reference.get_zorder() > line.get_zorder() for line in others)
        assert all(line.get_linestyle() == '-' for line in others)


def test_every_panel_a_run_leaves_names_it_with_its_range_there(study):
    wild = synthetic('no_npc', scenario('no_npc'), wobble=0.02)
    wild.heel = wild.heel * 200.0  # far off the others' scale at the heel, both rows
    wild.toe = wild.toe * 200.0
    painter = plot_style.Painter([study['reference'], wild, study['npc']], study['reference'])
    fig = drawn(plots_forces.draw_ground, painter)
    axes = fig.axes[:4]
    for index, ax in enumerate(axes):
        row, column = divmod(index, 2)
        values = (wild.heel if column == 0 else wild.toe)[:, 1 - row]
        low, high = ax.get_ylim()
        assert values.min() < low or values.max() > high  # clipped
        note = plot_style.off_scale_notes(ax)
        assert note.startswith('no_npc off scale, ')
        assert plot_style.number(float(values.max())) in note  # this panel's range, not the row's


def test_the_deviation_figure_shows_each_run_against_its_own_reference(study):
    other = synthetic('reference_b', scenario('reference'), wobble=0.001)
    high = synthetic('high', scenario('high_damping'), wobble=0.004)
    runs = [study['reference'], study['no_npc'], high]
    painter = plot_style.Painter(runs, study['reference'], {'no_npc': study['reference'], 'high': other})
    fig = drawn(plots_deviation.draw_deviation, painter)
    axes = fig.axes[:3]
    for i, ax in enumerate(axes):
        assert ax.get_yscale() == 'log'
        texts = [t.get_text() for t in ax.get_legend().get_texts()]  # the maxima's box
        for run, ref in ((study['no_npc'], study['reference']), (high, other)):
            peak = float(np.max(np.abs(run.disc[:, i] - ref.disc[:, i]))) * 1e3
            assert f'max {plot_style.number(peak)} {"mrad" if i == 2 else "mm"}' in texts
    thresholds = sorted(line.get_ydata()[0] for line in axes[1].get_lines()
                        if line.get_color() == plot_style.GROUND_COLOUR)
    assert thresholds == [1.0, 5.0]  # findings 3 and 5, finding 2 (mm)
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert 'no_npc − reference' in legend and 'high − reference_b' in legend
    assert labels_on_curves(fig) == (5, [])  # three maxima boxes, the two thresholds' labels: on no curve


def test_the_deviation_figures_put_no_label_on_a_curve_or_a_threshold(study_dir, tmp_path):
    """The study's own runs, where the maxima once lay on the 5 mm line and the thresholds' labels on no_npc."""
    real = {name: load_run(study_dir / name) for name in STUDY}
    own = {'no_npc': real['reference'], 'npc': real['reference'], 'high_damping': real['high_damping_reference']}
    runs = [real[name] for name in ('reference', 'no_npc', 'npc', 'high_damping')]
    with checked_figures(labels=True) as saved:
        plot_runs(runs, tmp_path / 'figures', reference=real['reference'], references=own)
        pairs = {name: {'Cartesian twin': (real[name], ref), 'platform, lag': (real[name], ref),
                        'platform, cascade': (real[name], ref)} for name, ref in own.items()}
        plots_deviation.plot_platform_deviation(pairs, tmp_path / 'figures')
    assert [path.stem for path in saved.paths] == [*FIGURES, plots_deviation.PLATFORM_FIGURE]
    assert all(png_width(path) >= MIN_WIDTH_PX for path in saved.paths)
    deviation, platform = tmp_path / 'figures' / 'deviation.png', tmp_path / 'figures' / 'platform_deviation_y.png'
    assert saved.labels[deviation] == 3 + 2 and saved.labels[platform] == 3 + 3  # maxima per panel, thresholds
    assert saved.on_curves[deviation] == [] and saved.on_curves[platform] == []


def test_the_power_ratio_says_what_its_plateaus_mean(study):
    fig = drawn(plots_forces.draw_npc_ratio, plot_style.Painter(list(study.values()), study['reference']))
    note = fig.axes[0].get_title(loc='right')
    assert 'idle' in note and 'saturated' in note
    assert 'idle' in plots.CAPTIONS['npc_power_ratio'] and 'saturated' in plots.CAPTIONS['npc_power_ratio']
