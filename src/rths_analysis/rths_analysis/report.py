"""The study's report: report.md (figures linked) and a self-contained report.html (figures embedded).

Its sections: the conditions (`rths_analysis.report_conditions`), the runs and their measures
and the findings (`rths_analysis.report_tables`), real-time runs (`rths_analysis.realtime_report`),
the study on the Stewart platform (`rths_analysis.report_platform`), tracking compensation
(`rths_study.compensation`, its lines given).
"""

from __future__ import annotations

import base64
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from rths_analysis import realtime_report
from rths_analysis.analysis import RunAnalysis
from rths_analysis.divergence import summary_end
from rths_analysis.findings import Finding
from rths_analysis.report_conditions import conditions_markdown, provenance
from rths_analysis.report_platform import PlatformSection, platform_markdown
from rths_analysis.report_tables import findings_markdown, md_number, md_row, metrics_markdown
from rths_common.params import Parameters

STUDY_TITLE = ('A First Experience with Multidimensional Contact Real-Time Hybrid Substructuring: '
               'Toward Testing of Foot Prostheses')

REFERENCE_OF = {'no_npc': 'reference', 'npc': 'reference', 'high_damping': 'high_damping_reference'}
"""The reference each of the study's runs is compared with (docs/MODEL.md §10)."""


def write_report(out: Path, summaries: dict[str, dict[str, Any]], results: Sequence[RunAnalysis],
                 findings: Sequence[Finding] | None, why_not: str | None, figures: Sequence[Path],
                 params: Mapping[str, Parameters | None], differences: Mapping[str, list[str]],
                 captions: Mapping[str, str] | None = None, made: Mapping[str, str] | None = None,
                 platform: PlatformSection | None = None, plant_notes: Mapping[str, str] | None = None,
                 compensation: Sequence[str] = ()) -> tuple[Path, Path]:
    """report.md (figures linked) and report.html (self-contained: figures embedded), with the platform's section.

    ``plant_notes``: per run compared anyway with a reference of another plant, the words saying so.
    ``compensation``: the tracking compensation section's lines (`rths_study.compensation.section`).
    """
    made = made or provenance()
    lines = ['# Virtual RTHS of a planar foot prosthesis: reproduction of the study', '',
             f'The study: "{STUDY_TITLE}". Every run is a folder beside this report (bag, params.yaml, '
             'summary.json); docs/MODEL.md gives the model and docs/ANALYSIS.md the measures. '
             'Lengths are in mm, angles in mrad, times in s.', '',
             *other_plant_markdown(plant_notes or {}),
             *conditions_markdown(summaries, params, differences, made),
             '## Runs', '', md_row(['run', 'engine', 'status', 'samples', 'wall time (s)', 'real-time factor']),
             '|---|---|---|---:|---:|---:|']
    for name, summary in summaries.items():
        p = params.get(name)
        end = summary_end(name, summary, p.run.dt if p is not None else None)
        status = end.cell if end is not None else summary.get('status')  # 'diverged at t = 2.84 s'
        lines.append(md_row([f'`{name}`', summary.get('engine'), status, summary.get('samples'),
                           md_number(summary.get('wall_time_s')), md_number(summary.get('real_time_factor'))]))
    lines += ['', *realtime_report.report_lines(out, summaries)]  # real-time runs and supervisor stops, if any
    lines += [*findings_markdown(findings, why_not), '## Figures', '']
    for figure in figures:
        lines += [f'![{figure.stem}]({figure.relative_to(out).as_posix()})', '']
        caption = (captions or {}).get(figure.stem)
        if caption:
            lines += [f'*{caption}*', '']
    if platform is not None:
        lines += platform_markdown(platform, out)
    lines += [*compensation, '## Measures', '', *metrics_markdown(results)]
    text = '\n'.join(lines)
    md_path, html_path = out / 'report.md', out / 'report.html'
    md_path.write_text(text, encoding='utf-8')
    html_path.write_text(html_page(text, out), encoding='utf-8')
    return md_path, html_path


def other_plant_markdown(notes: Mapping[str, str]) -> list[str]:
    """A warning at the top naming each run compared (with --other-plant) against a reference of another plant."""
    if not notes:
        return []
    return ['> **Warning: compared against a reference of another plant** (`--other-plant`): every measure '
            'against the reference and every finding below compare different plants.', '>',
            *(f'> - `{name}`: {note}' for name, note in notes.items()), '']


def html_page(markdown_text: str, out: Path) -> str:
    """The report's HTML page of a Markdown text, its figures (relative to ``out``) embedded."""
    import markdown  # noqa: PLC0415 - only the report needs it

    body = markdown.markdown(markdown_text, extensions=['tables'])

    def embed(match: re.Match[str]) -> str:
        path = out / match.group(1)
        kind = 'svg+xml' if path.suffix == '.svg' else 'png'
        return f'src="data:image/{kind};base64,{base64.b64encode(path.read_bytes()).decode()}"'

    body = re.sub(r'src="([^"]+)"', embed, body)
    style = ('body{font-family:sans-serif;max-width:60rem;margin:2rem auto;padding:0 1rem;line-height:1.4}'
             'table{border-collapse:collapse;margin:0.5rem 0}td,th{border:1px solid #ccc;padding:2px 8px}'
             'img{max-width:100%}blockquote{border-left:4px solid #d33;background:#fff3f3;margin:1rem 0;'
             'padding:0.5rem 1rem}')
    return f'<!DOCTYPE html><html><head><meta charset="utf-8"><title>RTHS report</title>' \
           f'<style>{style}</style></head><body>{body}</body></html>\n'
