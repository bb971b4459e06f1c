"""`rths paper`'s work beside its runs: the tracking compensation section, runs read back, figures drawn in parallel.

The distributed runs leave CPU unused (their processes wait on one another every step, and on
discovery at start-up), and nothing of the report but its last steps needs every run. So, in
worker processes: the tracking compensation section from the start (it needs none of the runs;
at a lower priority, as the platform's runs in `rths_bringup.aside`), and in two helpers each
distributed run's bag while the next run starts, each run read back from its bag as soon as it
is written (and a platform run's leg speeds), and once every run is read, the figures, two at
once. (Where the kernel shares the CPUs by session, autogroup, the nodes, each in a session of
its own, share them with this process's group whatever the niceness within it; the helpers'
niceness 0 puts their work, on the way to the report, before the section's and the platform's.) The
report is what it was: the same runs read from the same bags, each figure drawn by the same
function, only elsewhere and sooner.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path
from typing import Any, Literal

from rths_analysis.platform_study import LegSpeeds
from rths_analysis.rundata import RunData
from rths_bringup.aside import NICENESS
from rths_common.params import Parameters
from rths_common.parent import end_with_parent

WORKERS = 2
"""Processes reading runs and drawing figures (the machine's two CPUs once the runs have ended)."""
STOP_GRACE_S = 5.0
"""How long the compensation section gets to end its runs once the reproduction stops, before it is killed."""
FIGURE_GROUPS = (('deviation', 'ground_reaction', 'fig5_3_disc_path', 'npc_damping'),
                 ('fig5_3_disc', 'fig5_4_errors_x', 'fig5_5_beam', 'fig5_6_interface_wrench', 'npc_power_ratio'))
"""The study's figures (`rths_analysis.plots.FIGURES`) in two groups of about the same drawing time, one per worker."""


def _lowered(niceness: int) -> None:
    if niceness:
        os.nice(niceness)


def _steady(niceness: int) -> None:
    """A helper's start: a Ctrl-C is the parent's to act on (a bag being written stays whole); a kill ends it too."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    end_with_parent()
    _lowered(niceness)


def _apart(niceness: int) -> None:
    """The section's start: a process group of its own with its processes, which `cancel` (or a kill) ends at once."""
    os.setpgid(0, 0)
    end_with_parent(group=True)
    _lowered(niceness)


def _pool(workers: int, niceness: int, start: Callable[[int], None] = _lowered) -> ProcessPoolExecutor:
    """Fresh (spawned) processes at ``niceness``: none inherits the launcher's threads or state."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context('spawn'),
                               initializer=start, initargs=(niceness,))


def _write_bag(journals: list[Path], bag: Path, storage: str, namespace: str) -> dict[str, int]:
    from rths_analysis.journal import write_bag  # noqa: PLC0415 - in the worker

    return write_bag(journals, bag, storage, namespace)  # type: ignore[arg-type]


def _read(folder: Path) -> RunData:
    from rths_bringup.cli_options import load  # noqa: PLC0415 - in the worker

    return load(folder, '/rths', None)


def _legs(folder: Path, params: Parameters) -> LegSpeeds:
    from rths_analysis.platform_study import leg_speeds  # noqa: PLC0415 - in the worker

    return leg_speeds(folder, params)


def _draw(stems: Sequence[str], runs: Sequence[RunData], out: Path, fmt: Literal['png', 'svg'],
          reference: RunData | None, references: dict[str, RunData],
          notes: Mapping[tuple[str, str], str]) -> list[Path]:
    from rths_analysis.plots import plot_runs  # noqa: PLC0415 - matplotlib loads slowly: in the worker

    return plot_runs(runs, out, fmt, reference=reference, references=references, notes=notes, stems=stems)


def _draw_platform(pairs: dict[str, dict[str, tuple[RunData, RunData]]], out: Path, fmt: Literal['png', 'svg'],
                   notes: Sequence[str]) -> Path:
    from rths_analysis.plots_deviation import plot_platform_deviation  # noqa: PLC0415 - in the worker

    return plot_platform_deviation(pairs, out, fmt, notes)


class Helpers:
    """Worker processes reading the runs back and drawing the figures; a run's data once read (`run`)."""

    def __init__(self, niceness: int = 0) -> None:
        """``niceness`` 0: what they do is on the way to the report, before the section's and the platform's runs."""
        self._pool = _pool(WORKERS, niceness, _steady)
        self._runs: dict[str, Future[RunData]] = {}
        self._legs: dict[str, Future[LegSpeeds]] = {}

    def read(self, label: str, folder: Path, params: Parameters | None = None) -> None:
        """Read the run in ``folder`` (its bag written) back; with ``params``, its legs' speeds too (a platform run)."""
        self._runs[label] = self._pool.submit(_read, folder)
        if params is not None:
            self._legs[label] = self._pool.submit(_legs, folder, params)

    def write_bag(self, journals: list[Path], bag: Path, storage: str, namespace: str) -> dict[str, int]:
        """A distributed run's bag from its journals, in a worker (`rths_bringup.run_bag.BagWrite`); waits for it."""
        return self._pool.submit(_write_bag, journals, bag, storage, namespace).result()

    def run(self, label: str) -> RunData:
        """The run read back (a reading's error raised here)."""
        return self._runs[label].result()

    def legs(self, label: str) -> LegSpeeds:
        """A platform run's legs' speeds."""
        return self._legs[label].result()

    def figures(self, runs: Sequence[RunData], out: Path, fmt: Literal['png', 'svg'], reference: RunData | None,
                references: dict[str, RunData], notes: Mapping[tuple[str, str], str]) -> list[Future[list[Path]]]:
        """The study's figures, a group per worker (`FIGURE_GROUPS`); each group's paths in `FIGURES` order."""
        return [self._pool.submit(_draw, stems, runs, out, fmt, reference, references, notes)
                for stems in FIGURE_GROUPS]

    def platform_figure(self, pairs: dict[str, dict[str, tuple[RunData, RunData]]], out: Path,
                        fmt: Literal['png', 'svg'], notes: Sequence[str]) -> Future[Path]:
        """The platform's deviation figure (`plot_platform_deviation`)."""
        return self._pool.submit(_draw_platform, pairs, out, fmt, notes)

    def close(self) -> None:
        """End the workers (what they were given and not yet begun is dropped)."""
        self._pool.shutdown(wait=True, cancel_futures=True)


Outcome = tuple[Literal['done', 'incomplete', 'interrupted'], list[str], list[str], bool]
"""The section's end ('done', 'incomplete' with its error's words, or 'interrupted'), its lines, what it said,
whether an incomplete sweep was interrupted."""


def _section(base: Parameters, folder: Path) -> Outcome:
    """The tracking compensation section in this worker, its own two processes under it; what it said kept."""
    from rths_study.compensation import section  # noqa: PLC0415 - numba and matplotlib load slowly
    from rths_study.errors import SweepIncompleteError  # noqa: PLC0415
    from rths_study.sweep import Runner  # noqa: PLC0415

    said: list[str] = []
    start = time.monotonic()
    try:
        with Runner(jobs=2) as runner:
            lines = section(base, folder, runner, say=said.append)
    except SweepIncompleteError as err:  # its words and whether it was interrupted (the error pickles without)
        return 'incomplete', [str(err)], said, err.interrupted
    except KeyboardInterrupt:
        return 'interrupted', [], said, True
    said.append(f'tracking compensation: {time.monotonic() - start:.1f} s')
    return 'done', lines, said, False


class CompensationAside:
    """`rths_study.compensation.section` in a worker process at a lower priority, started at once."""

    def __init__(self, base: Parameters, folder: Path, niceness: int = NICENESS) -> None:
        self._pool = _pool(1, niceness, _apart)
        self._future = self._pool.submit(_section, base, folder)

    def result(self, say: Callable[[str], None]) -> Outcome:
        """The section's end once it has come (what it said given to ``say`` first); a Ctrl-C meanwhile stops it."""
        try:
            while True:
                try:
                    outcome = self._future.result(timeout=0.2)  # in slices: a Ctrl-C reaches this process meanwhile
                    break
                except TimeoutError:
                    continue
        except BaseException:
            self.cancel()
            raise
        finally:
            self._pool.shutdown(wait=False)
        for line in outcome[2]:
            say(line)
        return outcome

    def cancel(self) -> None:
        """Stop the section (`stop`) and wait for it to end: `STOP_GRACE_S`, then its processes are killed.

        The reproduction stops without a report, so the section's runs are of no use: its processes
        are not waited for beyond the grace (the batches its pool had queued would run on).
        """
        self.stop()
        deadline = time.monotonic() + STOP_GRACE_S
        for pid, process in self._workers().items():
            process.join(max(0.0, deadline - time.monotonic()))
            if process.is_alive():
                self._signal(pid, signal.SIGKILL)
        self._pool.shutdown(wait=True, cancel_futures=True)

    def stop(self) -> None:
        """Ask the section to stop (SIGINT to its group: its processes end their runs under way); no wait."""
        for pid in self._workers():
            self._signal(pid, signal.SIGINT)

    def _workers(self) -> dict[int, Any]:
        return dict(getattr(self._pool, '_processes', None) or {})

    @staticmethod
    def _signal(pid: int, signum: int) -> None:
        try:
            os.killpg(pid, signum)
        except (ProcessLookupError, PermissionError):  # still starting: no group of its own yet
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signum)


__all__ = ['FIGURE_GROUPS', 'CompensationAside', 'Helpers']
