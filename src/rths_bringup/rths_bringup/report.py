"""How results are shown: the analysis table on the terminal, and the study's report (report.md, report.html)."""

from __future__ import annotations

import base64
import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from rich.table import Table

from rths_bringup.analysis import DofAnalysis, RunAnalysis
from rths_bringup.findings import Finding
from rths_bringup.progress import results as console

UNITS = {'x': ('mm', 1e3), 'y': ('mm', 1e3), 'phi': ('mrad', 1e3)}


def _number(value: float | None, scale: float = 1.0, digits: int = 3) -> str:
    if value is None or math.isnan(value):
        return '-'
    return f'{value * scale:.{digits}g}'


def analysis_table(result: RunAnalysis) -> Table:
    """One row per measure, one column per DoF (lengths in mm, angles in mrad)."""
    title = f'{result.run}: {result.samples} samples, {result.duration_s:.4g} s'
    if result.reference:
        title += f', against {result.reference}'
    table = Table(title=title, title_justify='left')
    table.add_column('measure')
    for dof in result.dofs:
        table.add_column(dof, justify='right')
    for label, cells in metric_rows(result, digits=3):
        table.add_row(label, *cells)
    return table


def print_analysis(result: RunAnalysis) -> None:
    """The table and the contact timeline on the terminal."""
    console.print(analysis_table(result))
    if result.truncated:
        console.print(f'[yellow]truncated: {result.truncated}[/]')
    for point, events in result.contact.items():
        console.print(f'  {point}: first contact {_number(events.first_contact_s, digits=5)} s, last '
                      f'{_number(events.last_contact_s, digits=5)} s, {events.touchdowns} touchdowns')
    if not result.contact:
        console.print('  contact timeline: needs exp.l (no params.yaml beside the bag; pass --params)')


REFERENCE_OF = {'no_npc': 'reference', 'npc': 'reference', 'high_damping': 'high_damping_reference'}
"""The reference each of the study's runs is compared with (MODEL.md §10)."""


def _md_number(value: float | int | None, scale: float = 1.0) -> str:
    return _number(None if value is None else float(value), scale, 4)


def metrics_markdown(results: Sequence[RunAnalysis]) -> list[str]:
    """The metrics of every run as markdown tables, one per run."""
    lines: list[str] = []
    for result in results:
        against = f' against `{result.reference}`' if result.reference else ''
        lines += [f'### `{result.run}`{against}', '', '| measure | x | y | φ |', '|---|---:|---:|---:|']
        for label, cells in metric_rows(result):
            lines.append(f'| {label} | ' + ' | '.join(cells) + ' |')
        if result.contact:
            events = ', '.join(f'{point} {_md_number(e.first_contact_s)}–{_md_number(e.last_contact_s)} s '
                               f'({e.touchdowns} touchdowns)' for point, e in result.contact.items())
            lines += ['', f'Contact: {events}.']
        if result.truncated:
            lines += ['', f'*Truncated:* {result.truncated}']
        lines.append('')
    return lines


def metric_rows(result: RunAnalysis, digits: int = 4) -> list[tuple[str, list[str]]]:
    """Label and per-DoF cells of every measure of a run, for the terminal and the report alike."""
    def cells(value: Callable[[DofAnalysis], float | None], scaled: bool) -> list[str]:
        return [_number(value(d), UNITS[dof][1] if scaled else 1.0, digits) for dof, d in result.dofs.items()]

    rows = [('RMS e_track (mm | mrad)', cells(lambda d: d.tracking.rms, True)),
            ('peak e_track (mm | mrad)', cells(lambda d: d.tracking.peak, True)),
            ('NRMS e_track', cells(lambda d: d.tracking.nrms, False)),
            ('NPeak e_track', cells(lambda d: d.tracking.npeak, False)),
            ('delay (ms)', cells(lambda d: d.delay_ms, False)),
            ('E transfer system (J)', cells(lambda d: d.transfer_energy_j, False))]
    if result.reference:
        rows += [('RMS e_ref (mm | mrad)', cells(lambda d: d.reference.rms if d.reference else None, True)),
                 ('peak e_ref (mm | mrad)', cells(lambda d: d.reference.peak if d.reference else None, True)),
                 ('NRMS e_ref', cells(lambda d: d.reference.nrms if d.reference else None, False)),
                 ('NPeak e_ref', cells(lambda d: d.reference.npeak if d.reference else None, False)),
                 ('r(e_track, e_ref)', cells(lambda d: d.error_correlation, False)),
                 ('max abs(q_N - q_N ref) (mm | mrad)', cells(lambda d: d.deviation_peak, True)),
                 ('deviation: dominant f (Hz)', cells(lambda d: d.deviation_frequency_hz, False)),
                 ('deviation: amplitude (mm | mrad)', cells(lambda d: d.deviation_amplitude, True))]
    if result.npc_enabled:
        rows.append(('E dissipated by NPC (J)', cells(lambda d: d.npc_dissipated_j, False)))
    return rows


def findings_markdown(findings: Sequence[Finding] | None, why_not: str | None) -> list[str]:
    """Each finding of MODEL.md §10 with its verdict and the numbers that decide it."""
    lines = ['## The study\'s findings', '']
    if findings is None:
        return [*lines, f'Not decided: {why_not}', '']
    for finding in findings:
        verdict = '**holds**' if finding.holds else '**does not hold**'
        numbers = ', '.join(f'{key} = {_md_number(value)}' for key, value in finding.numbers.items())
        lines += [f'{finding.number}. {finding.claim}: {verdict}.', f'   Measured: {numbers}.',
                  f'   Criteria: {"; ".join(finding.checks)}.', '']
    held = sum(f.holds for f in findings)
    lines += [f'{held} of {len(findings)} findings hold.', '']
    return lines


def write_report(out: Path, summaries: dict[str, dict[str, Any]], results: Sequence[RunAnalysis],
                 findings: Sequence[Finding] | None, why_not: str | None, figures: Sequence[Path],
                 engine: str) -> tuple[Path, Path]:
    """report.md (figures linked) and report.html (self-contained: figures embedded)."""
    lines = ['# Virtual RTHS of a planar foot prosthesis: reproduction of the study', '',
             f'Engine: {engine}. Every run is a folder beside this report (bag, params.yaml, summary.json); '
             'docs/MODEL.md gives the model and docs/ANALYSIS.md the measures.', '',
             '## Runs', '', '| run | engine | status | samples | wall time (s) | real-time factor |',
             '|---|---|---|---:|---:|---:|']
    for name, summary in summaries.items():
        lines.append(f'| `{name}` | {summary.get("engine")} | {summary.get("status")} | {summary.get("samples")} | '
                     f'{_md_number(summary.get("wall_time_s"))} | {_md_number(summary.get("real_time_factor"))} |')
    lines += ['', *findings_markdown(findings, why_not), '## Figures', '']
    for figure in figures:
        lines += [f'![{figure.stem}]({figure.relative_to(out).as_posix()})', '']
    lines += ['## Measures', '', *metrics_markdown(results)]
    text = '\n'.join(lines)
    md_path, html_path = out / 'report.md', out / 'report.html'
    md_path.write_text(text, encoding='utf-8')
    html_path.write_text(_html(text, out), encoding='utf-8')
    return md_path, html_path


def _html(markdown_text: str, out: Path) -> str:
    import markdown  # noqa: PLC0415 - only the report needs it

    body = markdown.markdown(markdown_text, extensions=['tables'])

    def embed(match: re.Match[str]) -> str:
        path = out / match.group(1)
        kind = 'svg+xml' if path.suffix == '.svg' else 'png'
        return f'src="data:image/{kind};base64,{base64.b64encode(path.read_bytes()).decode()}"'

    body = re.sub(r'src="([^"]+)"', embed, body)
    style = ('body{font-family:sans-serif;max-width:60rem;margin:2rem auto;padding:0 1rem;line-height:1.4}'
             'table{border-collapse:collapse;margin:0.5rem 0}td,th{border:1px solid #ccc;padding:2px 8px}'
             'img{max-width:100%}')
    return f'<!DOCTYPE html><html><head><meta charset="utf-8"><title>RTHS report</title>' \
           f'<style>{style}</style></head><body>{body}</body></html>\n'
