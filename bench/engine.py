"""In-process engine speed: real-time factor (simulated s per wall s) of each scenario, with and without the bag.

Targets, on a 2-core machine: the engine alone at least 10x real time (4 s in under 0.4 s); the run
with its full bag under 5 s (goal: under 2 s). Each figure is the best of --repeat runs, all
measured in this one process, so that the numbers compare with each other.

With ``--baseline DIR`` (another checkout of the project, e.g. ``git worktree add /tmp/before REV``)
it also times the engine alone of both checkouts, interleaved, each run in its own process, as
CPU seconds (less disturbed by other load than wall time): the ratio says whether a change made
the engine slower, measured in this one run.

    .venv/bin/python bench/engine.py [--repeat 3] [--scenarios reference,no_npc,npc,high_damping] [--baseline DIR]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from baseline import interleaved

from rths_bringup.runs import create_run_dir, simulate
from rths_common import config
from rths_engine.engine import Simulation


def engine_alone(scenario: str) -> float:
    """Wall seconds of one complete run, no bag."""
    params, _ = config.resolve(config.config_dir(), scenario, [], [])
    start = time.perf_counter()
    Simulation(params).run()
    return time.perf_counter() - start


def with_bag(scenario: str, storage: str, folder: Path) -> float:
    """Wall seconds of `rths sim` without the terminal: engine, bag, params.yaml, summary.json."""
    params, files = config.resolve(config.config_dir(), scenario, [], [])
    out = folder / f'{scenario}-{storage}'
    create_run_dir(out, overwrite=True)
    start = time.perf_counter()
    summary = simulate(params, out, scenario=scenario, storage=storage,  # type: ignore[arg-type]
                       parameter_files=[str(f) for f in files], overrides=[])
    elapsed = time.perf_counter() - start
    assert summary.finished, summary.reason
    return elapsed


def against_baseline(baseline: Path, scenarios: list[str], repeat: int) -> None:
    """This checkout's engine against the baseline's, interleaved, CPU seconds per run."""
    print(f'\nengine alone, CPU seconds, this checkout against {baseline} ({repeat * 2 + 1} interleaved runs each):')
    for scenario in scenarios:
        interleaved(scenario, baseline, scenario, [], repeat * 2 + 1)


def main() -> None:
    """Print one line per scenario, then the verdict on the targets."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--scenarios', default='reference,no_npc,npc,high_damping')
    parser.add_argument('--baseline', type=Path, help='another checkout to compare the engine with, in this run')
    args = parser.parse_args()
    simulated = 4.0
    print(f'{"scenario":24} {"engine s":>9} {"RTF":>7} {"+mcap s":>8} {"RTF":>6} {"+sqlite3 s":>10} {"RTF":>6}')
    worst_engine = worst_bag = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for scenario in args.scenarios.split(','):
            alone = min(engine_alone(scenario) for _ in range(args.repeat))
            mcap = min(with_bag(scenario, 'mcap', Path(tmp)) for _ in range(args.repeat))
            sqlite = min(with_bag(scenario, 'sqlite3', Path(tmp)) for _ in range(args.repeat))
            worst_engine, worst_bag = max(worst_engine, alone), max(worst_bag, mcap, sqlite)
            print(f'{scenario:24} {alone:9.3f} {simulated / alone:6.1f}x {mcap:8.3f} {simulated / mcap:5.2f}x '
                  f'{sqlite:10.3f} {simulated / sqlite:5.2f}x')
    print(f'engine alone: slowest {worst_engine:.3f} s = {simulated / worst_engine:.1f}x real time '
          f'(target >= 10x: {"met" if simulated / worst_engine >= 10 else "NOT met"})')
    print(f'with the bag: slowest {worst_bag:.3f} s (target < 5 s: {"met" if worst_bag < 5 else "NOT met"}; '
          f'goal < 2 s: {"met" if worst_bag < 2 else "not yet"})')
    if args.baseline:
        against_baseline(args.baseline.resolve(), args.scenarios.split(','), args.repeat)


if __name__ == '__main__':
    main()
