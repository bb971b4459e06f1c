"""In-process runs beside the parent's own work: `rths paper` runs the platform's while the ROS 2 runs go.

The platform's runs share nothing with the distributed ones (their own processes, folders and no
ROS), so they need not wait for them: in worker processes at a lower priority (os.nice), they take
the CPU the distributed loop leaves (its processes wait on one another every step; start-up and
shutdown wait on discovery and on processes ending) and the rest after it. Their lines are said
once the caller asks for the results, not between the distributed runs' progress.
"""

from __future__ import annotations

import multiprocessing
import threading
from collections.abc import Callable
from pathlib import Path

from rths_bringup.cli_runs import report_run, simulate_in_parallel
from rths_bringup.summary import Summary
from rths_common.params import Parameters

NICENESS = 5
"""The workers' niceness beside the distributed runs: a weight of about a third of theirs when both want a CPU."""


class RunsAside:
    """`simulate_in_parallel` of ``runs`` in a thread of this process, started at once; `results` waits for it."""

    def __init__(self, runs: dict[str, tuple[Parameters, list[Path], str, list[str], Path]], storage: str,
                 fast: bool = True, niceness: int = NICENESS,
                 ended: Callable[[str, Summary], None] | None = None) -> None:
        """``ended`` is told each run's label and summary as it ends (in this thread, not the caller's)."""
        self._runs = runs
        self._ended = ended
        self._stop = multiprocessing.get_context('spawn').Event()
        self._done: dict[str, Summary] = {}
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._work, args=(storage, fast, niceness), name='runs aside',
                                        daemon=True)
        self._thread.start()

    def _work(self, storage: str, fast: bool, niceness: int) -> None:
        try:
            self._done = simulate_in_parallel(self._runs, storage, fast, self._stop, niceness, silent=True,
                                              ended=self._ended)
        except BaseException as err:  # noqa: BLE001 - handed to the caller by `results`
            self._error = err

    def results(self) -> dict[str, Summary]:
        """Each run's summary once all have ended, their lines said in the order given; a worker's error raised."""
        try:
            while self._thread.is_alive():
                self._thread.join(0.2)  # in slices: a Ctrl-C reaches this thread meanwhile
        except BaseException:
            self.cancel()
            raise
        if self._error is not None:
            raise self._error
        for label, run in self._runs.items():
            if label in self._done:
                report_run(self._done[label], run[4])
        return self._done

    def cancel(self) -> None:
        """Ask the runs under way to stop at their next exchange (their bags written) and start no other; wait."""
        self._stop.set()
        self._thread.join()
