"""The fast engine on the Stewart platform's loop against the scalar engine, both measured in this one run.

For each platform run of the study (`rths paper --platform`: no_npc, npc, high_damping with the lag and
the cascade servo, and no_npc with the supervisor until it holds near 2.84 s), the wall seconds of
the scalar engine (`Simulation`) and of the fast engine (`simulate_rig`, best of --repeat, its kernel
loaded from numba's cache beforehand), whether their rows are equal bit for bit, and the ratio. The
load average before and after says how busy the shared machine was.

With ``--baseline DIR`` (another checkout) it also times the scalar engine on the platform (1 s of
no_npc per servo) of both checkouts, interleaved, each run in its own process, as CPU seconds.

    .venv/bin/python bench/fast_rig.py [--repeat 3] [--t-stop 4.0] [--baseline DIR]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
from baseline import interleaved

from rths_analysis.platform_study import THROUGH_ACTUATOR, platform_runs
from rths_common import config
from rths_engine.engine import Simulation
from rths_engine.fast_rig import simulate_rig


def load() -> str:
    """The 1, 5 and 15 minute load averages."""
    return ' '.join(Path('/proc/loadavg').read_text().split()[:3])


def against_baseline(baseline: Path, repeat: int) -> None:
    """This checkout's scalar engine on the platform against the baseline's, interleaved."""
    print(f'\nscalar engine on the platform, CPU seconds of 1 s, this checkout against {baseline}:')
    for servo in ('lag', 'cascade'):
        overrides = ['run.rig=stewart', f'stewart.servo={servo}', 'safety.enabled=false', 'run.t_stop=1.0']
        interleaved(f'no_npc/{servo}', baseline, 'no_npc', overrides, repeat)


def main() -> None:
    """One line per platform run, then the range of the ratios."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--t-stop', type=float, default=4.0)
    parser.add_argument('--baseline', type=Path, help='another checkout to compare the scalar engine with')
    parser.add_argument('--baseline-only', action='store_true', help='only the comparison with --baseline')
    args = parser.parse_args()
    if args.baseline and args.baseline_only:
        against_baseline(args.baseline.resolve(), args.repeat)
        return
    print(f'load average before: {load()} ({os.cpu_count()} CPUs)')
    start = time.perf_counter()
    first = platform_runs(THROUGH_ACTUATOR)[0]
    simulate_rig(config.resolve(config.config_dir(), first.scenario, [], [*first.overrides(), 'run.t_stop=0.01'])[0])
    print(f'fast engine: kernel compiled or loaded from the cache in {time.perf_counter() - start:.1f} s')
    print(f'{"run":34} {"simulated s":>11} {"scalar s":>9} {"fast s":>8} {"ratio":>7}  equal')
    ratios = []
    for run in platform_runs(THROUGH_ACTUATOR):
        overrides = [*run.overrides(), f'run.t_stop={args.t_stop}']
        params, _ = config.resolve(config.config_dir(), run.scenario, [], overrides)
        begin = time.perf_counter()
        sim = Simulation(params)
        rows = sim.run()
        scalar = time.perf_counter() - begin
        fast_s = []
        for _ in range(args.repeat):
            begin = time.perf_counter()
            fast = simulate_rig(params)
            fast_s.append(time.perf_counter() - begin)
        expected = np.array([[v for part in row for v in part] for row in rows])
        equal = fast.rows.shape == expected.shape and bool(np.array_equal(fast.rows, expected))
        simulated = sim.samples * params.run.dt
        ratios.append(scalar / min(fast_s))
        print(f'{run.label:34} {simulated:11.2f} {scalar:9.2f} {min(fast_s):8.3f} {ratios[-1]:6.0f}x  {equal}')
    print(f'load average after:  {load()}')
    print(f'the fast engine is {min(ratios):.0f}x to {max(ratios):.0f}x the scalar engine on the platform')
    if args.baseline:
        against_baseline(args.baseline.resolve(), args.repeat)


if __name__ == '__main__':
    main()
