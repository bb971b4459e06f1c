"""Fast-engine throughput against the scalar engine, both measured in this one run (issue 15.1).

Throughput = simulated seconds per wall second. Target: the fast engine at least 100 (about 25x
the scalar engine), goal 1000, on this 2-core machine. Printed: the scalar engine on the npc
scenario; the fast engine in one process on --runs different runs (G_p swept, so no two are the
same; every run finishes its 4 s, none diverges); the same runs as a whole `rths sweep` on two
local processes, which also computes each cell's reference run and measures, with the J-criteria
(as `rths sweep`) and without them (as `rths sweep --no-criteria` and `rths tune`), alternately: each
against the kernel alone in one process by the wall clock, and by the CPU (twice the kernel's CPU per
run against the sweep's, parent and workers: the ratio two otherwise idle CPUs would give). The load
average before and after says how busy the shared machine was.

With ``--baseline DIR`` (another checkout, e.g. ``git worktree add --detach /tmp/before REV``) the fast
engine in one process and the sweep on two are timed again for this checkout and the baseline,
alternately, each in a process of its own that imports its checkout's packages (`baseline.sweep_seconds`),
so that both are measured in the same minutes on the same machine.

With ``--platform`` the runs are the Stewart platform's loop (``run.rig=stewart``, the lag servo,
the supervisor off): the fast engine's rig kernel against the scalar engine on the platform.

    .venv/bin/python bench/sweep.py [--runs 32] [--repeat 3] [--platform] [--baseline DIR]
"""

from __future__ import annotations

import argparse
import functools
import multiprocessing
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from baseline import sweep_seconds

from rths_common import config
from rths_engine.engine import Simulation
from rths_engine.fast_rig import simulate_loop as simulate
from rths_study.spec import plan
from rths_study.sweep import run_sweep


def load() -> str:
    """The 1, 5 and 15 minute load averages."""
    return ' '.join(Path('/proc/loadavg').read_text().split()[:3])


def main() -> None:
    """Print each throughput and the ratios."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--runs', type=int, default=32)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--platform', action='store_true', help="the Stewart platform's loop (run.rig=stewart)")
    parser.add_argument('--baseline', type=Path, help='another checkout to time beside this one, alternately')
    args = parser.parse_args()
    platform = ['run.rig=stewart', 'stewart.servo=lag', 'safety.enabled=false'] if args.platform else []
    base, _ = config.resolve(config.config_dir(), 'npc', [], platform)
    t_stop = base.run.t_stop
    print(f'load average before: {load()} ({os.cpu_count()} CPUs)')
    scalar = min(_timed(lambda: Simulation(base).run()) for _ in range(args.repeat))
    scalar_tp = t_stop / scalar
    print(f'scalar engine:            {scalar:8.3f} s per run   {scalar_tp:8.1f} simulated s per wall s')
    grid = [f'npc.g_p=lin(400,1600,{args.runs})']
    p = plan(base, grid, [])
    simulate(p.cells[0].params)  # compiled (or loaded from numba's cache) before timing
    fast, fast_cpu = (min(t) for t in zip(*(_timed_cpu(lambda: [simulate(c.params) for c in p.cells])
                                            for _ in range(args.repeat)), strict=True))
    fast_tp = len(p.cells) * t_stop / fast
    print(f'fast engine, 1 process:   {fast / len(p.cells):8.4f} s per run   {fast_tp:8.1f} simulated s per wall s'
          f'   {fast_tp / scalar_tp:6.1f}x the scalar engine')
    timed: dict[bool, list[tuple[float, float]]] = {True: [], False: []}
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(args.repeat):  # with and without the criteria alternately: the same minutes' load
            for criteria in (True, False):
                timed[criteria].append(_timed_cpu(functools.partial(run_sweep, p, Path(folder), jobs=2,
                                                                    overwrite=True, criteria=criteria)))
    sweep_tp = 0.0
    for criteria, label in ((True, 'with the J-criteria'), (False, 'without (--no-criteria)')):
        sweep, sweep_cpu = (min(t) for t in zip(*timed[criteria], strict=True))
        throughput = len(p.cells) * t_stop / sweep
        sweep_tp = max(sweep_tp, throughput)
        print(f'rths sweep, 2 processes:  {sweep / len(p.cells):8.4f} s per run   {throughput:8.1f} simulated s per '
              f'wall s   {throughput / scalar_tp:6.1f}x the scalar engine, {fast / sweep:.2f}x the kernel in 1 '
              f'process; CPU {1e3 * sweep_cpu / len(p.cells):5.1f} ms per run ({2 * fast_cpu / sweep_cpu:.2f}x on 2 '
              f'idle CPUs)  {label}')
    print(f'kernel CPU {1e3 * fast_cpu / len(p.cells):5.1f} ms per run; load average after:  {load()}')
    best = max(fast_tp, sweep_tp)
    verdict = 'goal met' if best >= 1000 else 'target met' if best >= 100 else 'target NOT met'
    print(f'throughput {best:.0f} simulated s per wall s: {verdict} (target 100, goal 1000)')
    if args.baseline:
        against_baseline(args.baseline.resolve(), platform, grid, args.repeat)


def against_baseline(baseline: Path, overrides: list[str], grid: list[str], repeat: int) -> None:
    """This checkout's sweep and the baseline's, each in a process of its own, alternately: throughputs, ratios.

    With the J-criteria (``rths sweep``) and without (``--no-criteria``). Besides the wall clock's ratio,
    the CPU's: twice the kernel's CPU per run against the sweep's (parent and workers) per run, the ratio
    two otherwise idle CPUs would give, robust to the load; and the sweep's CPU per simulated second.
    """
    root = Path(__file__).resolve().parents[1]
    runs = len(plan(config.resolve(config.config_dir(), 'npc', [], overrides)[0], grid, []).cells)
    print(f'\nthis checkout against {baseline}, alternately, {repeat} each (simulated s per wall s; CPU per run):')
    seen: dict[tuple[bool, str], list[tuple[float, float, float]]] = {}
    for _ in range(repeat):
        for criteria in (True, False):
            for label, checkout in (('baseline', baseline), ('this', root)):
                fast, fast_cpu, sweep, sweep_cpu, simulated = sweep_seconds(checkout, overrides, grid, criteria)
                seen.setdefault((criteria, label), []).append((fast / sweep, 2 * fast_cpu / sweep_cpu,
                                                               1e3 * sweep_cpu / simulated))
                kind = 'criteria' if criteria else 'none    '
                print(f'  {label:8} {kind}  1 process {simulated / fast:6.1f}, sweep on 2 {simulated / sweep:6.1f} '
                      f'({fast / sweep:.2f}x);  CPU per run: kernel {1e3 * fast_cpu / runs:5.1f} ms, sweep '
                      f'{1e3 * sweep_cpu / runs:5.1f} ms ({2 * fast_cpu / sweep_cpu:.2f}x on 2 idle CPUs) {load()}')
    for (criteria, label), seen_ in seen.items():
        print(f'  {label:8} {"with" if criteria else "without":7} the criteria, median: the sweep against the kernel '
              f'{statistics.median(w for w, _, _ in seen_):.2f}x by the wall clock, '
              f'{statistics.median(c for _, c, _ in seen_):.2f}x by CPU; the sweep\'s CPU '
              f'{statistics.median(s for _, _, s in seen_):.2f} ms per simulated s')


def _timed(work: Callable[[], object]) -> float:
    start = time.perf_counter()
    work()
    return time.perf_counter() - start


def _timed_cpu(work: Callable[[], object]) -> tuple[float, float]:
    """Wall seconds and CPU seconds of this process and its reaped children (a sweep's workers)."""
    before, start = os.times(), time.perf_counter()
    work()
    wall = time.perf_counter() - start
    while multiprocessing.active_children():  # the workers reaped: their CPU in os.times()
        time.sleep(0.01)
    after = os.times()
    return wall, sum(after[:4]) - sum(before[:4])


if __name__ == '__main__':
    main()
