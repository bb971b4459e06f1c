"""``python -m rths_engine.warm``: compile the fast engine's kernels into numba's cache, once per change of them.

`./run` calls it when it prepares the venv, so that the first `rths paper` (whose platform runs go
through the rig's kernel) or `rths sweep` loads the kernels in a second instead of compiling them
for minutes. A kernel already cached for the code as it is loads and is run on a few samples only.
"""

from __future__ import annotations

import sys
import time

from rths_common import config
from rths_engine.fast import simulate
from rths_engine.fast_rig import simulate_rig

SHORT = ('run.t_stop=0.001',)
"""A few samples: enough to compile a kernel for the argument types of the study's runs."""


def warm() -> list[str]:
    """Run each kernel on the study's configuration for a few samples (compiled where not yet cached)."""
    done = []
    study = config.study_config_dir()
    for label, scenario, overrides in (('the Cartesian loop', 'npc', ()),
                                       ('the rig, lag servo', 'npc', ('run.rig=stewart', 'stewart.servo=lag',
                                                                       'safety.enabled=false')),
                                       ('the rig, cascade servo', 'npc', ('run.rig=stewart', 'stewart.servo=cascade',
                                                                           'safety.enabled=true'))):
        params, _ = config.resolve(study, scenario, [], [*SHORT, *overrides])
        start = time.perf_counter()
        simulate_rig(params) if params.run.rig == 'stewart' else simulate(params)
        done.append(f'{label}: {time.perf_counter() - start:.1f} s')
    return done


def main() -> None:
    """Print each kernel's time (minutes where it compiled, about a second where it was cached)."""
    print('compiling the fast engine\'s kernels where numba\'s cache lacks them (2-4 min the first time)',
          file=sys.stderr, flush=True)
    print('kernels ready: ' + '; '.join(warm()), file=sys.stderr)


if __name__ == '__main__':
    main()
