"""CPU seconds of one run of the scalar engine of another checkout, beside this one's, for the benches' --baseline.

Each run is a process of its own that imports the checkout's packages from its src/ (so two checkouts
compare in the same minutes), warms the engine with 100 samples, then times a whole run.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('rths_common', 'rths_num', 'rths_safety', 'rths_transfer', 'rths_exp', 'rths_npc', 'rths_comp',
            'rths_stewart', 'rths_engine', 'rths_analysis', 'rths_bringup')
"""The packages a run imports (a checkout older than one of them merely lacks its folder)."""
TIMED = """
import json, sys, time
root, scenario, overrides = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
sys.path[:0] = [f'{root}/src/{p}' for p in sys.argv[4:]]
from pathlib import Path
from rths_common import config
from rths_engine.engine import Simulation
params, _ = config.resolve(Path(root) / 'config', scenario, [], overrides)
Simulation(params).run(100)
start = time.process_time()
Simulation(params).run()
print(time.process_time() - start)
"""


SWEEP = """
import json, multiprocessing, os, sys, tempfile, time
root, overrides, grid, criteria = sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3]), sys.argv[4] == '1'
sys.path[:0] = [f'{root}/src/{p}' for p in sys.argv[5:]]
from pathlib import Path
from rths_common import config
from rths_engine.fast_rig import simulate_loop
from rths_study.spec import plan
from rths_study.sweep import run_sweep
params, _ = config.resolve(Path(root) / 'config', 'npc', [], overrides)
cells = plan(params, grid, []).cells
simulate_loop(cells[0].params)
wall, cpu = time.perf_counter(), time.process_time()
for cell in cells:
    simulate_loop(cell.params)
fast = [time.perf_counter() - wall, time.process_time() - cpu]
with tempfile.TemporaryDirectory() as folder:
    before = os.times()
    wall = time.perf_counter()
    run_sweep(plan(params, grid, []), Path(folder), jobs=2, overwrite=True, **({} if criteria else {'criteria': False}))
    sweep = [time.perf_counter() - wall]
    while multiprocessing.active_children():  # the workers reaped: their CPU in os.times()
        time.sleep(0.01)
    after = os.times()
    sweep.append(sum(after[:4]) - sum(before[:4]))
print(json.dumps([*fast, *sweep, len(cells) * params.run.t_stop]))
"""


def sweep_seconds(root: Path, overrides: Sequence[str], grid: Sequence[str],
                  criteria: bool = True) -> tuple[float, ...]:
    """The checkout ``root``'s fast engine over a sweep's cells in one process and the sweep on two
    (`rths_study.sweep.run_sweep`, its pool started in the timing as by ``rths sweep``; ``criteria=False``
    as ``--no-criteria``), each's wall and CPU seconds (the sweep's: its parent's and workers'), and the
    simulated seconds."""
    done = subprocess.run([sys.executable, '-c', SWEEP, str(root), json.dumps(list(overrides)), json.dumps(list(grid)),
                           '1' if criteria else '0', *PACKAGES, 'rths_study'], cwd='/', check=True,
                          capture_output=True, text=True, timeout=900)
    return tuple(float(v) for v in json.loads(done.stdout.splitlines()[-1]))


def cpu_seconds(root: Path, scenario: str, overrides: Sequence[str] = ()) -> float:
    """CPU seconds of one complete run of the engine of the checkout ``root``, in a process of its own."""
    done = subprocess.run([sys.executable, '-c', TIMED, str(root), scenario, json.dumps(list(overrides)), *PACKAGES],
                          cwd='/', check=True, capture_output=True, text=True, timeout=900)
    return float(done.stdout.split()[-1])


def interleaved(label: str, baseline: Path, scenario: str, overrides: Sequence[str], runs: int) -> None:
    """Print the median CPU seconds of this checkout's run and the baseline's, run alternately, and their ratio."""
    times: dict[str, list[float]] = {'this': [], 'baseline': []}
    for _ in range(runs):
        times['baseline'].append(cpu_seconds(baseline, scenario, overrides))
        times['this'].append(cpu_seconds(ROOT, scenario, overrides))
    this, base = statistics.median(times['this']), statistics.median(times['baseline'])
    print(f'  {label:24} this {this:.3f} s, baseline {base:.3f} s: ratio {this / base:.3f} '
          f'(spread {min(times["this"]):.3f}-{max(times["this"]):.3f} against '
          f'{min(times["baseline"]):.3f}-{max(times["baseline"]):.3f})')
