"""Run folders: the bag, the resolved parameters and a summary (docs/ARCHITECTURE.md, "Runs, journals and bags")."""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import signal
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType
from typing import Protocol

import numpy as np

from rths_analysis.bag import BagWriter, Storage, read_raw, write_samples
from rths_bringup.errors import RunDirError
from rths_bringup.summary import BAG_DIR, SUMMARY_FILE, Status, Summary, engine_summary, safety_extra, summarize
from rths_common import jobs
from rths_common.errors import JobFolderError, RthsError, SafetyStopError, WriteError
from rths_common.paramfiles import to_yaml
from rths_common.params import Parameters
from rths_common.step import loop_of
from rths_common.topics import ALL_TOPICS, DEFAULT_NAMESPACE
from rths_engine.engine import ROW_TOPICS, Row, Simulation

PARAMS_FILE = 'params.yaml'
CHUNK = 2000
"""Exchanges computed and written per batch: bounds memory and sets the progress and Ctrl-C granularity."""
RIG_CHUNK = 100
"""The same on the rig, whose exchanges a controller may pace in real time: a Ctrl-C is answered within 0.1 s."""


RUN_MARKS = (SUMMARY_FILE, PARAMS_FILE, BAG_DIR)
"""What makes a folder a run of this project: any of them."""
RUN_ENTRIES = frozenset({*RUN_MARKS, BAG_DIR + '.journal', 'logs', 'journals'})
"""Everything a run folder may hold: `rths sim` and `rths run` write nothing else (journals/: the launcher's)."""


def foreign_entries(out: Path) -> list[str]:
    """What in ``out`` is not part of a run of this project (all of it if it is no run at all; the marker aside)."""
    entries = sorted(p.name for p in out.iterdir() if p.name != jobs.MARKER)
    if not any(name in RUN_MARKS for name in entries):
        return entries
    return [name for name in entries if name not in RUN_ENTRIES]


def probe_write(folder: Path) -> None:
    """Write (and remove) a small file in ``folder``: OSError where it takes none (read-only, full, gone)."""
    with tempfile.NamedTemporaryFile(dir=folder, prefix='.rths-probe-') as probe:
        probe.write(b'\0' * 4096)
        probe.flush()
        os.fsync(probe.fileno())


def check_writable(out: Path) -> None:
    """``out``, or the nearest folder above it that exists, takes a file; else `RunDirError` with the OS error.

    Nothing is made: the probe is removed again.
    """
    where = next((p for p in (out, *out.absolute().parents) if os.path.lexists(p)), Path('/'))
    try:
        if not where.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR), str(where))
        probe_write(where)
    except OSError as err:
        raise RunDirError(f'{out}: cannot write there ({where}: [Errno {err.errno}] {err.strerror}); '
                          'choose another --out') from err


def make_folder(out: Path) -> None:
    """``out`` made with its missing parents and shown to take a file, or `RunDirError` naming it and the OS error.

    On a refusal nothing is left: the folders made here are removed again.
    """
    check_writable(out)
    made = [p for p in (out, *out.parents) if not os.path.lexists(p)]  # the deepest first
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe_write(out)
    except OSError as err:
        for folder in made:
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise RunDirError(f'{out}: cannot write there ([Errno {err.errno}] {err.strerror}); choose another --out') \
            from err


RUN_COMMAND = 'rths sim or rths run'
"""Who writes a run folder, as a refusal names it (rths_common.jobs)."""


def check_run_dir(out: Path, overwrite: bool) -> None:
    """Whether ``out`` can take a new run (`create_run_dir`), changing nothing: `RunDirError` where it cannot.

    One job, one folder (rths_common.jobs): a new or empty folder, or with ``overwrite`` a run of
    this project; another kind of results, or files of no run, are refused naming them.
    """
    try:
        jobs.check(out, 'run', RUN_COMMAND, overwrite, foreign=foreign_entries)
    except JobFolderError as err:
        raise RunDirError(str(err)) from err
    check_writable(out)


def create_run_dir(out: Path, overwrite: bool) -> None:
    """An empty folder for a run, marked a run's; with ``overwrite`` an existing run replaced, never anything else."""
    check_run_dir(out, overwrite)
    if out.is_dir() and any(out.iterdir()):
        try:
            shutil.rmtree(out)
        except OSError as err:
            raise RunDirError(f'{out}: cannot replace it ({err}); choose another --out') from err
    make_folder(out)
    jobs.Job.start(out, jobs.KINDS['run'], RUN_COMMAND)


def planar_rows(rows: list[Row], topics: tuple[str, ...] = ROW_TOPICS) -> dict[str, np.ndarray]:
    """Batch of `Row`s as one array per topic (``topics``: the topic of each entry of a row)."""
    return {topic: np.array([r[i] for r in rows], dtype=np.float64) for i, topic in enumerate(topics)}


class StopRequest:
    """Turns the first Ctrl-C (or SIGTERM) into a request to stop at the next batch; a second one interrupts.

    ``asked_by`` is another source of the request (a parent process's, through an event).
    """

    def __init__(self, asked_by: Callable[[], bool] | None = None) -> None:
        self.requested: str | None = None
        self._asked_by = asked_by

    def asked(self) -> bool:
        """Whether a stop was requested, by a signal or by ``asked_by``."""
        if self.requested is None and self._asked_by is not None and self._asked_by():
            self.requested = 'request'
        return self.requested is not None

    @contextmanager
    def installed(self) -> Iterator[StopRequest]:
        """Handle SIGINT and SIGTERM while inside."""
        def handle(signum: int, _frame: FrameType | None) -> None:
            if self.requested is not None:
                raise KeyboardInterrupt
            self.requested = signal.Signals(signum).name

        previous = {s: signal.signal(s, handle) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield self
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)


class ProgressCallback(Protocol):
    """Where a run reports its progress."""

    def __call__(self, done: int, total: int, wall: float, note: str = '') -> None:
        """(samples done, samples expected, wall seconds) and what is going on if not the run itself."""


def simulate(params: Parameters, out: Path, *, scenario: str, storage: Storage, parameter_files: list[str],
             overrides: list[str], progress: ProgressCallback | None = None,
             stop_asked: Callable[[], bool] | None = None) -> Summary:
    """Run the in-process engine into the (empty) run folder ``out``: bag, params.yaml, summary.json.

    The Cartesian loop and the rig's alike: `Simulation` executes either contract. A Ctrl-C or
    SIGTERM, or ``stop_asked()`` turning true (a parent's request), ends it early as
    'interrupted' at the next batch (after exchange 0 at the earliest), every sample computed in
    the bag; the blocks end however the run ends (the rig ramps home). A stop before sample 0 (the
    supervisor on the ramp into the loop, a start the model or the rig refuses) ends it with that
    stop's status and no sample. A write that fails (a full disk, the folder removed) ends it as
    'failed' naming the path and the OS error; the bag is kept as far as it can be read back, and
    the summary goes wherever it can (`Summary.write`).
    """
    start = time.perf_counter()
    try:
        (out / PARAMS_FILE).write_text(to_yaml(params), encoding='utf-8')
    except OSError as err:
        return _not_started(params, out, str(WriteError(out / PARAMS_FILE, err)), scenario=scenario,
                            storage=storage, parameter_files=parameter_files, overrides=overrides)
    stop = StopRequest(stop_asked)
    contract: dict[str, object] = {'contract': [block.name for block in loop_of(params)]}

    def not_started(reason: str, status: Status = 'failed', extra: dict[str, object] = contract) -> Summary:
        return _not_started(params, out, reason, scenario=scenario, storage=storage, parameter_files=parameter_files,
                            overrides=overrides, status=status, extra=extra, started=start)

    with stop.installed():  # a Ctrl-C during the start (the rig's ramp in) asks to stop after exchange 0
        try:
            sim = Simulation(params)
        except SafetyStopError as err:  # the supervisor on the ramp into the loop (its stops in the loop are kept)
            return not_started(str(err), err.status, {**contract, **safety_extra({}, err)})  # type: ignore[arg-type]
        except RthsError as err:  # the model or the rig refused to start: no equilibrium, its kinematics, its backend
            return not_started(f'{type(err).__name__}: {err}')
        except KeyboardInterrupt:
            return not_started('interrupted', 'interrupted')
        return _run(params, sim, out, stop, progress, scenario=scenario, storage=storage,
                    parameter_files=parameter_files, overrides=overrides, started=start)


def _run(params: Parameters, sim: Simulation, out: Path, stop: StopRequest, progress: ProgressCallback | None, *,
         scenario: str, storage: Storage, parameter_files: list[str], overrides: list[str], started: float) -> Summary:
    """`simulate`'s exchanges into the bag, in batches; how the run ended; its summary."""
    exchange_ns, frame_id = params.run.exchange_ns, params.ros.frame_id
    last: Row | None = None
    status: Status = 'failed'
    reason: str | None = None
    given = {t.name for block in sim.order for t in block.gives}
    chunk = CHUNK if params.run.rig == 'none' else RIG_CHUNK
    try:
        with BagWriter(out / BAG_DIR, storage, DEFAULT_NAMESPACE, [t for t in ALL_TOPICS if t.name in given]) as bag:
            while not sim.done and not (sim.exchange and stop.asked()):  # exchange 0 was given: it is kept
                first = sim.exchange
                rows = sim.run(chunk if first else 1)
                if rows:
                    write_samples(bag, first, exchange_ns, frame_id, planar_rows(rows, sim.topics))
                    last = rows[-1]
                if progress:
                    progress(sim.exchange, sim.exchanges, time.perf_counter() - started)
        if sim.safety_stop is not None:
            status, reason = sim.safety_stop.status, str(sim.safety_stop)  # type: ignore[assignment]
        elif sim.divergence is not None:
            status, reason = 'diverged', sim.divergence.message
            if sim.refusal is not None:  # what the divergence did to a later block in that exchange
                reason += f'; then {type(sim.refusal).__name__}: {sim.refusal}'
        elif sim.refusal is not None:  # the rig refused a command in the loop: a result up to there, as a divergence
            reason = f'{type(sim.refusal).__name__}: {sim.refusal} (after {sim.samples} samples)'
        elif stop.requested is not None:
            status, reason = 'interrupted', f'stopped by {stop.requested} after {sim.samples} samples'
        else:
            status = 'finished'
    except KeyboardInterrupt:
        status, reason = 'interrupted', 'interrupted'
    except OSError as err:  # the bag: a full disk, the folder removed, a read-only file system
        reason = f'{WriteError(out / BAG_DIR, err)} after {sim.samples} samples; {left_of(out)}'
    except RthsError as err:  # anything else of ours that refused on the way: named, the summary written
        reason = f'{type(err).__name__}: {err}'
    except Exception as err:
        reason = f'{type(err).__name__}: {err}'
        raise
    finally:
        sim.end()  # the rig ramps home and turns its drives off, however the run ended
        wall = time.perf_counter() - started
        summary = engine_summary(params, sim, last, scenario, status, reason, wall, storage, parameter_files,
                                 overrides)
        summary.write(out)
    return summary


def left_of(out: Path) -> str:
    """After a write error: the bag as far as it got where it reads back, else nothing (it is removed)."""
    bag = out / BAG_DIR
    try:
        raws, _, _ = read_raw(bag, [], None)
        kept = min((len(v) for v in raws.values()), default=0)
    except Exception:  # noqa: BLE001 - whatever cannot be read back is no bag
        kept = 0
    if kept == 0:
        shutil.rmtree(bag, ignore_errors=True)
        return 'nothing of the bag could be kept (removed); the run is deterministic: run it again where there is room'
    return f'the bag holds its first {kept} exchanges, as far as it got'


def _not_started(params: Parameters, out: Path, reason: str, *, scenario: str, storage: str,
                 parameter_files: list[str], overrides: list[str], status: Status = 'failed',
                 extra: dict[str, object] | None = None, started: float | None = None) -> Summary:
    """The summary of a run that stopped before its first sample: 0 samples, and why."""
    wall = time.perf_counter() - started if started is not None else 0.0
    summary = summarize(params, engine='inprocess', scenario=scenario, status=status, reason=reason, samples=0,
                        exchanges=0, wall=wall, storage=storage, parameter_files=parameter_files, overrides=overrides,
                        final_state={}, initial_state={}, extra=extra or {})
    summary.write(out)
    return summary
