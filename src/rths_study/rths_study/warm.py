"""``python -m rths_study.warm``: compile a sweep's measures and criteria, and ILC's work between trials, once.

`reductions` and the delays' sums (`benchmark`), `ilc_compiled` (ILC's sums, learning step and poses).

`./run` calls it after `rths_engine.warm` where the sources changed, so that the first `rths sweep`
loads them in a fraction of a second instead of compiling them for some 20-45 s.
"""

from __future__ import annotations

import sys
import time

from rths_study import ilc_compiled
from rths_study.benchmark import warm


def main() -> None:
    """Compile (or load) them and say how long it took."""
    start = time.perf_counter()
    warm(criteria=True)
    print(f"the sweep's compiled measures ready: {time.perf_counter() - start:.1f} s", file=sys.stderr)
    start = time.perf_counter()
    ilc_compiled.warm()
    print(f"ILC's compiled work between trials ready: {time.perf_counter() - start:.1f} s", file=sys.stderr)


if __name__ == '__main__':
    main()
