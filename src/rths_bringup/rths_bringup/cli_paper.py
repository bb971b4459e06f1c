"""``rths paper``: the whole study — its runs, on the Stewart platform too — analysed, plotted and reported."""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

import click

from rths_analysis import platform_study
from rths_analysis.bag import COMPRESSIONS
from rths_analysis.report import REFERENCE_OF
from rths_bringup.aside import RunsAside
from rths_bringup.cli_options import (
    COMPRESSION_HELP,
    UsageFailure,
    choose_compression,
    exit_status,
    other_plant_option,
    plant_note,
    resolve_parameters,
)
from rths_bringup.cli_runs import run_graph, simulate_one
from rths_bringup.errors import RunDirError
from rths_bringup.paper_aside import CompensationAside, Helpers
from rths_bringup.paper_report import STUDY_SCENARIOS, Paper, report
from rths_bringup.progress import console
from rths_bringup.run_bag import BagWrite
from rths_bringup.runs import check_writable, foreign_entries
from rths_bringup.summary import Summary
from rths_common import jobs
from rths_common.errors import JobFolderError
from rths_common.params import Parameters
from rths_common.parent import end_children

PAPER_ENTRIES = frozenset({'figures', 'report.md', 'report.html'})
"""What `rths paper` writes beside its run folders."""
COMPENSATION = 'compensation'
"""The tracking compensation section's folder (`rths_study.compensation.FOLDER`): its sweeps, ILC's corrections."""
EXIT_GRACE_S = 30.0
"""How long the reproduction's worker processes get to end once their pools are shut down (`end_children`)."""


def _foreign_paper_entries(out: Path, names: Sequence[str]) -> list[str]:
    """What in ``out`` is not part of a reproduction: its run folders, figures/, the report, platform/."""
    foreign = []
    for entry in sorted(out.iterdir()):
        if entry.name == jobs.MARKER:
            continue
        if entry.name in PAPER_ENTRIES and (entry.is_file() or entry.name == 'figures'):
            if entry.name == 'figures' and any(f.suffix not in ('.png', '.svg') for f in entry.iterdir()):
                foreign.append(f'{entry.name}/ (with other files than figures)')
            continue
        marked = jobs.Job.of(entry) if entry.is_dir() else None
        ours = (marked is not None and marked.kind.name == 'run') or entry.name in (*names, *STUDY_SCENARIOS)
        if entry.is_dir() and ours and not foreign_entries(entry):
            continue
        if entry.is_dir() and entry.name == COMPENSATION:  # the tracking compensation section's sweeps
            continue
        if entry.is_dir() and entry.name == platform_study.FOLDER:
            foreign += _foreign_platform_entries(entry)
            continue
        foreign.append(entry.name + ('/' if entry.is_dir() else ''))
    return foreign


def _foreign_platform_entries(folder: Path) -> list[str]:
    """What in an earlier reproduction's platform/ is not platform/<servo>/<run> of this project's runs."""
    runs = {*platform_study.THROUGH_ACTUATOR, platform_study.SUPERVISED}
    foreign = []
    for servo in sorted(folder.iterdir()):
        if not servo.is_dir() or servo.name not in platform_study.SERVOS:
            foreign.append(f'{folder.name}/{servo.name}')
            continue
        foreign += [f'{folder.name}/{servo.name}/{run.name}' for run in sorted(servo.iterdir())
                    if not run.is_dir() or run.name not in runs or foreign_entries(run)]
    return foreign


@click.command()
@click.option('--out', '-o', type=click.Path(path_type=Path, file_okay=False), default=Path('runs/paper'),
              show_default=True, help='folder for the runs, figures and the report')
@click.option('--scenarios', 'names', default=','.join(STUDY_SCENARIOS), show_default=True,
              help='comma-separated scenarios to run')
@click.option('--storage', type=click.Choice(['mcap', 'sqlite3']), default='mcap', show_default=True)
@click.option('--compression', type=click.Choice(COMPRESSIONS), help=COMPRESSION_HELP)
@click.option('--engine', type=click.Choice(['distributed', 'inprocess']), default='distributed', show_default=True,
              help='the four ROS 2 node processes, or the fast in-process engine')
@click.option('--set', 'overrides', multiple=True, metavar='KEY=VALUE', help='override for every scenario')
@click.option('--config-dir', type=click.Path(path_type=Path, file_okay=False))
@click.option('--overwrite', is_flag=True, help='replace the whole of an earlier reproduction in --out (never other '
              'files)')
@click.option('--format', 'fmt', type=click.Choice(['png', 'svg']), default='png', show_default=True)
@click.option('--platform/--no-platform', default=True, show_default=True,
              help='also run no_npc, npc and high_damping on the Stewart platform\'s joint-space twin, lag and '
                   'cascade servos (in process, supervisor off; one more no_npc run with it on), into platform/')
@click.option('--compensation/--no-compensation', default=True, show_default=True,
              help='also judge the tracking compensators (inverse, lead, ats, with NPC and without, on the nominal '
                   'and 20 perturbed actuators; ILC over 10 trials) on the fast engine, into compensation/')
@other_plant_option
def paper(out: Path, names: str, storage: str, compression: str | None, engine: str, overrides: tuple[str, ...],
          config_dir: Path | None, overwrite: bool, fmt: str, platform: bool, compensation: bool,
          other_plant: bool) -> None:
    """Reproduce the study: run its scenarios, analyse and plot them, and write report.md and report.html.

    With --platform (the default) the runs through the actuator also run on the Stewart platform's twin.
    """
    chosen = [n.strip() for n in names.split(',') if n.strip()]
    own = {n: own_overrides(n, overrides) for n in chosen}
    resolved = {n: resolve_parameters(n, (), own[n], config_dir) for n in chosen}  # refuse before running
    on_platform = platform_study.platform_runs(chosen) if platform else []
    platform_overrides = {run.label: [*overrides, *run.overrides()] for run in on_platform}
    platform_resolved = {run.label: resolve_parameters(run.scenario, (), tuple(platform_overrides[run.label]),
                                                       config_dir) for run in on_platform}
    plants = _plant_notes(resolved, platform_resolved, on_platform, other_plant)  # before anything is written
    compensated = (resolve_parameters('npc', (), own_overrides('npc', overrides), config_dir)[0] if compensation
                   else None)  # the section's base: the npc run, refused before anything runs
    try:  # one reproduction per folder: --overwrite replaces the whole of an earlier one, nothing else
        foreign = lambda f: _foreign_paper_entries(f, chosen)  # noqa: E731
        jobs.check(out, 'paper', 'rths paper', overwrite, foreign)
        check_writable(out)
        job = jobs.claim(out, 'paper', 'rths paper', overwrite, foreign)
    except (JobFolderError, RunDirError) as err:
        raise UsageFailure(str(err)) from err
    choose_compression(compression)
    for name, note in plants.items():
        console.print(f'[yellow]warning[/]: {name}: {note} (--other-plant)', highlight=False)
    try:
        with job.stopping():
            helpers = Helpers()  # each run read back as soon as its bag is written, beside the later runs
            try:
                status = _reproduce(job, helpers, Paper(out, chosen, resolved, {}, engine, fmt, plants, []), own,
                                    storage, compensated, on_platform, platform_resolved, platform_overrides)
            finally:
                helpers.close()
            job.finish()
    finally:  # the pools are shut down: a worker still there is stuck on its way out, and would hold the exit
        for worker in end_children(EXIT_GRACE_S):
            console.print(f'[yellow]warning[/]: {worker} had not ended {EXIT_GRACE_S:g} s after its work: killed',
                          highlight=False)
    sys.exit(status)


def _reproduce(job: jobs.Job, helpers: Helpers, paper: Paper, own: dict[str, tuple[str, ...]], storage: str,
               compensated: Parameters | None, on_platform: Sequence[platform_study.PlatformRun],
               platform_resolved: dict[str, tuple[Parameters, list[Path]]],
               platform_overrides: dict[str, list[str]]) -> int:
    """The runs, the platform's and the compensation section beside them, then the report; its exit status."""
    aside = _start_platform(job, on_platform, platform_resolved, platform_overrides, storage, helpers)
    compensation = (CompensationAside(compensated, job.folder) if compensated is not None else None)
    if compensation is not None:
        console.print('[bold]tracking compensation[/] (fast engine, 2 processes beside the runs, at a lower priority)')
    try:
        paper.summaries = _run_study(job, paper.resolved, own, paper.engine, storage, helpers)
    except BaseException:  # the study stopped: so do the section and the platform's runs (their bags written)
        if compensation is not None:
            compensation.stop()
        if aside is not None:
            aside.cancel()
        if compensation is not None:
            compensation.cancel()
        raise
    try:
        platform_summaries = _finish_platform(job, aside)
        paper.compensation = _compensation(job, compensation) if compensation is not None else []
    except BaseException:  # stopped on the platform: the section too
        if compensation is not None:
            compensation.cancel()
        raise
    return report(paper, helpers, on_platform, platform_summaries, platform_resolved)


def _plant_notes(resolved: dict[str, tuple[Parameters, list[Path]]],
                 platform_resolved: dict[str, tuple[Parameters, list[Path]]],
                 on_platform: Sequence[platform_study.PlatformRun], other_plant: bool) -> dict[str, str]:
    """Per run compared anyway with a reference of another plant, the words saying so; refused without --other-plant."""
    pairs = [(name, resolved[name][0], REFERENCE_OF[name], resolved[REFERENCE_OF[name]][0]) for name in resolved
             if REFERENCE_OF.get(name) in resolved]
    pairs += [(run.label, platform_resolved[run.label][0], REFERENCE_OF[run.scenario],
               resolved[REFERENCE_OF[run.scenario]][0]) for run in on_platform
              if not run.supervised and REFERENCE_OF.get(run.scenario) in resolved]
    notes = {}
    for name, params, reference, theirs in pairs:
        note = plant_note(params, theirs, name, reference, other_plant)
        if note is not None:
            notes[name] = note
    return notes


REFERENCES = ('reference', 'high_damping_reference')
"""The study's ideal runs: no actuator, so nothing for a compensator to make up for."""


def own_overrides(name: str, overrides: Sequence[str]) -> tuple[str, ...]:
    """A run's overrides: a reference's without compensation (its inverse of a lag that is not there diverges)."""
    if name in REFERENCES and any(o.split('=', 1)[0].strip().startswith('compensation.') for o in overrides):
        return (*overrides, 'compensation.method=none')
    return tuple(overrides)


def _run_study(job: jobs.Job, resolved: dict[str, tuple[Parameters, list[Path]]], overrides: dict[str, tuple[str, ...]],
               engine: str, storage: str, helpers: Helpers) -> dict[str, dict[str, Any]]:
    """The study's runs one after the other, each read back beside the next; an interrupted one ends it all.

    Over ROS 2, a run's bag is written by a helper while the next run starts (the runs are independent,
    each on its own domain); every bag is written before this returns, whatever stopped the study.
    """
    done: dict[str, Summary] = {}
    if engine == 'inprocess':
        for name, (params, files) in resolved.items():
            done[name] = simulate_one(params, files, name, list(overrides[name]), job.folder / name, storage, True)
            _stop_if_interrupted(job, name, done[name])
            helpers.read(name, job.folder / name)
        return {name: summary.__dict__ for name, summary in done.items()}
    finishing: list[threading.Thread] = []

    def finish(name: str, end: Callable[[BagWrite | None], Summary]) -> None:
        try:
            done[name] = end(helpers.write_bag)
        except Exception:  # noqa: BLE001 - the helper lost (killed): the bag written here instead, nothing lost
            done[name] = end(None)
        if done[name].status != 'interrupted':
            helpers.read(name, job.folder / name)

    try:
        for name, (params, files) in resolved.items():
            stopped, end = run_graph(params, files, name, list(overrides[name]), job.folder / name, storage, True,
                                     deferred=True)
            if stopped:  # a Ctrl-C or SIGTERM: its bag now (the study ends if the stop ended the run)
                finish(name, end)
            else:
                finishing.append(threading.Thread(target=finish, args=(name, end), name=f'{name} bag', daemon=True))
                finishing[-1].start()
            if any(s.status == 'interrupted' for s in done.values()):
                break
    finally:
        for thread in finishing:  # every bag written before anything ends
            thread.join()
    for name in resolved:
        if name in done:
            _stop_if_interrupted(job, name, done[name])
    return {name: done[name].__dict__ for name in resolved if name in done}


def _stop_if_interrupted(job: jobs.Job, name: str, summary: Summary) -> None:
    if summary.status == 'interrupted':
        _stop(job, f'{summary.reason} in {name}', exit_status(summary))


def _stop(job: jobs.Job, reason: str, status: int) -> NoReturn:
    job.finish(reason)
    console.print(f'paper: {reason}; no report. The runs so far are in {click.format_filename(job.folder)}',
                  style='red', markup=False, highlight=False)
    sys.exit(status)


def _start_platform(job: jobs.Job, on_platform: Sequence[platform_study.PlatformRun],
                    resolved: dict[str, tuple[Parameters, list[Path]]], overrides: dict[str, list[str]],
                    storage: str, helpers: Helpers) -> RunsAside | None:
    """The runs on the platform, started beside the study's: in process (the rig's contract as declared), independent.

    The supervised run (the scalar engine's) first, while the others go through the compiled engine;
    each unsupervised one read back (and its legs' speeds) by ``helpers`` as soon as it has ended.
    """
    if not on_platform:
        return None
    console.print(f'[bold]on the Stewart platform[/] (in process, {len(on_platform)} runs, '
                  f'{min(len(on_platform), os.cpu_count() or 1)} at a time beside the study\'s runs, at a lower '
                  'priority; the compiled rig engine where it gives the whole run)')
    first = sorted(on_platform, key=lambda run: not run.supervised)
    read = {run.label: run for run in on_platform if not run.supervised}

    def ended(label: str, summary: Summary) -> None:
        if label in read and summary.status != 'interrupted':
            helpers.read(label, job.folder / read[label].folder, resolved[label][0])

    return RunsAside({run.label: (*resolved[run.label], run.scenario, overrides[run.label], job.folder / run.folder)
                      for run in first}, storage, ended=ended)


def _finish_platform(job: jobs.Job, aside: RunsAside | None) -> dict[str, dict[str, Any]]:
    """The platform's runs, once ended; an interrupted one ends the reproduction (no report)."""
    if aside is None:
        return {}
    console.print('[bold]on the Stewart platform[/]')
    try:
        done = aside.results()
    except KeyboardInterrupt:
        _stop(job, 'stopped by SIGINT on the platform', 130)
    stopped = next((s for s in done.values() if s.status == 'interrupted'), None)
    if stopped is not None:
        _stop(job, f'{stopped.reason} in {stopped.scenario} on the platform', exit_status(stopped))
    return {label: summary.__dict__ for label, summary in done.items()}


def _compensation(job: jobs.Job, aside: CompensationAside) -> list[str]:
    """The tracking compensation section's lines, once it has ended beside the runs (what it said, said now)."""
    console.print('[bold]tracking compensation[/]')
    try:
        end, lines, _, interrupted = aside.result(lambda text: console.print(f'  {text}', markup=False,
                                                                              highlight=False))
    except KeyboardInterrupt:
        _stop(job, 'stopped by SIGINT in the tracking compensation section', 130)
    if end == 'interrupted':
        _stop(job, 'stopped by SIGINT in the tracking compensation section', 130)
    if end == 'incomplete':
        _stop(job, f'the tracking compensation section: {lines[0]}', 130 if interrupted else 1)
    return lines
