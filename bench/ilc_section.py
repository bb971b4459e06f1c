"""The report's tracking compensation section in one process: this checkout against a baseline's, CPU in one run.

`rths paper` runs `rths_study.compensation.section` beside its runs; here it runs alone in one
process per checkout (its sweeps in that process, as a pool of one), alternately for the baseline
and this checkout, and prints each's CPU seconds of the whole section and of ILC's trials
(`run_trials`, the two series), their ratios, the load average, and whether the two checkouts'
outputs (compensation/*.csv, every trial_NN.npy) are the same bytes.

    .venv/bin/python bench/ilc_section.py --baseline /tmp/base [--repeat 2] [--keep DIR]
"""

from __future__ import annotations

import argparse
import filecmp
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from baseline import PACKAGES, ROOT

TIMED = """
import json, sys, time
from concurrent.futures import Future
root, out = sys.argv[1], sys.argv[2]
sys.path[:0] = [f'{root}/src/{p}' for p in sys.argv[3:]]
from pathlib import Path
from rths_common import config
import rths_study.sweep as sw
import rths_study.compensation as comp

class Serial:  # the sweeps' cells in this process, so that its CPU is all of the section's
    def submit(self, fn, *a, **k):
        f = Future()
        try:
            f.set_result(fn(*a, **k))
        except BaseException as e:
            f.set_exception(e)
        return f
    def shutdown(self, *a, **k):
        pass

def local_pool(self, criteria=True):
    sw.warm(criteria)
    if self._pool is None:
        self._pool = Serial()
    return self._pool

sw.Runner._local_pool = local_pool
trials = [0.0]
inner = comp.run_trials
def timed(*a, **k):
    start = time.process_time()
    try:
        return inner(*a, **k)
    finally:
        trials[0] += time.process_time() - start
comp.run_trials = timed
base = config.resolve(config.study_config_dir(), 'npc', [], [])[0]
start = time.process_time()
with sw.Runner(jobs=1) as runner:
    comp.section(base, Path(out), runner, say=lambda _: None)
print(json.dumps([time.process_time() - start, trials[0]]))
"""


def section_cpu(root: Path, out: Path) -> tuple[float, float]:
    """CPU seconds of the section of checkout ``root`` into ``out`` in a process of its own, and of its trials."""
    done = subprocess.run([sys.executable, '-c', TIMED, str(root), str(out), *PACKAGES, 'rths_study'], cwd='/',
                          check=True, capture_output=True, text=True, timeout=1800)
    section, trials = json.loads(done.stdout.splitlines()[-1])
    return float(section), float(trials)


def differing(a: Path, b: Path) -> list[str]:
    """The section's tables and ILC's correction files that differ between the two outputs (or are in one only)."""
    names = sorted({p.relative_to(root).as_posix() for root in (a, b) for p in root.rglob('*')
                    if p.suffix == '.csv' or (p.suffix == '.npy' and p.name.startswith('trial_'))})
    return [n for n in names if not ((a / n).exists() and (b / n).exists()
                                     and filecmp.cmp(a / n, b / n, shallow=False))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--baseline', type=Path, required=True, help='a checkout of the commit to compare with')
    parser.add_argument('--repeat', type=int, default=2)
    parser.add_argument('--keep', type=Path, help="keep the sections' outputs here")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        folder = args.keep or Path(scratch)
        cpu: dict[str, list[tuple[float, float]]] = {'baseline': [], 'this': []}
        loads = [os.getloadavg()[0]]
        for k in range(args.repeat):
            for name, root in (('baseline', args.baseline), ('this', ROOT)):
                cpu[name].append(section_cpu(root, folder / f'{name}{k}'))
                loads.append(os.getloadavg()[0])
        print(f'the compensation section in one process, {args.repeat} alternate runs each, median CPU seconds '
              f'(load average {min(loads):.1f}-{max(loads):.1f}):')
        for i, what in enumerate(('the section', "ILC's trials (run_trials)")):
            base = statistics.median(c[i] for c in cpu['baseline'])
            this = statistics.median(c[i] for c in cpu['this'])
            print(f'  {what:26} baseline {base:.2f} s, this {this:.2f} s: {base / this:.2f}x '
                  f'(baseline {", ".join(f"{c[i]:.2f}" for c in cpu["baseline"])}; '
                  f'this {", ".join(f"{c[i]:.2f}" for c in cpu["this"])})')
        differ = differing(folder / 'baseline0', folder / 'this0')
        count = sum(1 for p in (folder / 'this0').rglob('*') if p.suffix in ('.csv', '.npy'))
        print(f'  outputs (tables, trial_NN.npy: {count} files): ' + ('the same bytes' if not differ else
                                                                      f'DIFFER: {", ".join(differ)}'))


if __name__ == '__main__':
    main()
