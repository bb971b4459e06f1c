"""`rths paper`'s report: the runs analysed against their references, the findings, the figures, the platform's part.

The runs come read back by `rths_bringup.paper_aside.Helpers` (its workers read each as soon as
its bag is written), and the figures are drawn there, two at once; what is left here is cheap:
the analyses, the findings and the report's text.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click

from rths_analysis import platform_study
from rths_analysis.analysis import analyze_against
from rths_analysis.divergence import summary_end
from rths_analysis.findings import decide
from rths_analysis.report import REFERENCE_OF, write_report
from rths_analysis.report_conditions import provenance, study_differences
from rths_analysis.report_platform import PlatformSection
from rths_analysis.report_tables import tally
from rths_analysis.rundata import RunData
from rths_bringup.paper_aside import Helpers
from rths_bringup.progress import console
from rths_common import config
from rths_common.errors import ParameterError
from rths_common.params import Parameters

STUDY_SCENARIOS = ('reference', 'no_npc', 'npc', 'high_damping', 'high_damping_reference')
"""The study's runs (docs/MODEL.md §10), each with the reference it is compared against."""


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


def report(paper: Paper, helpers: Helpers, on_platform: Sequence[platform_study.PlatformRun],
           platform_summaries: dict[str, dict[str, Any]],
           platform_resolved: dict[str, tuple[Parameters, list[Path]]]) -> int:
    """Analyse, decide, plot and write the report; the exit status (docs: 1 if a run or a finding fails)."""
    out, chosen, summaries = paper.out, paper.chosen, paper.summaries
    console.print('[bold]analysing[/]')
    runs = {name: helpers.run(name) for name in chosen}
    results = [analyze_against(runs[name], runs.get(REFERENCE_OF.get(name, '')),
                               [paper.plants[name]] if name in paper.plants else []) for name in chosen]
    findings, why_not = None, None
    missing = [n for n in STUDY_SCENARIOS if n not in runs]  # a run that ended early is a result: judged
    if missing:
        why_not = f'the run(s) {", ".join(missing)} were not run'
    else:
        findings = decide(runs)
    console.print('[bold]plotting[/] (two processes)')
    from rths_analysis.plots import CAPTIONS, FIGURES  # noqa: PLC0415 - matplotlib loads slowly

    shown = [runs[n] for n in chosen if n in ('reference', 'no_npc', 'npc', 'high_damping')] or list(runs.values())
    own = {n: runs[REFERENCE_OF[n]] for n in chosen if REFERENCE_OF.get(n) in runs}
    notes = {(name, REFERENCE_OF[name]): note for name, note in paper.plants.items() if name in REFERENCE_OF}
    drawing = helpers.figures(shown, out / 'figures', paper.fmt, runs.get('reference'), own,  # type: ignore[arg-type]
                              notes)
    params_of = {name: paper.resolved[name][0] for name in chosen}
    differences = {name: ['not a scenario of the study'] if (theirs := _study_parameters(name)) is None else
                   study_differences(params_of[name], theirs) for name in chosen}
    section, drawn = _platform_section(out, paper.fmt, on_platform, platform_summaries, platform_resolved, runs,
                                       results, findings, why_not, paper, helpers) if on_platform else (None, None)
    order = {f'{stem}.{paper.fmt}': i for i, stem in enumerate(FIGURES)}
    figures = sorted((path for group in drawing for path in group.result()), key=lambda path: order[path.name])
    for index, figure in enumerate(figures, start=1):
        console.print(f'  {figure} ({index}/{len(figures)})', markup=False, highlight=False)
    if section is not None and drawn is not None:
        section.figure = drawn.result()
        console.print(f'  {section.figure}', markup=False, highlight=False)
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
                      why_not: str | None, paper: Paper,
                      helpers: Helpers) -> tuple[PlatformSection, Future[Path] | None]:
    """The platform runs analysed against the Cartesian references, their findings, leg speeds and figure (its future).

    A run that ended early (diverged) is a result: compared over the samples before its end, and the
    findings judged on what exists (`rths_analysis.findings`).
    """
    from rths_analysis.plots_deviation import PLATFORM_CAPTION  # noqa: PLC0415 - matplotlib loads slowly

    cartesian = {r.run: r for r in results if r.run in platform_study.THROUGH_ACTUATOR and r.reference}
    loaded = {run.label: helpers.run(run.label) for run in on_platform if not run.supervised}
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
    legs = {run.label: helpers.legs(run.label) for run in on_platform if not run.supervised}
    notes = [f'{label}: {note}' for label, note in paper.plants.items()]
    figure = helpers.platform_figure(pairs, out / 'figures', fmt, notes) if pairs else None  # type: ignore[arg-type]
    return PlatformSection(
        servos=list(analyses), runs=list(on_platform), cartesian=cartesian, platform=analyses, findings=decided,
        why_not=reasons, summaries=summaries, params={label: p for label, (p, _) in resolved.items()}, legs=legs,
        caption=PLATFORM_CAPTION, cartesian_engine=paper.engine), figure


def _study_parameters(name: str) -> Parameters | None:
    """The study's parameters of a scenario, from the configuration installed with the package."""
    try:
        return config.resolve(config.study_config_dir(), name, [], [])[0]
    except ParameterError:
        return None
