"""The ``rths ilc`` command: iterative learning control over repeated trials (docs/MODEL.md §14, docs/COMPENSATION.md).

Each trial is a run folder of its own (``trial_01`` … in trial order, each with its bag), run in
process with ``compensation.method=ilc`` and the correction learned from the trial before
(``corrections/trial_NN.npy``, `rths_comp.ilc.learned`); ``reference`` is the run through the
ideal transfer system without delay and without NPC, which fidelity is measured against. ``ilc.csv`` and ``ilc.md``
hold the error per trial, ``ilc.png`` draws it.
"""

from __future__ import annotations

import csv
import math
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
from rths_common.params import DOFS, Parameters
from rths_comp.compensation import comp_constants
from rths_comp.ilc import identified_lag, lag_delay, learned, save_correction

COLUMNS = ('trial', 'peak_dev_y_mm', 'peak_e_track_x_mm', 'peak_e_track_y_mm', 'peak_e_track_phi_mrad',
           'rms_e_track_x_mm', 'rms_e_track_y_mm', 'rms_e_track_phi_mrad')
"""The table's columns: the disc's peak y deviation from the reference first (fidelity), the tracking error beside."""


def trial_names(trials: int) -> list[str]:
    """``trial_01`` … ``trial_10``: zero-padded so that the folders sort in trial order."""
    width = max(2, len(str(trials)))
    return [f'trial_{k:0{width}d}' for k in range(1, trials + 1)]


def errors_of(run: RunData, reference: RunData) -> dict[str, float]:
    """The trial's row of the table: peak |y_N − y_N,ref|, peak and RMS e_track = q_IP − q'_IP per DoF."""
    e = run.q_ip - run.q_ip_actual
    n = min(len(run.disc), len(reference.disc))
    row = {'peak_dev_y_mm': 1e3 * float(np.max(np.abs(run.disc[:n, 1] - reference.disc[:n, 1])))}
    for i, dof in enumerate(DOFS):
        unit, scale = ('mrad', 1e3) if dof == 'phi' else ('mm', 1e3)
        row[f'peak_e_track_{dof}_{unit}'] = scale * float(np.max(np.abs(e[:, i])))
        row[f'rms_e_track_{dof}_{unit}'] = scale * math.sqrt(float(np.mean(e[:, i] ** 2)))
    return row


def next_correction(params: Parameters, e: np.ndarray, last: np.ndarray) -> np.ndarray:
    """u_{k+1} per DoF from trial k's tracking error e = q_IP − q'_IP (rows per exchange; `rths_comp.ilc.learned`)."""
    c, t_x = params.compensation, params.run.dt_exchange
    alpha = min(1.0, 2.0 * math.pi * c.ilc_q_bandwidth * t_x)
    columns = []
    for i in range(3):  # L's weights are the nominal inverse's (compensation.model.*), whatever the base
        weights = comp_constants('inverse', c.model_f_n[i], c.model_zeta[i], c.model_delay[i], c.bandwidth[i],
                                 c.lead_time[i], c.lead_order, c.ats_window, c.ats_warmup, c.ats_regularization,
                                 c.ats_a0_min, c.ats_a0_max, c.ats_a1_max, c.ats_a2_max, t_x, i == 2)
        columns.append(learned([float(v) for v in last[:, i]], [float(v) for v in e[:, i]], c.ilc_gain[i],
                               weights[1], weights[2], alpha, c.ilc_bound[i]))
    return np.array(columns, dtype=np.float64).T


def identified(params: Parameters, command: np.ndarray, measured: np.ndarray) -> dict[str, str]:
    """The next trial's compensation.model.* (and lead.time with the lead base) from this trial's c and q'_IP.

    Per DoF the lag fitted to the command and the motion (`rths_comp.ilc.identified_lag`, rows per
    exchange); a DoF that did not tell keeps its values.
    """
    c = params.compensation
    f_n, zeta, delay = list(c.model_f_n), list(c.model_zeta), list(c.model_delay)
    for i in range(3):
        fit = identified_lag(command[:, i], measured[:, i], params.run.dt_exchange)
        if fit is not None:
            f_n[i], zeta[i], delay[i] = fit
    changes = {'compensation.model.f_n': repr(f_n), 'compensation.model.zeta': repr(zeta),
               'compensation.model.delay': repr(delay)}
    if c.ilc_base == 'lead':
        changes['compensation.lead.time'] = repr([lag_delay(*m) for m in zip(f_n, zeta, delay, strict=True)])
    return changes


def write_table(out: Path, rows: list[dict[str, float]]) -> None:
    """ilc.csv (every column) and ilc.md (the same, for reading)."""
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
    params, files = resolve_parameters(scenario, params_files, (*overrides, 'compensation.method=ilc'), config_dir)
    try:
        reference_params = with_overrides(params, **{'transfer.mode': 'ideal', 'transfer.delay': '0',
                                                     'npc.enabled': 'false', 'compensation.method': 'none'})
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
