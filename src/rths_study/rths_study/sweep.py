"""Running a sweep's cells on local processes or a Dask cluster, keeping every finished run on disk.

Each finished run is appended to ``results.jsonl`` in the sweep's folder as soon as it arrives,
so an interrupted sweep (Ctrl-C, a lost worker) keeps what is done and a rerun of the same
sweep computes only the rest. A run that diverges is a result like any other. Each run is
compared with its own reference run: the same parameters through the ideal transfer system
without delay, NPC or compensator (docs/MODEL.md §7), computed once per worker for the cells that
share it (cells that differ only in what a reference never reads, as NPC's gains, share it).
"""

from __future__ import annotations

import csv
import functools
import hashlib
import importlib
import json
import math
import os
from collections import OrderedDict
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rths_common.errors import RthsError
from rths_common.jobs import partial_name
from rths_common.paramfiles import with_overrides
from rths_common.params import Parameters
from rths_common.parent import end_with_parent
from rths_engine.fast import FastRun
from rths_engine.fast_rig import simulate_loop as simulate
from rths_exp.errors import EquilibriumError
from rths_study.benchmark import ReferenceScales, of_runs, reference_scales, warm
from rths_study.errors import SweepStoreError
from rths_study.measures import Row, run_measures
from rths_study.spec import Cell, Plan

REFERENCE = {'transfer.mode': 'ideal', 'transfer.delay': '0', 'npc.enabled': 'false', 'compensation.method': 'none',
             'run.rig': 'none'}
"""What turns a run's parameters into its reference run's."""
UNREAD_BY_REFERENCE = ('npc.', 'compensation.', 'transfer.f_n', 'transfer.zeta', 'stewart.')
"""What a reference run (ideal transfer, no NPC, no compensator, the Cartesian loop: a platform run's reference is
the disc on an ideal actuator too) never reads: cells that differ only there share it."""
KEPT_REFERENCES = 2
"""Reference runs a worker keeps for its next batches (a batch's cells share one; a run's rows are some 20 MB)."""
JOURNAL, MANIFEST = 'results.jsonl', 'sweep.json'
CODE_PACKAGES = ('rths_common', 'rths_num', 'rths_exp', 'rths_npc', 'rths_comp', 'rths_transfer', 'rths_safety',
                 'rths_stewart', 'rths_engine')
"""The packages whose code computes a run."""
Task = list[tuple[str, Parameters, str]]
"""A batch of cells: each cell's id, parameters and `reference_key`."""
Progress = Callable[[int, int], None]


@functools.cache
def code_version() -> str:
    """A hash of the modules that compute a row: a journal of other code is not resumed.

    The compiled engine runs the physics packages' own functions, so every module of those
    packages counts, with the study's measures. Once per process (a study's sweeps share it):
    the code a process runs is the code it imported.
    """
    digest = hashlib.sha256()
    for package in CODE_PACKAGES:
        folder = Path(importlib.import_module(package).__file__ or '').parent
        for path in sorted(folder.rglob('*.py')):
            digest.update(path.relative_to(folder).as_posix().encode())
            digest.update(path.read_bytes())
    folder = Path(__file__).parent
    for name in ('measures.py', 'benchmark.py', 'reductions.py', 'sweep.py'):
        digest.update((folder / name).read_bytes())
    return digest.hexdigest()[:16]


def reference_of(params: Parameters) -> Parameters:
    """The reference run of a run: the same parameters, ideal transfer, no delay, no NPC, no compensator."""
    return with_overrides(params, **REFERENCE)


def reference_key(params: Parameters, flat: dict[str, Any] | None = None) -> str:
    """The same for the runs whose reference runs are the same: what the reference reads, hashed.

    Read off the run's own parameters, without making its reference's (a validation per cell in
    the sweep's process): every parameter a reference reads but `REFERENCE`'s, which it sets alike.
    ``flat``: ``params.flat()`` if the caller has it (a `Cell`'s).
    """
    values = params.flat() if flat is None else flat
    read = {k: v for k, v in values.items() if k not in REFERENCE and not k.startswith(UNREAD_BY_REFERENCE)}
    return hashlib.sha256(json.dumps([read, REFERENCE], sort_keys=True).encode()).hexdigest()


_references: OrderedDict[str, tuple[FastRun, ReferenceScales]] = OrderedDict()
"""This worker's latest reference runs by `reference_key`, each with its own half of the J-criteria."""


def _reference(key: str, params: Parameters) -> tuple[FastRun, ReferenceScales]:
    """The reference run of ``params`` and its scales, computed once for the worker's batches that share it."""
    if key in _references:
        _references.move_to_end(key)
        return _references[key]
    run = simulate(reference_of(params))
    reference = _references[key] = run, reference_scales(run)
    while len(_references) > KEPT_REFERENCES:
        _references.popitem(last=False)
    return reference


def _worker_started(criteria: bool) -> None:
    """A pool worker's start: it ends with the sweep, however that ends (a SIGKILL too), and loads what it computes."""
    end_with_parent()
    warm(criteria)


def run_task(task: Task, criteria: bool = True) -> list[Row]:
    """Compute a batch of cells (in a worker): each run's measures and (``criteria``) J-criteria against its reference.

    The criteria cost more than the run itself (their FFTs); a sweep whose reader reads none (a tuning's) skips them.
    """
    rows: list[Row] = []
    for ident, params, key in task:
        try:
            reference, scales = _reference(key, params)
            run = simulate(params)
        except (RthsError, EquilibriumError) as err:  # a beam that cannot hang from these couplings: a result too
            rows.append({'id': ident, 'verdict': 'failed', 'reason': str(err)})
            continue
        row = {'id': ident, **run_measures(run, reference, scales)}
        if criteria:
            row.update(of_runs(run, reference, scales))
        rows.append(row)
    return rows


def batches(cells: Iterable[Cell], size: int) -> list[Task]:
    """Cells grouped by their reference run, in batches of at most ``size``."""
    groups: dict[str, Task] = {}
    for cell in cells:
        key = reference_key(cell.params, cell.flat)
        groups.setdefault(key, []).append((cell.ident, cell.params, key))
    return [group[i:i + size] for group in groups.values() for i in range(0, len(group), size)]


@dataclass
class Outcome:
    """The rows of a sweep in plan order, and what is still missing."""

    plan: Plan
    rows: list[Row] = field(default_factory=list)
    missing: int = 0
    lost: int = 0
    """Runs whose worker was lost or failed in this invocation (a rerun computes them)."""
    interrupted: bool = False

    @property
    def complete(self) -> bool:
        """Every cell has its row."""
        return self.missing == 0


def _definition(plan: Plan, criteria: bool = True) -> dict[str, Any]:
    """What a sweep folder records of its sweep; ``"criteria": false`` only for one without them (as before else)."""
    return dict(json.loads(json.dumps({**plan.describe(), 'code': code_version(),
                                       **({} if criteria else {'criteria': False})})))


def check_store(folder: Path, plan: Plan, overwrite: bool = False, criteria: bool = True) -> dict[str, Any]:
    """The plan's definition as a sweep folder records it; a `SweepStoreError` if ``folder`` holds another sweep."""
    described = _definition(plan, criteria)
    manifest = folder / MANIFEST
    held = json.loads(manifest.read_text(encoding='utf-8'))['definition'] if manifest.exists() else described
    if not overwrite and held != described:
        if {k: v for k, v in held.items() if k != 'criteria'} == {k: v for k, v in described.items()
                                                                   if k != 'criteria'}:
            raise SweepStoreError(f'{folder} holds this sweep {"without" if criteria else "with"} the J-criteria; '
                                  f'run it {"with --no-criteria" if criteria else "without --no-criteria"}, '
                                  'or choose another --out or pass --overwrite')
        raise SweepStoreError(f'{folder} holds another sweep (or one computed by another version of the '
                              'engine and measures); choose another --out or pass --overwrite')
    return described


class Store:
    """A sweep's folder: its definition, the journal of finished runs, the tables."""

    def __init__(self, folder: Path, plan: Plan, overwrite: bool = False, criteria: bool = True) -> None:
        self.folder, self.plan, self.criteria = folder, plan, criteria
        folder.mkdir(parents=True, exist_ok=True)
        manifest = folder / MANIFEST
        described = check_store(folder, plan, overwrite, criteria)
        if not manifest.exists() or overwrite:
            (folder / JOURNAL).unlink(missing_ok=True)
            manifest.write_text(json.dumps({'definition': described, 'cells': [
                {'index': c.index, 'id': c.ident, 'overrides': dict(c.overrides)} for c in plan.cells]},
                indent=1) + '\n', encoding='utf-8')

    def done(self) -> dict[str, Row]:
        """The finished runs by cell id (a line cut short by a kill is ignored)."""
        out: dict[str, Row] = {}
        path = self.folder / JOURNAL
        if path.exists():
            for line in path.read_text(encoding='utf-8').splitlines():
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:
                    continue
                out[row['id']] = row
        return out

    def append(self, rows: list[Row]) -> None:
        """Journal finished runs at once (one line each, flushed), after a line a kill cut short."""
        path = self.folder / JOURNAL
        cut = False
        if path.exists() and path.stat().st_size > 0:
            with path.open('rb') as tail:
                tail.seek(-1, os.SEEK_END)
                cut = tail.read(1) != b'\n'
        with path.open('a', encoding='utf-8') as journal:
            if cut:
                journal.write('\n')
            for row in rows:
                journal.write(json.dumps(row, allow_nan=True) + '\n')
            journal.flush()
            os.fsync(journal.fileno())

    def outcome(self, lost: int = 0, interrupted: bool = False) -> Outcome:
        """The rows of the plan's cells that are done, in plan order, with their overrides and parameters."""
        done = self.done()
        rows = []
        for cell in self.plan.cells:
            if cell.ident in done:
                rows.append({'index': cell.index, 'id': cell.ident, 'overrides': dict(cell.overrides),
                             'parameters': cell.resolved(), **{k: v for k, v in done[cell.ident].items() if k != 'id'}})
        return Outcome(self.plan, rows, len(self.plan.cells) - len(rows), lost, interrupted)

    def write_tables(self, outcome: Outcome) -> tuple[Path, Path]:
        """results.csv (one line per run, varied values as given) and results.json (with resolved parameters).

        A sweep without its criteria has no criteria's columns, and results.json says ``"criteria": false``.

        A sweep with runs missing writes results.partial.csv and .partial.json instead (and removes
        the whole tables' names): a table of part of a sweep never goes by a whole one's name.
        """
        keys = [a.key for a in self.plan.axes] + [d.key for d in self.plan.perturb]
        measures = list(dict.fromkeys(k for row in outcome.rows for k in row if k not in
                                      ('index', 'id', 'overrides', 'parameters')))
        whole = ('results.csv', 'results.json')
        names = whole if outcome.complete else tuple(str(partial_name(Path(n))) for n in whole)
        for stale in {*whole, *(str(partial_name(Path(n))) for n in whole)} - set(names):
            (self.folder / stale).unlink(missing_ok=True)
        csv_path, json_path = self.folder / names[0], self.folder / names[1]
        with csv_path.open('w', newline='', encoding='utf-8') as stream:
            writer = csv.writer(stream)
            writer.writerow(['index', 'id', *keys, *measures])
            for row in outcome.rows:
                writer.writerow([row['index'], row['id'], *(row['overrides'][k] for k in keys),
                                 *(_cell(row.get(m)) for m in measures)])
        json_path.write_text(json.dumps({'sweep': self.plan.describe(), **({} if self.criteria else
                                                                          {'criteria': False}),
                                         'complete': outcome.complete,
                                         'missing': outcome.missing, 'interrupted': outcome.interrupted,
                                         'runs': outcome.rows}, indent=1,
                                        allow_nan=True) + '\n', encoding='utf-8')
        return csv_path, json_path


def _cell(value: object) -> object:
    if isinstance(value, float) and math.isnan(value):
        return ''
    return '' if value is None else value


Stream = Iterator[tuple[list[Row] | None, int]]
"""(rows, runs) per finished batch; rows None when its worker was lost or failed."""


class Runner:
    """Where batches run: a pool of local processes, or a Dask cluster; one for many sweeps (a study's)."""

    def __init__(self, jobs: int | None = None, cluster: str | None = None) -> None:
        self.jobs = jobs or os.cpu_count() or 1
        self.cluster = cluster
        self._pool: ProcessPoolExecutor | None = None
        self._client: Any = None

    def __enter__(self) -> Runner:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def close(self) -> None:
        """End the local processes, or disconnect from the cluster."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None
        if self._client is not None:
            self._client.close()
            self._client = None

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:  # noqa: ANN401 - a Future of either kind
        """Run ``fn(*args)`` on a worker beside the sweeps (a local or a Dask future: ``.result()`` waits for it)."""
        if self.cluster:
            return self._dask_client().submit(fn, *args, pure=False)
        return self._local_pool().submit(fn, *args)

    def _local_pool(self, criteria: bool = True) -> ProcessPoolExecutor:
        """The local processes, started by the first sweep: without its criteria, they do not load scipy."""
        if self._pool is None:
            warm(criteria)  # once here, not in every worker: forked, they share it
            self._pool = ProcessPoolExecutor(max_workers=self.jobs,
                                             initializer=functools.partial(_worker_started, criteria))
        return self._pool

    def _dask_client(self) -> Any:  # noqa: ANN401 - distributed.Client, loaded only for a cluster
        from distributed import Client  # noqa: PLC0415 - only a cluster run needs it

        if self._client is None:
            self._client = Client(self.cluster, timeout=30)  # type: ignore[no-untyped-call]
        return self._client

    def stream(self, tasks: list[Task], criteria: bool = True) -> Stream:
        """Submit every batch (`run_task`, with or without the criteria); yield each as it finishes."""
        return self._dask(tasks, criteria) if self.cluster else self._local(tasks, criteria)

    def _local(self, tasks: list[Task], criteria: bool) -> Stream:
        pool = self._local_pool(criteria)
        pending: dict[Future[list[Row]], int] = {pool.submit(run_task, t, criteria): len(t) for t in tasks}
        try:
            while pending:
                finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in finished:
                    size = pending.pop(future)
                    error = future.exception()
                    yield (None if error else future.result()), size
                    if isinstance(error, BrokenProcessPool):  # a process was killed: a fresh pool next time
                        self._pool = None
        finally:
            for future in pending:
                future.cancel()

    def _dask(self, tasks: list[Task], criteria: bool) -> Stream:
        from distributed import as_completed  # noqa: PLC0415 - only a cluster run needs it

        client = self._dask_client()
        futures = [client.submit(run_task, t, criteria, pure=False) for t in tasks]
        sizes = {f.key: len(t) for f, t in zip(futures, tasks, strict=True)}
        try:
            for future in as_completed(futures):  # type: ignore[no-untyped-call]
                if future.status == 'finished':
                    yield future.result(), sizes[future.key]
                else:
                    yield None, sizes[future.key]
        finally:
            client.cancel([f for f in futures if not f.done()])

    def sweep(self, plan: Plan, folder: Path, batch: int | None = None, overwrite: bool = False,
              progress: Progress | None = None, criteria: bool = True) -> Outcome:
        """Run every cell not yet done, journalling each batch as it arrives; Ctrl-C keeps what is done.

        ``criteria=False``: `run_task` without the J-criteria (`rths_study.measures.CRITERIA`), recorded in the folder.
        """
        store = Store(folder, plan, overwrite, criteria)
        done = store.done()
        todo = [c for c in plan.cells if c.ident not in done]
        size = batch or max(1, min(16, math.ceil(len(todo) / (4 * self.jobs))))
        total, finished, lost, interrupted = len(plan.cells), len(plan.cells) - len(todo), 0, False
        if progress:
            progress(finished, total)
        stream = self.stream(batches(todo, size), criteria) if todo else iter(())
        try:
            for rows, count in stream:
                if rows is None:
                    lost += count
                    continue
                store.append(rows)
                finished += count
                if progress:
                    progress(finished, total)
        except KeyboardInterrupt:
            interrupted = True
            self.close()
        finally:
            close = getattr(stream, 'close', None)
            if close:
                close()
        outcome = store.outcome(lost, interrupted)
        store.write_tables(outcome)
        return outcome


def run_sweep(plan: Plan, folder: Path, jobs: int | None = None, cluster: str | None = None,
              batch: int | None = None, overwrite: bool = False, progress: Progress | None = None,
              criteria: bool = True) -> Outcome:
    """One sweep on its own local processes (or the cluster); see `Runner.sweep`."""
    with Runner(jobs, cluster) as runner:
        return runner.sweep(plan, folder, batch, overwrite, progress, criteria)
