"""``rths paper``: the whole study — its runs, on the Stewart platform too — analysed, plotted and reported."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import click

from rths_analysis import platform_study
from rths_analysis.analysis import analyze_against
from rths_analysis.bag import COMPRESSIONS
from rths_analysis.divergence import summary_end
from rths_analysis.findings import decide
from rths_analysis.report import REFERENCE_OF, write_report
from rths_analysis.report_conditions import provenance, study_differences
from rths_analysis.report_platform import PlatformSection
from rths_analysis.report_tables import tally
from rths_analysis.rundata import RunData
from rths_bringup.aside import RunsAside
from rths_bringup.cli_options import (
    COMPRESSION_HELP,
    UsageFailure,
    choose_compression,
    exit_status,
    load,
    other_plant_option,
    plant_note,
    resolve_parameters,
)
from rths_bringup.cli_runs import run_one, simulate_one
from rths_bringup.errors import RunDirError
from rths_bringup.progress import console
from rths_bringup.runs import check_writable, foreign_entries
from rths_common import config, jobs
from rths_common.errors import JobFolderError, ParameterError
from rths_common.params import Parameters

STUDY_SCENARIOS = ('reference', 'no_npc', 'npc', 'high_damping', 'high_damping_reference')
"""The study's runs (docs/MODEL.md §10), each with the reference it is compared against."""


PAPER_ENTRIES = frozenset({'figures', 'report.md', 'report.html'})
"""What `rths paper` writes beside its run folders."""
COMPENSATION = 'compensation'
"""The tracking compensation section's folder (`rths_study.compensation.FOLDER`): its sweeps, ILC's corrections."""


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
    with job.stopping():
        aside = _start_platform(job, on_platform, platform_resolved, platform_overrides, storage)
        try:
            summaries = _run_study(job, resolved, own, engine, storage)
        except BaseException:  # the study stopped: so do the platform's runs, their bags written
            if aside is not None:
                aside.cancel()
            raise
        platform_summaries = _finish_platform(job, aside)
        section = _compensation(job, compensated) if compensated is not None else []
        status = _report(Paper(out, chosen, resolved, summaries, engine, fmt, plants, section), on_platform,
                         platform_summaries, platform_resolved)
        job.finish()
    sys.exit(status)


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
               engine: str, storage: str) -> dict[str, dict[str, Any]]:
    """The study's runs one after the other; an interrupted one ends the reproduction (no report)."""
    one = simulate_one if engine == 'inprocess' else run_one
    summaries: dict[str, dict[str, Any]] = {}
    for name, (params, files) in resolved.items():
        summary = one(params, files, name, list(overrides[name]), job.folder / name, storage, True)
        summaries[name] = summary.__dict__
        if summary.status == 'interrupted':
            _stop(job, f'{summary.reason} in {name}', exit_status(summary))
    return summaries


def _stop(job: jobs.Job, reason: str, status: int) -> NoReturn:
    job.finish(reason)
    console.print(f'paper: {reason}; no report. The runs so far are in {click.format_filename(job.folder)}',
                  style='red', markup=False, highlight=False)
    sys.exit(status)


def _start_platform(job: jobs.Job, on_platform: Sequence[platform_study.PlatformRun],
                    resolved: dict[str, tuple[Parameters, list[Path]]], overrides: dict[str, list[str]],
                    storage: str) -> RunsAside | None:
    """The runs on the platform, started beside the study's: in process (the rig's contract as declared), independent.

    The supervised run (the scalar engine's) first, while the others go through the compiled engine.
    """
    if not on_platform:
        return None
    console.print(f'[bold]on the Stewart platform[/] (in process, {len(on_platform)} runs, '
                  f'{min(len(on_platform), os.cpu_count() or 1)} at a time beside the study\'s runs, at a lower '
                  'priority; the compiled rig engine where it gives the whole run)')
    first = sorted(on_platform, key=lambda run: not run.supervised)
    return RunsAside({run.label: (*resolved[run.label], run.scenario, overrides[run.label], job.folder / run.folder)
                      for run in first}, storage)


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


def _compensation(job: jobs.Job, base: Parameters) -> list[str]:
    """The tracking compensation section: the npc run's compensators over actuators, on 2 local processes."""
    from rths_study.compensation import section  # noqa: PLC0415 - numba and matplotlib load slowly
    from rths_study.errors import SweepIncompleteError  # noqa: PLC0415
    from rths_study.sweep import Runner  # noqa: PLC0415

    console.print('[bold]tracking compensation[/] (fast engine, 2 processes)')
    def say(text: str) -> None:
        console.print(f'  {text}', markup=False, highlight=False)

    start = time.monotonic()
    try:
        with Runner(jobs=2) as runner:
            lines = section(base, job.folder, runner, say=say)
        say(f'tracking compensation: {time.monotonic() - start:.1f} s')
        return lines
    except KeyboardInterrupt:
        _stop(job, 'stopped by SIGINT in the tracking compensation section', 130)
    except SweepIncompleteError as err:
        _stop(job, f'the tracking compensation section: {err}', 130 if err.interrupted else 1)


@dataclass
class Paper:
    """A reproduction's runs as the analysis takes them."""

    out: Path
    chosen: list[str]
    resolved: dict[str, tuple[Parameters, list[Path]]]
    summaries: dict[str, dict[str, Any]]
    engine: str
    fmt: str
    plants: dict[str, str]
    """Per run compared anyway with a reference of another plant, the words saying so."""
    compensation: list[str]
    """The tracking compensation section's lines (empty with --no-compensation)."""


def _report(paper: Paper, on_platform: Sequence[platform_study.PlatformRun],
            platform_summaries: dict[str, dict[str, Any]],
            platform_resolved: dict[str, tuple[Parameters, list[Path]]]) -> int:
    """Analyse, decide, plot and write the report; the exit status (docs: 1 if a run or a finding fails)."""
    out, chosen, summaries = paper.out, paper.chosen, paper.summaries
    console.print('[bold]analysing[/]')
    runs = {name: load(out / name, '/rths', None) for name in chosen}
    results = [analyze_against(runs[name], runs.get(REFERENCE_OF.get(name, '')),
                               [paper.plants[name]] if name in paper.plants else []) for name in chosen]
    findings, why_not = None, None
    missing = [n for n in STUDY_SCENARIOS if n not in runs]  # a run that ended early is a result: judged
    if missing:
        why_not = f'the run(s) {", ".join(missing)} were not run'
    else:
        findings = decide(runs)
    console.print('[bold]plotting[/]')
    from rths_analysis.plots import CAPTIONS, plot_runs  # noqa: PLC0415 - matplotlib loads slowly

    shown = [runs[n] for n in chosen if n in ('reference', 'no_npc', 'npc', 'high_damping')] or list(runs.values())
    own = {n: runs[REFERENCE_OF[n]] for n in chosen if REFERENCE_OF.get(n) in runs}
    notes = {(name, REFERENCE_OF[name]): note for name, note in paper.plants.items() if name in REFERENCE_OF}
    figures = plot_runs(shown, out / 'figures', paper.fmt, reference=runs.get('reference'),  # type: ignore[arg-type]
                        references=own, notes=notes,
                        progress=lambda figure: console.print(f'  {figure}', markup=False, highlight=False))
    params_of = {name: paper.resolved[name][0] for name in chosen}
    differences = {name: ['not a scenario of the study'] if (theirs := _study_parameters(name)) is None else
                   study_differences(params_of[name], theirs) for name in chosen}
    section = _platform_section(out, paper.fmt, on_platform, platform_summaries, platform_resolved, runs, results,
                                findings, why_not, paper) if on_platform else None
    md, html = write_report(out, summaries, results, findings, why_not, figures, params_of, differences,
                            CAPTIONS, provenance(), platform=section, plant_notes=paper.plants,
                            compensation=paper.compensation)
    for finding in findings or []:
        style = {True: 'green', False: 'red'}.get(finding.holds, 'yellow')  # type: ignore[arg-type]
        judged = f' ({finding.judged})' if finding.judged else ''
        console.print(f'  [{style}]finding {finding.number}: {finding.verdict}[/] - {finding.claim}{judged}',
                      highlight=False)
    held_on_platform = True
    for system, decided in (section.findings.items() if section else ()):
        if system == platform_study.CARTESIAN:
            continue
        if decided is None:  # as on the Cartesian twin: not a failure where the runs were not chosen
            console.print(f'  {system}: findings not decided ({section.why_not.get(system)})',  # type: ignore[union-attr]
                          markup=False, highlight=False)
            continue
        held = all(f.holds for f in decided)
        held_on_platform &= held
        console.print(f'  [{"green" if held else "red"}]{system}: {tally(decided)}[/]', highlight=False)
    console.print(f'report: {click.format_filename(md)} and {click.format_filename(html)}', highlight=False)
    failed = [n for n, s in summaries.items() if not s.get('finished')]
    failed += [run.label for run in on_platform if not run.supervised and not platform_summaries[run.label]['finished']]
    if failed:
        ends = [summary_end(n, s, paper.resolved[n][0].run.dt) for n, s in summaries.items() if n in failed]
        ends += [summary_end(label, platform_summaries[label], platform_resolved[label][0].run.dt)
                 for label in failed if label in platform_summaries]
        console.print(f'[red]not finished: {"; ".join(str(e) for e in ends if e is not None)}[/]', highlight=False)
    return 1 if failed or not held_on_platform or (findings is not None and not all(f.holds for f in findings)) else 0


def _platform_section(out: Path, fmt: str, on_platform: Sequence[platform_study.PlatformRun],
                      summaries: dict[str, dict[str, Any]], resolved: dict[str, tuple[Parameters, list[Path]]],
                      runs: dict[str, RunData], results: Sequence[Any], findings: Sequence[Any] | None,
                      why_not: str | None, paper: Paper) -> PlatformSection:
    """The platform runs analysed against the Cartesian references, their findings, leg speeds and figure.

    A run that ended early (diverged) is a result: compared over the samples before its end, and the
    findings judged on what exists (`rths_analysis.findings`).
    """
    from rths_analysis.plots_deviation import PLATFORM_CAPTION, plot_platform_deviation  # noqa: PLC0415 - matplotlib

    cartesian = {r.run: r for r in results if r.run in platform_study.THROUGH_ACTUATOR and r.reference}
    loaded = {run.label: load(out / run.folder, '/rths', None) for run in on_platform if not run.supervised}
    analyses: dict[str, dict[str, Any]] = {}
    decided: dict[str, Any] = {platform_study.CARTESIAN: findings}
    reasons = {platform_study.CARTESIAN: why_not} if why_not else {}
    pairs: dict[str, dict[str, tuple[RunData, RunData]]] = {}
    for name in cartesian:
        pairs[name] = {platform_study.CARTESIAN: (runs[name], runs[REFERENCE_OF[name]])}
    for servo in platform_study.SERVOS:
        mine = [run for run in on_platform if run.servo == servo and not run.supervised]
        if not mine:
            continue
        system = platform_study.system_label(servo)
        analyses[servo] = {}
        for run in mine:
            reference = runs.get(REFERENCE_OF[run.scenario])
            note = [paper.plants[run.label]] if run.label in paper.plants else []
            analyses[servo][run.scenario] = analyze_against(loaded[run.label], reference, note)
            if reference is not None:
                pairs.setdefault(run.scenario, {})[system] = (loaded[run.label], reference)
        missing = [n for n in (*platform_study.THROUGH_ACTUATOR, 'reference', 'high_damping_reference')
                   if n not in runs and n not in {run.scenario for run in mine}]
        if missing:
            reasons[system] = f'{", ".join(missing)} not run'
            decided[system] = None
            continue
        decided[system] = decide({**runs, **{run.scenario: loaded[run.label] for run in mine}})
    legs = {run.label: platform_study.leg_speeds(out / run.folder, resolved[run.label][0])
            for run in on_platform if not run.supervised}
    notes = [f'{label}: {note}' for label, note in paper.plants.items()]
    figure = plot_platform_deviation(pairs, out / 'figures', fmt, notes) if pairs else None  # type: ignore[arg-type]
    if figure is not None:
        console.print(f'  {figure}', markup=False, highlight=False)
    return PlatformSection(
        servos=list(analyses), runs=list(on_platform), cartesian=cartesian, platform=analyses, findings=decided,
        why_not=reasons, summaries=summaries, params={label: p for label, (p, _) in resolved.items()}, legs=legs,
        figure=figure, caption=PLATFORM_CAPTION, cartesian_engine=paper.engine)


def _study_parameters(name: str) -> Parameters | None:
    """The study's parameters of a scenario, from the configuration installed with the package."""
    try:
        return config.resolve(config.study_config_dir(), name, [], [])[0]
    except ParameterError:
        return None
