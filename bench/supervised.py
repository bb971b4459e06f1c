"""The platform study's supervised run (`rths paper`'s no_npc_supervised) as its folder, this checkout against another.

Each run is a process of its own that imports the checkout's packages from its src/, loads the rig
kernel (numba's cache) with 0.01 s of the unsupervised run, then writes the supervised run's folder
as `rths paper` does (`cli_runs.simulate_one`, ``fast=True``: the compiled rig engine where it gives
the folder whole, else the scalar engine) and reports its CPU and wall seconds. The two checkouts
run alternately, --repeat times each; their folders are compared (every file byte for byte, the
summary but for its wall time, the job marker but for its times). The load average before and
after says how busy the machine was.

    .venv/bin/python bench/supervised.py --baseline /tmp/base [--repeat 2]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from baseline import PACKAGES, ROOT

RUN = """
import json, sys, time
root, out = sys.argv[1], sys.argv[2]
sys.path[:0] = [f'{root}/src/{p}' for p in sys.argv[3:]]
from pathlib import Path
from rths_analysis.platform_study import THROUGH_ACTUATOR, platform_runs
from rths_bringup.cli_runs import simulate_one
from rths_common import config
from rths_engine.fast_rig import simulate_rig
run = [r for r in platform_runs(THROUGH_ACTUATOR) if r.supervised][0]
params, _ = config.resolve(Path(root) / 'config', run.scenario, [], run.overrides())
warm, _ = config.resolve(Path(root) / 'config', run.scenario, [], ['run.rig=stewart', 'safety.enabled=false',
                                                                  'run.t_stop=0.01'])
simulate_rig(warm)
wall, cpu = time.perf_counter(), time.process_time()
summary = simulate_one(params, [], run.scenario, run.overrides(), Path(out), 'mcap', True, quiet=True, fast=True,
                       silent=True)
print(json.dumps([time.process_time() - cpu, time.perf_counter() - wall, summary.status, summary.samples]))
"""
TIMED = ('wall_time_s', 'real_time_factor', 'started', 'ended')


def load() -> str:
    """The 1, 5 and 15 minute load averages."""
    return ' '.join(Path('/proc/loadavg').read_text().split()[:3])


def folder_run(root: Path, out: Path) -> tuple[float, float, str, int]:
    """CPU and wall seconds of the supervised run's folder written by the checkout ``root``, its status and samples."""
    done = subprocess.run([sys.executable, '-c', RUN, str(root), str(out), *PACKAGES], cwd='/', check=True,
                          capture_output=True, text=True, timeout=900)
    cpu, wall, status, samples = json.loads(done.stdout.splitlines()[-1])
    return float(cpu), float(wall), str(status), int(samples)


def same_folder(a: Path, b: Path) -> bool:
    """Every file byte for byte, the summary and the job marker but for their times."""
    files = sorted(p.relative_to(a) for p in a.rglob('*') if p.is_file())
    if files != sorted(p.relative_to(b) for p in b.rglob('*') if p.is_file()):
        return False
    for file in files:
        if file.name in ('summary.json', '.rths-job'):  # the summary's and the job marker's times aside
            x, y = (json.loads((root / file).read_text()) for root in (a, b))
            if {k: v for k, v in x.items() if k not in TIMED} != {k: v for k, v in y.items() if k not in TIMED}:
                return False
        elif (a / file).read_bytes() != (b / file).read_bytes():
            return False
    return True


def main() -> None:
    """Both checkouts alternately; the medians and their ratio."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--baseline', type=Path, required=True)
    parser.add_argument('--repeat', type=int, default=2)
    args = parser.parse_args()
    roots = {'baseline': args.baseline.resolve(), 'this': ROOT}
    print(f'load average before: {load()}')
    cpu: dict[str, list[float]] = {name: [] for name in roots}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            for name, root in roots.items():
                seconds, wall, status, samples = folder_run(root, Path(tmp) / f'{name}{i}')
                cpu[name].append(seconds)
                print(f'{name:9} CPU {seconds:6.2f} s  wall {wall:6.2f} s  {status} after {samples} samples')
        equal = all(same_folder(Path(tmp) / f'baseline{i}', Path(tmp) / f'this{i}') for i in range(args.repeat))
    print(f'load average after:  {load()}')
    base, this = statistics.median(cpu['baseline']), statistics.median(cpu['this'])
    print(f'supervised run, median CPU: baseline {base:.2f} s, this {this:.2f} s ({base / this:.1f}x); '
          f'the folders equal: {equal}')


if __name__ == '__main__':
    main()
