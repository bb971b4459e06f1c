"""The ``rths ilc`` command: iterative learning control over repeated trials (docs/MODEL.md §14, docs/COMPENSATION.md).

Each trial is a run folder of its own (``trial_01`` … in trial order, each with its bag), run in
process with ``compensation.method=ilc`` and the correction learned from the trial before
(``corrections/trial_NN.npy``, `rths_comp.ilc.learned`); ``reference`` is the run through the
ideal transfer system without delay and without NPC, which fidelity is measured against. ``ilc.csv`` and ``ilc.md``
hold the error per trial, ``ilc.png`` draws it.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import click
import numpy as np

from rths_analysis.rundata import RunData, load_run
from rths_bringup.cli_options import UsageFailure, exit_status, parameter_options, resolve_parameters
from rths_bringup.cli_runs import simulate_one
from rths_bringup.progress import console
from rths_common import jobs
from rths_common.errors import JobFolderError, ParameterError
from rths_common.paramfiles import with_overrides
from rths_comp.ilc import save_correction


def trial_names(trials: int) -> list[str]:
    """``trial_01`` … ``trial_10``: zero-padded so that the folders sort in trial order."""
    width = max(2, len(str(trials)))
    return [f'trial_{k:0{width}d}' for k in range(1, trials + 1)]


def errors_of(run: RunData, reference: RunData) -> dict[str, float]:
    """The trial's row of the table (`rths_study.ilc_trials.trial_errors`, which the report's ILC trials use too)."""
    from rths_study.ilc_trials import trial_errors  # noqa: PLC0415 - numba loads slowly: only where ilc runs

    return trial_errors(run.q_ip, run.q_ip_actual, run.disc[:, 1], reference.disc[:, 1])


def write_table(out: Path, rows: list[dict[str, float]]) -> None:
    """ilc.csv (every column) and ilc.md (the same, for reading)."""
    from rths_study.ilc_trials import COLUMNS  # noqa: PLC0415 - numba loads slowly: only where ilc runs

    with (out / 'ilc.csv').open('w', newline='', encoding='utf-8') as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    lines = ['| ' + ' | '.join(COLUMNS) + ' |', '|' + '---|' * len(COLUMNS)]
    lines += ['| ' + ' | '.join(f'{row[c]:.4g}' if c != 'trial' else str(int(row[c])) for c in COLUMNS) + ' |'
              for row in rows]
    lines += ['', "The last trial's tracking error in % of the first's: " + ', '.join(
        f'{what} {dof} {ratio(rows, f"{what}_e_track_{dof}_mm")}' for what in ('peak', 'rms') for dof in ('y', 'x'))
        + '.']
    (out / 'ilc.md').write_text('# ILC, error per trial\n\n' + '\n'.join(lines) + '\n', encoding='utf-8')


def ratio(rows: list[dict[str, float]], key: str) -> str:
    """The last row's ``key`` in % of the first's ('-' where the first is 0)."""
    first, last = rows[0][key], rows[-1][key]
    return f'{100 * last / first:.1f} %' if first else '-'


def draw(out: Path, rows: list[dict[str, float]]) -> None:
    """ilc.png: the peak y deviation and the peak and RMS y tracking error per trial, log scale."""
    from matplotlib.figure import Figure  # noqa: PLC0415 - only this command draws

    trials = [int(r['trial']) for r in rows]
    figure = Figure(figsize=(6.4, 4.0))
    ax = figure.subplots()
    for key, label in (('peak_dev_y_mm', 'peak |y_N − y_N,ref|'), ('peak_e_track_y_mm', 'peak |e_track,y|'),
                       ('rms_e_track_y_mm', 'RMS e_track,y')):
        ax.semilogy(trials, [r[key] for r in rows], marker='o', label=label)
    ax.set_xlabel('trial')
    ax.set_ylabel('mm')
    ax.set_xticks(trials)
    ax.grid(True, which='both', alpha=0.3)
    ax.legend()
    figure.tight_layout()
    figure.savefig(out / 'ilc.png', dpi=120)


@click.command()
@parameter_options
@click.option('--trials', type=click.IntRange(min=1), default=10, show_default=True, help='trials of the excitation')
@click.option('--out', '-o', required=True, type=click.Path(path_type=Path, file_okay=False),
              help='folder of the series: reference/, trial_01/ …, corrections/, ilc.csv, ilc.md, ilc.png')
@click.option('--overwrite', is_flag=True, help='replace an earlier ILC series in --out (never another folder)')
def ilc(scenario: str | None, params_files: tuple[Path, ...], overrides: tuple[str, ...], config_dir: Path | None,
        trials: int, out: Path, overwrite: bool) -> None:
    """Iterative learning control: repeated trials, each a run folder, the correction learned from the last."""
    from rths_study.ilc_trials import identified, next_correction  # noqa: PLC0415 - numba: only where ilc runs
    from rths_study.sweep import reference_of  # noqa: PLC0415

    params, files = resolve_parameters(scenario, params_files, (*overrides, 'compensation.method=ilc'), config_dir)
    try:
        reference_params = reference_of(params)  # the ideal Cartesian loop without NPC, as a sweep's
    except ParameterError as err:
        raise UsageFailure(str(err)) from err
    try:
        job = jobs.claim(out, 'ilc', 'rths ilc', overwrite)
    except JobFolderError as err:
        raise UsageFailure(str(err)) from err
    name = scenario or 'paper'
    with job.stopping():
        done = simulate_one(reference_params, files, f'{name} reference', list(overrides), out / 'reference', 'mcap',
                            False, quiet=True)
        if not done.finished:
            job.finish(f'the reference run {done.status}: {done.reason}')
            sys.exit(exit_status(done))
        reference = load_run(out / 'reference')
        (out / 'corrections').mkdir(exist_ok=True)
        rows: list[dict[str, float]] = []
        correction = np.zeros((params.run.exchanges, 3))
        path = params.compensation.ilc_correction
        for k, trial in enumerate(trial_names(trials), start=1):
            trial_params = with_overrides(params, **{'compensation.ilc.correction': repr(path)})
            summary = simulate_one(trial_params, files, f'{name} {trial}', list(overrides), out / trial, 'mcap',
                                   False, quiet=True)
            if not summary.finished:
                if rows:
                    write_table(out, rows)
                job.finish(f'{trial} {summary.status}: {summary.reason}')
                sys.exit(exit_status(summary))
            run = load_run(out / trial)
            rows.append({'trial': float(k), **errors_of(run, reference)})
            console.print(f'{trial}: peak y deviation {rows[-1]["peak_dev_y_mm"]:.4f} mm, peak e_track,y '
                          f'{rows[-1]["peak_e_track_y_mm"]:.4f} mm, RMS {rows[-1]["rms_e_track_y_mm"]:.4f} mm',
                          markup=False, highlight=False)
            if k < trials:
                correction = next_correction(trial_params, run.q_ip - run.q_ip_actual, correction)
                if params.compensation.ilc_identify and run.compensated is not None:
                    changes = identified(params, run.compensated, run.q_ip_actual)
                    params = with_overrides(params, **changes)
                    m = params.compensation
                    console.print(f'{trial}: the actuator identified per DoF (x, y, φ): f_n '
                                  f'{", ".join(f"{v:.4g}" for v in m.model_f_n)} Hz, ζ '
                                  f'{", ".join(f"{v:.4g}" for v in m.model_zeta)}, delay '
                                  f'{", ".join(f"{1e3 * v:.4g}" for v in m.model_delay)} ms: the next trial\'s model',
                                  markup=False, highlight=False)
                path = str((out / 'corrections' / f'{trial_names(trials)[k]}.npy').resolve())
                save_correction(Path(path), correction)
        write_table(out, rows)
        draw(out, rows)
        job.finish()
    click.echo(f'ilc: {out / "ilc.md"} and {out / "ilc.png"}', err=True)
