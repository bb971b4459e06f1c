"""``python -m rths_engine.warm``: compile the fast engine's kernels into numba's cache, once per change of them.

`./run` calls it when it prepares the venv, so that the first `rths paper` (whose platform runs go
through the rig's kernel) or `rths sweep` loads the kernels in a second instead of compiling them
for minutes, and a distributed platform run's driver (its compiled exchange and the sim backend's
virtual rig, `rths_stewart.driver_compiled` and `rths_stewart.rig_twin`) starts without compiling.
A kernel already cached for the code as it is loads and is run on a few samples only. The kernels
compile in processes at once (numba compiles on one CPU).
"""

from __future__ import annotations

import multiprocessing
import sys
import time
from concurrent.futures import ProcessPoolExecutor

from rths_common import config
from rths_engine.fast import simulate
from rths_engine.fast_rig import simulate_rig
from rths_stewart.driver_compiled import load_compiled_driver
from rths_stewart.rig_twin import load_compiled

SHORT = ('run.t_stop=0.001',)
"""A few samples: enough to compile a kernel for the argument types of the study's runs."""


KERNELS: tuple[tuple[tuple[str, tuple[str, ...]], ...], ...] = (
    (('the Cartesian loop', ()),),
    (('the rig, lag servo', ('run.rig=stewart', 'stewart.servo=lag', 'safety.enabled=false')),
     ('the rig, cascade servo', ('run.rig=stewart', 'stewart.servo=cascade', 'safety.enabled=true'))))
"""(label, overrides of the npc scenario) of each run, by kernel: one process per kernel, its runs in turn."""


def warm_one(runs: tuple[tuple[str, tuple[str, ...]], ...]) -> list[str]:
    """Run one kernel on the study's configurations for a few samples each (compiled where not yet cached)."""
    done = []
    study = config.study_config_dir()
    for label, overrides in runs:
        params, _ = config.resolve(study, 'npc', [], [*SHORT, *overrides])
        start = time.perf_counter()
        simulate_rig(params) if params.run.rig == 'stewart' else simulate(params)
        done.append(f'{label}: {time.perf_counter() - start:.1f} s')
    return done


def warm_twin() -> list[str]:
    """The stewart_driver's compiled exchange and the sim backend's virtual rig (the driver's and rig_emulator's)."""
    start = time.perf_counter()
    load_compiled_driver()
    middle = time.perf_counter()
    load_compiled()
    return [f'the driver\'s exchange: {middle - start:.1f} s', f'the virtual rig: {time.perf_counter() - middle:.1f} s']


def warm() -> list[str]:
    """Every kernel warmed, each in a process of its own (spawned: numba is not forked), all at once."""
    with ProcessPoolExecutor(len(KERNELS) + 1, mp_context=multiprocessing.get_context('spawn')) as pool:
        twin = pool.submit(warm_twin)
        return [line for lines in pool.map(warm_one, KERNELS) for line in lines] + twin.result()


def main() -> None:
    """Print each kernel's time (minutes where it compiled, about a second where it was cached)."""
    print('compiling the fast engine\'s kernels where numba\'s cache lacks them (2-4 min the first time)',
          file=sys.stderr, flush=True)
    print('kernels ready: ' + '; '.join(warm()), file=sys.stderr)


if __name__ == '__main__':
    main()
