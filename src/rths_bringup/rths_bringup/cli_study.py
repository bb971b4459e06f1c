"""The study commands of ``rths`` (sweep, study, tune; registered in rths_bringup.cli): heavy modules load to run."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

import click

from rths_bringup.errors import RunDirError
from rths_bringup.runs import make_folder
from rths_common import config, jobs
from rths_common.errors import JobFolderError, ParameterError
from rths_common.params import Parameters
from rths_study.errors import SweepIncompleteError, SweepSpecError, SweepStoreError

if TYPE_CHECKING:
    from rths_study.sweep import Outcome


class Refused(click.ClickException):
    """A refused input: printed without a traceback, exit status 2."""

    exit_code = 2


def writable(out: Path) -> None:
    """The output folder made and shown to take a file, or refused naming it and the OS error (nothing made)."""
    try:
        make_folder(out)
    except RunDirError as err:
        raise Refused(str(err)) from err


def base_parameters(scenario: str | None, params_files: tuple[Path, ...], overrides: tuple[str, ...],
                    config_dir: Path | None) -> Parameters:
    """paper.yaml, the scenario overlay, extra files and --set, as every rths command resolves them."""
    try:
        params, _ = config.resolve(config.config_dir(config_dir), scenario, list(params_files), list(overrides))
    except ParameterError as err:
        raise Refused(str(err)) from err
    return params


@contextmanager
def _progress(label: str) -> Iterator[object]:
    """A progress bar on a terminal; nothing elsewhere."""
    if not sys.stderr.isatty():
        yield None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn  # noqa: PLC0415

    with Progress('[progress.description]{task.description}', BarColumn(), MofNCompleteColumn(),
                  TimeRemainingColumn(), transient=False) as bar:
        task = bar.add_task(label, total=None)

        def update(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        yield update


@click.command()
@click.option('--scenario', '-s', help='scenario overlay the sweep starts from (default: paper.yaml alone)')
@click.option('--params-file', 'params_files', multiple=True, type=click.Path(path_type=Path, dir_okay=False),
              help='another ROS 2 parameter file on top (repeatable)')
@click.option('--set', 'overrides', multiple=True, metavar='KEY=VALUE', help='override for every run')
@click.option('--config-dir', type=click.Path(path_type=Path, file_okay=False))
@click.option('--grid', 'grids', multiple=True, metavar='KEY=VALUES',
              help='values of one parameter: v1,v2,... | start:stop:step | lin(a,b,n) | log(a,b,n); a per-DoF '
                   'parameter takes [x,y,phi] or one DoF as KEY.x|y|phi; several --grid make a product')
@click.option('--perturb', 'perturbs', multiple=True, metavar='KEY=DIST',
              help='Monte Carlo: normal(mean,sd) or uniform(low,high), drawn --runs times')
@click.option('--runs', type=int, default=1, show_default=True, help='Monte Carlo runs per grid cell')
@click.option('--seed', type=int, default=0, show_default=True, help='seed of the Monte Carlo draws')
@click.option('--out', '-o', required=True, type=click.Path(path_type=Path, file_okay=False),
              help='sweep folder; a rerun of the same sweep there computes only what is missing')
@click.option('--jobs', '-j', 'jobs_', type=int, help='local processes (default: one per CPU)')
@click.option('--cluster', metavar='tcp://HOST:PORT', help='run on this Dask distributed scheduler instead')
@click.option('--batch', type=int, help='runs per task (default: a quarter of the runs per worker, at most 16)')
@click.option('--overwrite', is_flag=True, help='replace the whole of an earlier sweep in --out (never other files)')
@click.option('--map', 'map_axes', metavar='X,Y', help='the two parameters of the stability map (default: '
              'the first two --grid keys)')
@click.option('--measure', default='deviation_y', show_default=True, help='the stability map\'s colour')
@click.option('--criteria/--no-criteria', default=True, show_default=True,
              help='compute the RTHS benchmark\'s J1-J9, FEI and delay per run (more than half a cell\'s CPU); '
                   'without them the tables lack their columns')
def sweep(scenario: str | None, params_files: tuple[Path, ...], overrides: tuple[str, ...], config_dir: Path | None,
          grids: tuple[str, ...], perturbs: tuple[str, ...], runs: int, seed: int, out: Path, jobs_: int | None,
          cluster: str | None, batch: int | None, overwrite: bool, map_axes: str | None, measure: str,
          criteria: bool) -> None:
    """Many runs of the fast engine over a grid and/or a Monte Carlo: a table, a stability map, distributions."""
    from rths_study.spec import plan as make_plan  # noqa: PLC0415 - numpy and numba load only to run
    from rths_study.sweep import run_sweep  # noqa: PLC0415

    base = base_parameters(scenario, params_files, overrides, config_dir)
    try:
        plan = make_plan(base, list(grids), list(perturbs), seed, runs)
    except SweepSpecError as err:
        raise Refused(str(err)) from err
    keys = [a.key for a in plan.axes]
    axes = [k.strip() for k in map_axes.split(',')] if map_axes else keys[:2]
    if map_axes and (len(axes) != 2 or any(k not in keys for k in axes)):
        raise Refused(f'--map {map_axes}: expected two of the --grid keys ({", ".join(keys) or "none"})')
    if jobs_ is not None and jobs_ < 1:
        raise Refused(f'--jobs {jobs_}: must be at least 1')
    from rths_study.measures import CRITERIA, MEASURES  # noqa: PLC0415

    if measure not in MEASURES:
        raise Refused(f'--measure {measure}: not a measure of a sweep (one of {", ".join(MEASURES)})')
    if measure in CRITERIA and not criteria:
        kept = ', '.join(m for m in MEASURES if m not in CRITERIA)
        raise Refused(f'--measure {measure}: a J-criterion, not computed with --no-criteria (drop --no-criteria, '
                      f'or choose one of {kept})')
    if batch is not None and batch < 1:
        raise Refused(f'--batch {batch}: must be at least 1')
    from rths_study.sweep import check_store  # noqa: PLC0415

    try:
        check_store(out, plan, overwrite, criteria)  # another sweep there: refused before anything is touched
    except SweepStoreError as err:
        raise Refused(str(err)) from err
    job = _claim(out, 'sweep', 'rths sweep', overwrite)
    click.echo(f'sweep: {len(plan.cells)} runs -> {out}{"" if criteria else " (without the J-criteria)"}', err=True)
    with job.stopping():
        with _progress('sweep') as update:
            outcome = run_sweep(plan, out, jobs_, cluster, batch, overwrite, update,  # type: ignore[arg-type]
                                criteria)
        _sweep_figures(outcome, axes, out, measure, criteria)
        partial = _partial(outcome)
        job.finish(partial)
    from rths_study.measures import ended_early  # noqa: PLC0415

    early = ended_early(outcome.rows)
    tables = 'partial tables (results.partial.csv, .json)' if partial else 'tables'
    click.echo(f'{len(outcome.rows)}/{len(plan.cells)} runs done{f"; {early}" if early else " (none diverged)"}; '
               f'{tables} in {out}', err=True)
    if not criteria:
        click.echo('J-criteria not computed (--no-criteria): the tables have no J1-J9, FEI or delay_ms columns',
                   err=True)
    if outcome.interrupted:
        click.echo('interrupted: what is done is kept, run the same command again to complete it', err=True)
        sys.exit(130)
    if not outcome.complete:
        click.echo(f'{outcome.missing} runs missing ({outcome.lost} lost with their worker): run the same '
                   'command again to complete them', err=True)
        sys.exit(1)


def _partial(outcome: Outcome) -> str | None:
    """Why a sweep is partial (None: every cell has its row)."""
    if outcome.complete:
        return None
    return f'{outcome.missing} of {len(outcome.plan.cells)} runs missing' + (' (interrupted)' if outcome.interrupted
                                                                            else '')


def _sweep_figures(outcome: Outcome, axes: list[str], out: Path, measure: str, criteria: bool = True) -> None:
    """The stability map and the distributions; titled partial when runs are missing (named so by the job's end)."""
    from rths_study.figures import DISTRIBUTED, distributions, stability_map  # noqa: PLC0415 - matplotlib
    from rths_study.measures import CRITERIA  # noqa: PLC0415

    rows, total = outcome.rows, len(outcome.plan.cells)
    partial = '' if outcome.complete else f'partial, {len(rows)} of {total} runs: '
    if len(axes) == 2 and rows:
        stability_map(rows, axes[0], axes[1], out / 'stability_map.png', measure,
                      title=f'{partial}stability map: {measure}' if partial else '')
    if outcome.plan.perturb and rows:
        stable = sum(r['verdict'] == 'stable' for r in rows)
        shown = DISTRIBUTED if criteria else tuple(m for m in DISTRIBUTED if m not in CRITERIA)
        distributions(rows, out / 'distributions.png', shown,
                      title=f'{partial}{stable} of {len(rows)} runs stable' if partial else '')


def _runner_options(func: Callable[..., None]) -> Callable[..., None]:
    for option in reversed([
        click.option('--jobs', '-j', 'jobs_', type=int, help='local processes (default: one per CPU)'),
        click.option('--cluster', metavar='tcp://HOST:PORT', help='run on this Dask distributed scheduler instead'),
        click.option('--overwrite', is_flag=True, help='replace the whole of an earlier one in --out instead of '
                     'resuming it (never other files)'),
    ]):
        func = option(func)
    return func


@click.command()
@click.option('--scenario', '-s', default='npc', show_default=True, help='scenario the study starts from')
@click.option('--set', 'overrides', multiple=True, metavar='KEY=VALUE', help='override for every run, '
              'e.g. run.t_stop=1.0')
@click.option('--config-dir', type=click.Path(path_type=Path, file_okay=False))
@click.option('--out', '-o', type=click.Path(path_type=Path, file_okay=False), default=Path('runs/study'),
              show_default=True, help='folder of the sweeps, figures and report (a rerun resumes)')
@click.option('--quick', is_flag=True, help='small grids and 3 plants: a look in seconds, not the report\'s maps')
@click.option('--seed', type=int, default=0, show_default=True, help='seed of the Monte Carlo plants')
@_runner_options
def study(scenario: str, overrides: tuple[str, ...], config_dir: Path | None, out: Path, quick: bool, seed: int,
          jobs_: int | None, cluster: str | None, overwrite: bool) -> None:
    """Stability maps, critical exchange period and delay, per-DoF NPC tuning, Monte Carlo: report.md/.html."""
    from rths_study.study import FULL, QUICK, run_study  # noqa: PLC0415 - numpy, numba, matplotlib
    from rths_study.sweep import Runner  # noqa: PLC0415

    base = base_parameters(scenario, (), overrides, config_dir)
    job = _claim(out, 'study', 'rths study', overwrite)  # an earlier report is gone before the first run
    with job.stopping(), Runner(jobs_, cluster) as runner:
        try:
            md, html = run_study(base, out, runner, QUICK if quick else FULL, seed,
                                 say=lambda text: click.echo(text, err=True))
        except SweepSpecError as err:
            raise Refused(str(err)) from err
        except SweepIncompleteError as err:
            _stopped(job, err)
        except KeyboardInterrupt:  # between sweeps (drawing, tuning's bookkeeping): the same account as within one
            _stopped(job, SweepIncompleteError('interrupted (SIGINT) between sweeps', interrupted=True))
        job.finish()
    click.echo(f'report: {md} and {html}', err=True)


def _claim(out: Path, kind: str, command: str, overwrite: bool) -> jobs.Job:
    """The job's folder (rths_common.jobs): its own kind or empty, and shown to take files; else refused (exit 2)."""
    try:
        jobs.check(out, kind, command, overwrite)
        writable(out)
        return jobs.claim(out, kind, command, overwrite)
    except JobFolderError as err:
        raise Refused(str(err)) from err


def _stopped(job: jobs.Job, err: SweepIncompleteError) -> NoReturn:
    """A study or tuning whose sweep did not complete: marked partial (no report), exit 130 or 1."""
    renamed = job.finish(str(err))
    click.echo(f'{err}; no report' + (f', what it wrote named partial ({len(renamed)} files)' if renamed else ''),
               err=True)
    sys.exit(130 if err.interrupted else 1)


@click.group()
def tune() -> None:
    """Tune a controller over perturbed plants."""


@tune.command('npc')
@click.option('--scenario', '-s', default='npc', show_default=True)
@click.option('--params-file', 'params_files', multiple=True, type=click.Path(path_type=Path, dir_okay=False))
@click.option('--set', 'overrides', multiple=True, metavar='KEY=VALUE', help='override for every run')
@click.option('--config-dir', type=click.Path(path_type=Path, file_okay=False))
@click.option('--out', '-o', type=click.Path(path_type=Path, file_okay=False), default=Path('runs/tune'),
              show_default=True, help='folder of the evaluations; npc_tuned.yaml and tune.json go here')
@click.option('--plant', 'plants', multiple=True, metavar='KEY=DIST',
              help='a perturbation of the plants (default: actuator f_n and ζ, contact and coupling stiffness)')
@click.option('--runs', type=int, default=20, show_default=True, help='perturbed plants')
@click.option('--seed', type=int, default=0, show_default=True)
@click.option('--gains', default=None, help='candidate G_p, comma-separated (default 0,50,...,3200)')
@click.option('--lags', default=None, help='candidate T_LP in s, comma-separated (default 0.01,...,0.2)')
@click.option('--rounds', type=int, default=1, show_default=True, help='passes over the three DoFs')
@_runner_options
def tune_npc(scenario: str, params_files: tuple[Path, ...], overrides: tuple[str, ...], config_dir: Path | None,
             out: Path, plants: tuple[str, ...], runs: int, seed: int, gains: str | None, lags: str | None,
             rounds: int, jobs_: int | None, cluster: str | None, overwrite: bool) -> None:
    """NPC's G_p and T_LP per DoF: the smallest NRMS reference error with every perturbed plant stable."""
    from rths_study.sweep import Runner  # noqa: PLC0415 - numpy and numba load only to run
    from rths_study.tune import GAINS, LAGS  # noqa: PLC0415
    from rths_study.tune import tune as run_tune  # noqa: PLC0415

    base = base_parameters(scenario, params_files, overrides, config_dir)
    candidates = []
    for option, text, default in (('--gains', gains, GAINS), ('--lags', lags, LAGS)):
        try:
            values = tuple(float(v) for v in text.split(',')) if text else default
        except ValueError as err:
            raise Refused(f'{option} {text}: expected comma-separated numbers') from err
        candidates.append(values)
    if rounds < 1:
        raise Refused(f'--rounds {rounds}: must be at least 1')
    job = _claim(out, 'tune', 'rths tune npc', overwrite)
    with job.stopping(), Runner(jobs_, cluster) as runner:
        try:
            result = run_tune(base, runner, out, list(plants) or None, runs, seed, candidates[0], candidates[1],
                              rounds, say=lambda text: click.echo(text, err=True))
        except SweepSpecError as err:
            raise Refused(str(err)) from err
        except SweepIncompleteError as err:
            _stopped(job, err)
        (out / 'npc_tuned.yaml').write_text(result.overlay(), encoding='utf-8')
        (out / 'tune.json').write_text(json.dumps(result.to_dict(), indent=1, allow_nan=True) + '\n',
                                       encoding='utf-8')
        job.finish()
    for name, g_p, t_lp, score in (('default', result.default_g_p, result.default_t_lp, result.default),
                                   ('tuned', result.g_p, result.t_lp, result.tuned)):
        errors = ', '.join(f'{score.nrms_ref[d]:.4g}' for d in ('x', 'y', 'phi'))
        click.echo(f'{name:8} G_p {list(g_p)} T_LP {list(t_lp)}: {score.stable}/{score.runs} plants stable, '
                   f'mean NRMS reference error (x, y, phi) {errors}')
    click.echo(f'overlay: {out / "npc_tuned.yaml"}', err=True)
