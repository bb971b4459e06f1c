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
