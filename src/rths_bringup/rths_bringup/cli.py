"""The ``rths`` command: simulate, run the distributed loop, analyse, plot, report, replay."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

from rths_bringup import config
from rths_bringup.compare import compare_bags
from rths_bringup.launcher import NODES, LaunchError, launch
from rths_bringup.progress import console, sample_progress
from rths_bringup.runs import RunDirError, Summary, create_run_dir, simulate
from rths_common.params import SCHEMA, ParameterError, Parameters, to_yaml

F = TypeVar('F', bound=Callable[..., Any])

STUDY_SCENARIOS = ('reference', 'no_npc', 'npc', 'high_damping', 'high_damping_reference')
"""The study's runs (MODEL.md §10), each with the reference it is compared against."""


class UsageFailure(click.ClickException):
    """A refused input: printed without a traceback, exit status 2."""

    exit_code = 2


def parameter_options(func: F) -> F:
    """--scenario, --params-file, --set, --config-dir."""
    options = [
        click.option('--scenario', '-s', help='scenario overlay: a name in config/scenarios/ or a .yaml path'),
        click.option('--params-file', 'params_files', multiple=True, type=click.Path(path_type=Path, dir_okay=False),
                     help='another ROS 2 parameter file on top (repeatable)'),
        click.option('--set', 'overrides', multiple=True, metavar='KEY=VALUE',
                     help='override one parameter, e.g. --set npc.g_p=400 or --set transfer.delay=[0,2,0]'),
        click.option('--config-dir', type=click.Path(path_type=Path, file_okay=False),
                     help='folder with paper.yaml and scenarios/ (default ./config)'),
    ]
    for option in reversed(options):
        func = option(func)
    return func


def resolve_parameters(scenario: str | None, params_files: tuple[Path, ...], overrides: tuple[str, ...],
                       config_dir: Path | None) -> tuple[Parameters, list[Path]]:
    """Parameters of the options, or a clean refusal naming every wrong key."""
    try:
        return config.resolve(config.config_dir(config_dir), scenario, list(params_files), list(overrides))
    except ParameterError as err:
        raise UsageFailure(str(err)) from err


def _report(summary: Summary, out: Path) -> None:
    style = 'green' if summary.finished else 'red'
    console.print(f'[{style}]{summary.scenario}: {summary.status}[/] - {summary.samples}/{summary.samples_expected} '
                  f'samples in {summary.wall_time_s:.2f} s ({summary.real_time_factor:.2f}x real time) -> {out}')
    if summary.reason:
        console.print(f'  {summary.reason}')


def run_options(func: F) -> F:
    """--out, --storage, --overwrite."""
    options = [
        click.option('--out', '-o', required=True, type=click.Path(path_type=Path, file_okay=False),
                     help='run folder to create'),
        click.option('--storage', type=click.Choice(['mcap', 'sqlite3']), default='mcap', show_default=True,
                     help='rosbag2 storage of the bag'),
        click.option('--overwrite', is_flag=True, help='replace an existing run folder'),
    ]
    for option in reversed(options):
        func = option(func)
    return func


@click.group(context_settings={'help_option_names': ['-h', '--help'], 'max_content_width': 100})
def main() -> None:
    """Real-time hybrid substructuring test bench on ROS 2: the planar foot-prosthesis study."""


@main.command()
@parameter_options
@run_options
def sim(scenario: str | None, params_files: tuple[Path, ...], overrides: tuple[str, ...], config_dir: Path | None,
        out: Path, storage: str, overwrite: bool) -> None:
    """Run a scenario in process (no ROS) into a run folder: bag/, params.yaml, summary.json."""
    params, files = resolve_parameters(scenario, params_files, overrides, config_dir)
    summary = simulate_one(params, files, scenario or 'paper', list(overrides), out, storage, overwrite)
    sys.exit(0 if summary.finished else 1)


def simulate_one(params: Parameters, files: list[Path], scenario: str, overrides: list[str], out: Path,
                 storage: str, overwrite: bool) -> Summary:
    """One in-process run with progress on the terminal."""
    try:
        create_run_dir(out, overwrite)
    except RunDirError as err:
        raise UsageFailure(str(err)) from err
    with sample_progress(scenario, params.run.steps + 1, params.run.dt) as progress:
        summary = simulate(params, out, scenario=scenario, storage=storage,  # type: ignore[arg-type]
                           parameter_files=[str(f) for f in files], overrides=overrides, progress=progress)
    _report(summary, out)
    return summary


@main.command()
@parameter_options
@run_options
@click.option('--domain-id', type=int, help='ROS_DOMAIN_ID of the run (default: one no other rths run holds)')
@click.option('--namespace', default='/rths', show_default=True, help='namespace of the loop\'s nodes and topics')
@click.option('--node', 'replace', multiple=True, metavar='NAME=COMMAND',
              help='start NAME with COMMAND instead (e.g. a real Stewart-platform driver for transfer_node); '
                   'the run\'s --ros-args are appended')
def run(scenario: str | None, params_files: tuple[Path, ...], overrides: tuple[str, ...], config_dir: Path | None,
        out: Path, storage: str, overwrite: bool, domain_id: int | None, namespace: str,
        replace: tuple[str, ...]) -> None:
    """Run a scenario through the distributed ROS 2 graph: four node processes and a recorder."""
    params, files = resolve_parameters(scenario, params_files, overrides, config_dir)
    replacements = dict(_assignment(r) for r in replace)
    summary = run_one(params, files, scenario or 'paper', list(overrides), out, storage, overwrite, domain_id,
                      namespace, replacements)
    sys.exit(0 if summary.finished else 1)


def _assignment(text: str) -> tuple[str, str]:
    name, sep, command = text.partition('=')
    if not sep or name not in NODES or not command.strip():
        raise UsageFailure(f'--node {text!r}: expected NAME=COMMAND with NAME one of {", ".join(NODES)}')
    return name, command


def run_one(params: Parameters, files: list[Path], scenario: str, overrides: list[str], out: Path, storage: str,
            overwrite: bool, domain_id: int | None = None, namespace: str = '/rths',
            replace: dict[str, str] | None = None) -> Summary:
    """One distributed run with progress on the terminal."""
    try:
        create_run_dir(out, overwrite)
    except RunDirError as err:
        raise UsageFailure(str(err)) from err
    try:
        with sample_progress(f'{scenario} (ROS 2)', params.run.steps + 1, params.run.dt) as progress:
            summary = launch(params, out, scenario=scenario, storage=storage, domain_id=domain_id,
                             namespace=namespace, parameter_files=[str(f) for f in files], overrides=overrides,
                             replace=replace, progress=progress)
    except LaunchError as err:
        raise UsageFailure(str(err)) from err
    summary.write(out)
    _report(summary, out)
    return summary


@main.command()
@click.argument('run_a', type=click.Path(path_type=Path, exists=True, file_okay=False))
@click.argument('run_b', type=click.Path(path_type=Path, exists=True, file_okay=False))
def compare(run_a: Path, run_b: Path) -> None:
    """Compare two runs' bags message for message (stamps and doubles bit for bit); exit 1 if they differ."""
    result = compare_bags(run_a, run_b)
    if result.identical:
        console.print(f'[green]identical[/]: {result.messages} messages on {len(result.topics)} topics')
        sys.exit(0)
    for diff in result.differences:
        console.print(f'[red]{diff.topic}[/]: {diff.detail}')
    sys.exit(1)


@main.command()
@parameter_options
@click.option('--describe', is_flag=True, help='list every parameter with its unit, rule and meaning')
def params(scenario: str | None, params_files: tuple[Path, ...], overrides: tuple[str, ...],
           config_dir: Path | None, describe: bool) -> None:
    """Print the resolved parameters as a ROS 2 parameter file (refusing wrong ones)."""
    if describe:
        for spec in SCHEMA.values():
            kind = spec.kind.__name__ + (' x3 (x, y, phi)' if spec.per_dof else '')
            extra = f' one of {", ".join(spec.choices)}' if spec.choices else f' {spec.rule}'
            click.echo(f'{spec.key:24} [{spec.unit or "-"}] {kind},{extra}: {spec.doc}')
        return
    resolved, _ = resolve_parameters(scenario, params_files, overrides, config_dir)
    click.echo(to_yaml(resolved), nl=False)


@main.command()
@click.option('--out', '-o', type=click.Path(path_type=Path, file_okay=False), default=Path('runs/paper'),
              show_default=True, help='folder for the runs')
@click.option('--scenarios', 'names', default=','.join(STUDY_SCENARIOS), show_default=True,
              help='comma-separated scenarios to run')
@click.option('--storage', type=click.Choice(['mcap', 'sqlite3']), default='mcap', show_default=True)
@click.option('--engine', type=click.Choice(['distributed', 'inprocess']), default='distributed', show_default=True,
              help='the four ROS 2 node processes, or the fast in-process engine')
@click.option('--set', 'overrides', multiple=True, metavar='KEY=VALUE', help='override for every scenario')
@click.option('--config-dir', type=click.Path(path_type=Path, file_okay=False))
@click.option('--overwrite', is_flag=True, help='replace existing run folders')
def paper(out: Path, names: str, storage: str, engine: str, overrides: tuple[str, ...], config_dir: Path | None,
          overwrite: bool) -> None:
    """Reproduce the study: run its scenarios, each into OUT/<scenario>."""
    chosen = [n.strip() for n in names.split(',') if n.strip()]
    resolved = {n: resolve_parameters(n, (), overrides, config_dir) for n in chosen}  # refuse before running
    one = simulate_one if engine == 'inprocess' else run_one
    failed = [name for name, (params, files) in resolved.items()
              if not one(params, files, name, list(overrides), out / name, storage, overwrite).finished]
    if failed:
        console.print(f'[red]not finished: {", ".join(failed)}[/]')
    sys.exit(1 if failed else 0)
