"""The ``rths`` commands that make runs: sim (in process), run (the distributed graph), clean-shm after them."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import sys
from collections.abc import Callable, Collection
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from multiprocessing.synchronize import Event as StopEvent
from pathlib import Path

import click

from rths_bringup.budget import check_space, estimate, is_long
from rths_bringup.cli_options import (
    UsageFailure,
    choose_compression,
    exit_status,
    parameter_options,
    resolve_parameters,
    run_options,
)
from rths_bringup.errors import BudgetError, LaunchError, MergeError, RunDirError
from rths_bringup.launcher import launch_graph
from rths_bringup.live_layout import LAYOUT_FILE, LIVE_PORT
from rths_bringup.placement import NODES
from rths_bringup.progress import console, sample_progress
from rths_bringup.run_bag import BagWrite
from rths_bringup.run_bag import merge as merge_journals
from rths_bringup.runs import StopRequest, check_run_dir, create_run_dir, simulate
from rths_bringup.shm import clean_shared_memory
from rths_bringup.summary import Summary, summary_location
from rths_common import config, jobs
from rths_common.errors import ParameterError, WriteError
from rths_common.params import Parameters
from rths_common.parent import end_with_parent
from rths_common.stable_step import warnings as step_warnings
from rths_safety.inert import inert_limits


def _report(summary: Summary, out: Path) -> None:
    style = 'green' if summary.finished else 'red'
    console.print(f'[{style}]{summary.scenario}: {summary.status}[/] - {summary.samples}/{summary.samples_expected} '
                  f'samples in {summary.wall_time_s:.2f} s{_pace(summary)} -> {click.format_filename(out)}',
                  highlight=False)
    if summary.reason:
        console.print(f'  {summary.reason}', markup=False, highlight=False)


PARTIAL_STATUSES = ('interrupted', 'failed')
"""A run that ended so stopped part-way (its folder's marker says partial); any other end is the run's result."""


def _pace(summary: Summary) -> str:
    """The loop's pace: of the distributed loop alone (start-up and shutdown apart), else of the whole run."""
    loop_s, factor = summary.extra.get('loop_wall_time_s'), summary.extra.get('loop_real_time_factor')
    if isinstance(loop_s, float) and isinstance(factor, float):
        return f' (the loop {loop_s:.2f} s, {factor:.2f}x real time; start-up and shutdown the rest)'
    return f' ({summary.real_time_factor:.2f}x real time)'


def warn_inert_limits(params: Parameters, scenario: str | None, config_dir: Path | None, distributed: bool,
                      replaced: Collection[str] = ()) -> None:
    """Name each limit the user set where it will not act (rths_safety.inert), and what the step may not resolve.

    The step's warnings are `rths_common.stable_step.warnings` (docs/MODEL.md §9).
    """
    try:
        study, _ = config.resolve(config.config_dir(config_dir), scenario, [], [])
    except ParameterError:  # a scenario given as a path of the user's own: compare with paper.yaml
        study, _ = config.resolve(config.config_dir(config_dir), None, [], [])
    for warning in [*inert_limits(params, study, distributed, replaced), *step_warnings(params.flat())]:
        console.print(f'[yellow]warning[/]: {warning}', highlight=False)


@click.command()
@parameter_options
@run_options
def sim(scenario: str | None, params_files: tuple[Path, ...], overrides: tuple[str, ...], config_dir: Path | None,
        out: Path, storage: str, compression: str | None, overwrite: bool, space_check: bool) -> None:
    """Run a scenario in process (no ROS) into a run folder: bag/, params.yaml, summary.json."""
    params, files = resolve_parameters(scenario, params_files, overrides, config_dir)
    choose_compression(compression)
    warn_inert_limits(params, scenario, config_dir, distributed=False)
    summary = simulate_one(params, files, scenario or 'paper', list(overrides), out, storage, overwrite,
                           space_check=space_check)
    sys.exit(exit_status(summary))


def fresh_run_dir(out: Path, overwrite: bool, params: Parameters | None = None, storage: str = 'mcap',
                  distributed: bool = False, space_check: bool = True) -> None:
    """An empty run folder that can take the run (`budget.check_space`), or a clean refusal; a long run announced.

    Everything is checked before anything is made or replaced.
    """
    try:
        check_run_dir(out, overwrite)
        found = estimate(params, storage, distributed) if params is not None else None
        if params is not None and space_check:
            found = check_space(params, out, storage, distributed, reclaimed=overwrite)
        if found is not None and is_long(found):
            console.print(f'{out}: {found.describe()}', markup=False, highlight=False)
        create_run_dir(out, overwrite)
    except (RunDirError, BudgetError) as err:
        raise UsageFailure(str(err)) from err


def where_summary_went(summary_at: Path | None, out: Path) -> None:
    """Say so where the summary could not go into the run folder (a full disk, the folder gone)."""
    if summary_at is None:
        console.print(f'summary.json could not be written, in {out} nor in the temporary folder: it is printed above',
                      style='red', markup=False, highlight=False)
    elif summary_at.parent != out:
        console.print(f'summary.json could not be written in {out}: it is in {summary_at}', style='red',
                      markup=False, highlight=False)


def simulate_one(params: Parameters, files: list[Path], scenario: str, overrides: list[str], out: Path,
                 storage: str, overwrite: bool, quiet: bool = False,
                 stop_asked: Callable[[], bool] | None = None, space_check: bool = True, fast: bool = False,
                 silent: bool = False) -> Summary:
    """One in-process run with progress on the terminal (none when ``quiet``), and the line it ends with.

    ``silent``: that line is the caller's to say (`report_run`). With ``fast``, a run the compiled rig
    engine gives whole is written from it (`runs_fast`: the same folder).
    """
    fresh_run_dir(out, overwrite, params, storage, distributed=False, space_check=space_check)
    request = StopRequest(stop_asked)  # a Ctrl-C in the fast path ends the scalar engine's after exchange 0
    given = None
    if fast:
        from rths_bringup.runs_fast import simulate_fast  # noqa: PLC0415 - numba loads slowly: only where it runs

        given = simulate_fast(params, out, scenario=scenario, storage=storage,  # type: ignore[arg-type]
                              parameter_files=[str(f) for f in files], overrides=overrides, stop=request)
    bar = contextlib.nullcontext(None) if quiet or given else sample_progress(scenario, params.run.exchanges,
                                                                                params.run.dt_exchange)
    with bar as progress:
        summary = given or simulate(params, out, scenario=scenario, storage=storage,  # type: ignore[arg-type]
                                    parameter_files=[str(f) for f in files], overrides=overrides,
                                    progress=progress, stop_asked=request.asked if fast else stop_asked)
    with contextlib.suppress(OSError):  # a folder that takes no more writes keeps its marker as it was
        jobs.finish(out, summary.reason if summary.status in PARTIAL_STATUSES else None)
    if not silent:
        report_run(summary, out)
    return summary


def report_run(summary: Summary, out: Path) -> None:
    """The line an in-process run ends with, and where its summary went if not into its folder."""
    _report(summary, out)
    where_summary_went(summary_location(out), out)


_STOP_ASKED: list[StopEvent] = []
"""In a worker of `simulate_in_parallel`: the parent's stop event."""
_SILENT: list[bool] = []
"""In a worker of `simulate_in_parallel`: whether the parent says each run's last line (not the worker)."""


def _worker_started(stop: StopEvent, niceness: int, silent: bool) -> None:
    end_with_parent()  # a command killed outright (SIGKILL) takes its runs with it
    _STOP_ASKED.append(stop)
    _SILENT.append(silent)
    if niceness:
        os.nice(niceness)


def _simulate_quietly(params: Parameters, files: list[Path], scenario: str, overrides: list[str], out: Path,
                      storage: str, fast: bool) -> Summary:
    """`simulate_one` in a worker process: no progress bar, the parent's event asks it to stop."""
    return simulate_one(params, files, scenario, overrides, out, storage, True, quiet=True,
                        stop_asked=_STOP_ASKED[0].is_set if _STOP_ASKED else None, fast=fast,
                        silent=bool(_SILENT and _SILENT[0]))


def simulate_in_parallel(runs: dict[str, tuple[Parameters, list[Path], str, list[str], Path]],
                         storage: str, fast: bool = False, stop: StopEvent | None = None, niceness: int = 0,
                         silent: bool = False, ended: Callable[[str, Summary], None] | None = None
                         ) -> dict[str, Summary]:
    """Independent in-process runs (label → parameters, files, scenario, overrides, folder), one per CPU at once.

    With ``fast``, each run the compiled rig engine gives whole is written from it (`simulate_one`);
    ``niceness``: the workers' (os.nice), beside other work; ``silent``: no line of the workers' own
    (the caller says them, `report_run`); ``stop``: an event of the spawn context asking the runs to stop;
    ``ended``: told each run's label and summary as it ends.

    Each in a fresh (spawned) process, so that none inherits another's state. A run is handed
    out only when a process is free, so that a Ctrl-C or SIGTERM starts no other: the runs under
    way are asked to stop (an event; a terminal's Ctrl-C reaches them too) and end at their next
    exchange with their bags written, and then the interrupt is raised.
    """
    workers = max(1, min(len(runs), os.cpu_count() or 1))
    todo = list(runs.items())
    done: dict[str, Summary] = {}
    context = multiprocessing.get_context('spawn')
    stop = stop if stop is not None else context.Event()
    with ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_worker_started,
                             initargs=(stop, niceness, silent)) as pool:
        running: dict[Future[Summary], str] = {}
        try:
            while todo or running:
                while todo and len(running) < workers and not stop.is_set():
                    label, job = todo.pop(0)
                    running[pool.submit(_simulate_quietly, *job, storage, fast)] = label
                if not running:
                    break
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in finished:
                    label = running.pop(future)
                    done[label] = future.result()
                    if ended is not None:
                        ended(label, done[label])
        except BaseException:  # a Ctrl-C, a SIGTERM (`Terminated`): the runs under way end at their next exchange
            stop.set()
            wait(running)
            raise
    return done


@click.command()
@parameter_options
@run_options
@click.option('--domain-id', type=int, help='ROS_DOMAIN_ID of the run (default: one no other rths run holds)')
@click.option('--namespace', default='/rths', show_default=True, help='namespace of the loop\'s nodes and topics')
@click.option('--node', 'replace', multiple=True, metavar='NAME=COMMAND',
              help='start NAME with COMMAND instead (e.g. a real Stewart-platform driver for transfer_node); '
                   'COMMAND runs in the current working directory, its paths as typed, and the run\'s --ros-args '
                   'are appended')
@click.option('--realtime', is_flag=True, help='real-time mode: --set realtime.enabled=true (docs/SAFETY.md)')
@click.option('--live', is_flag=True, help='serve the loop\'s topics to Foxglove while it runs (ws://127.0.0.1:8765; '
              'layout: rths_bringup/foxglove_layout.json)')
@click.option('--live-address', default=f'127.0.0.1:{LIVE_PORT}', show_default=True, metavar='HOST:PORT',
              help='where --live serves (0.0.0.0:PORT: every interface)')
def run(scenario: str | None, params_files: tuple[Path, ...], overrides: tuple[str, ...], config_dir: Path | None,
        out: Path, storage: str, compression: str | None, overwrite: bool, space_check: bool, domain_id: int | None,
        namespace: str, replace: tuple[str, ...], realtime: bool, live: bool, live_address: str) -> None:
    """Run a scenario through the distributed ROS 2 graph: four node processes and a recorder."""
    overrides = (*overrides, 'realtime.enabled=true') if realtime else overrides
    params, files = resolve_parameters(scenario, params_files, overrides, config_dir)
    replacements = dict(_assignment(r) for r in replace)
    choose_compression(compression)
    warn_inert_limits(params, scenario, config_dir, distributed=True, replaced=replacements)
    view = _address(live_address) if live else None
    if view is not None:
        console.print(f'live view: ws://{view[0]}:{view[1]} once the loop runs (Foxglove: Open connection, Foxglove '
                      f'WebSocket; layout {LAYOUT_FILE})', markup=False, highlight=False)
    summary = run_one(params, files, scenario or 'paper', list(overrides), out, storage, overwrite, domain_id,
                      namespace, replacements, space_check=space_check, live=view)
    sys.exit(exit_status(summary))


def _address(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(':')
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise UsageFailure(f'--live-address {text!r}: expected HOST:PORT, e.g. 127.0.0.1:{LIVE_PORT}')
    return host, int(port)


def _assignment(text: str) -> tuple[str, str]:
    name, sep, command = text.partition('=')
    if not sep or name not in NODES or not command.strip():
        raise UsageFailure(f'--node {text!r}: expected NAME=COMMAND with NAME one of {", ".join(NODES)}')
    return name, command


def run_one(params: Parameters, files: list[Path], scenario: str, overrides: list[str], out: Path, storage: str,
            overwrite: bool, domain_id: int | None = None, namespace: str = '/rths',
            replace: dict[str, str] | None = None, space_check: bool = True,
            live: tuple[str, int] | None = None) -> Summary:
    """One distributed run with progress on the terminal."""
    return run_graph(params, files, scenario, overrides, out, storage, overwrite, domain_id, namespace, replace,
                     space_check, live)[1](None)


def run_graph(params: Parameters, files: list[Path], scenario: str, overrides: list[str], out: Path, storage: str,
              overwrite: bool, domain_id: int | None = None, namespace: str = '/rths',
              replace: dict[str, str] | None = None, space_check: bool = True, live: tuple[str, int] | None = None,
              deferred: bool = False) -> tuple[bool, Callable[[BagWrite | None], Summary]]:
    """`run_one` up to the end of its processes: whether a stop was asked, and the call that ends the run.

    That call writes the bag (by the ``writer`` given, else there) where ``deferred`` left it (no
    progress of its writing): it may come from another thread while the next run goes. Else the
    bag is written here, in the run's progress, and the call only ends the run.
    """
    fresh_run_dir(out, overwrite, params, storage, distributed=True, space_check=space_check)
    summary: Summary | None = None
    try:
        with sample_progress(f'{scenario} (ROS 2)', params.run.exchanges, params.run.dt_exchange) as progress:
            ended = launch_graph(params, out, scenario=scenario, storage=storage, domain_id=domain_id,
                                 namespace=namespace, parameter_files=[str(f) for f in files], overrides=overrides,
                                 replace=replace, progress=None if deferred else progress, live=live)
            if not deferred:
                summary = ended.finish()
    except LaunchError as err:
        raise UsageFailure(str(err)) from err
    except WriteError as err:  # the run folder stopped taking writes before the graph started
        console.print(f'{scenario}: failed - {err}', style='red', markup=False, highlight=False)
        sys.exit(1)

    def finish(writer: BagWrite | None) -> Summary:
        done = summary if summary is not None else ended.finish(writer)
        summary_at = done.write(out)
        with contextlib.suppress(OSError):  # a folder that takes no more writes keeps its marker as it was
            jobs.finish(out, done.reason if done.status in PARTIAL_STATUSES else None)
        _report(done, out)
        where_summary_went(summary_at, out)
        return done

    return ended.stop.requested is not None, finish


@click.command('merge')
@click.argument('run_path', metavar='RUN', type=click.Path(path_type=Path, exists=True, file_okay=False))
@click.option('--namespace', default='/rths', show_default=True, help='namespace of the run\'s topics')
def merge(run_path: Path, namespace: str) -> None:
    """Write a run's bag from the journals it kept when a write failed (a full disk): once there is room again."""
    try:
        counts = merge_journals(run_path, namespace)
    except MergeError as err:
        raise UsageFailure(str(err)) from err
    except WriteError as err:
        console.print(f'merge: {err}; the journals are kept', style='red', markup=False, highlight=False)
        sys.exit(1)
    console.print(f'{run_path / "bag"}: {sum(counts.values())} messages on {len(counts)} topics, at least '
                  f'{min(counts.values(), default=0)} on each', markup=False, highlight=False)


@click.command('clean-shm')
@click.option('--lttng', is_flag=True, help="also LTTng-UST's wait files that loading rclpy created (not in use)")
def clean_shm(lttng: bool) -> None:
    """Remove Fast DDS shared-memory files that killed processes left in /dev/shm (files in use are kept)."""
    removed = clean_shared_memory(dict(os.environ), lttng)
    console.print(f'removed {len(removed)} unused Fast DDS {"and LTTng " if lttng else ""}file(s) from /dev/shm' +
                  (f': {", ".join(removed)}' if removed else ''), markup=False, highlight=False)
