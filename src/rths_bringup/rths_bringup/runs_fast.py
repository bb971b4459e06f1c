"""A platform run's folder from the compiled rig engine: the same bag, params.yaml and summary as `runs.simulate`'s.

`rths_engine.fast_rig.simulate_rig` gives the rig's loop row for row as the scalar engine
(`Simulation`) does (tests/rths_engine/test_fast_rig.py), in a fraction of its time. What the
summary says beyond the rows is the blocks' start and their account, so the scalar engine's
blocks are built and run as `simulate` runs them over exchanges 0 and 1 (their start, the
num block's preloads; the kernel's rows must equal theirs) and given the kernel's later
exchanges as their account: the rig's measurement ages from the rows' rig/measurement and,
supervised, what the kernel kept of the supervisor's checks (`rths_engine.rig_account`: its
checks, warnings, peaks, first warnings, the hold or abort) and of the legs' servos, from which
the rig block drives its ramp home as `simulate`'s does. A run that went to its end or that
the supervisor stopped after exchange 1 is the fast path's; one that diverged or that the rig
refused (their words are the scalar engine's) is left to `simulate` (`simulate_fast` returns
None), as is one a Ctrl-C or the parent asked to stop.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import numpy.typing as npt

from rths_analysis.bag import BagWriter, Storage, write_samples
from rths_bringup.runs import PARAMS_FILE, RIG_CHUNK, StopRequest, left_of
from rths_bringup.summary import BAG_DIR, Status, Summary, engine_summary
from rths_common.errors import RthsError, WriteError
from rths_common.paramfiles import to_yaml
from rths_common.params import Parameters
from rths_common.topics import ALL_TOPICS, DEFAULT_NAMESPACE, RIG_MEASUREMENT
from rths_engine.engine import Row, Simulation
from rths_engine.errors import FastEngineError
from rths_engine.fast_rig import FastRigRun, simulate_rig
from rths_engine.rig_account import take_run
from rths_stewart.rig import StewartRig

Array = npt.NDArray[np.float64]


def fast_eligible(params: Parameters) -> bool:
    """Whether the compiled rig engine can give this run's whole folder: the rig's sim backend, no compensator."""
    return params.run.rig == 'stewart' and params.stewart.backend == 'sim' and params.compensation.method == 'none'


def simulate_fast(params: Parameters, out: Path, *, scenario: str, storage: Storage, parameter_files: list[str],
                  overrides: list[str], stop: StopRequest | None = None) -> Summary | None:
    """The run into the (empty) folder ``out`` on the compiled rig engine; None where `simulate` must run it.

    None leaves ``out`` as it was given: nothing is written before the kernel's run is known to be whole.
    A Ctrl-C or SIGTERM (or ``stop``'s source) during the kernel is kept in ``stop`` and leaves the run
    to `simulate`, which ends it after exchange 0 when given ``stop.asked``; once the bag is being
    written (seconds), the run is written whole.
    """
    if not fast_eligible(params):
        return None
    start = time.perf_counter()
    stop = stop if stop is not None else StopRequest()
    with stop.installed():
        try:
            fast = simulate_rig(params)
        except FastEngineError:  # what the kernel does not model (a noisy sensor): the scalar engine's
            return None
        whole = fast.signals.shape[1] == params.run.exchanges or (fast.stopped_by is not None
                                                                   and fast.signals.shape[1] > 2)
        if fast.divergence is not None or fast.refusal is not None or not whole or stop.asked():
            return None
        return _simulated(params, fast, out, start, stop, scenario=scenario, storage=storage,
                          parameter_files=parameter_files, overrides=overrides)


def _simulated(params: Parameters, fast: FastRigRun, out: Path, start: float, stop: StopRequest, *, scenario: str,
               storage: Storage, parameter_files: list[str], overrides: list[str]) -> Summary | None:
    """The scalar engine's blocks beside the kernel's rows: the folder written (`_write`), the blocks ended.

    None where the blocks do not start (the supervisor on the ramp into the loop, a rig that refuses: `simulate`
    says so) or a stop was asked meanwhile (the ramp in takes a moment).
    """
    try:
        sim = Simulation(params)  # the blocks' start and account, as `simulate` builds them (exchange 0 given)
    except RthsError:
        return None
    if stop.asked():
        sim.end()
        return None
    try:
        return _write(params, sim, fast, out, start, scenario=scenario, storage=storage,
                      parameter_files=parameter_files, overrides=overrides)
    finally:
        sim.end()  # once: the rig ramps home (supervised) and turns its drives off


def _write(params: Parameters, sim: Simulation, fast: FastRigRun, out: Path, started: float, *, scenario: str,
           storage: Storage, parameter_files: list[str], overrides: list[str]) -> Summary:
    """params.yaml, the bag in `simulate`'s batches, the blocks' account of the kernel's exchanges, the summary."""
    blocks = {name: np.ascontiguousarray(fast.topic(name)) for name in sim.topics}
    given = [*sim.run(1), *sim.run(1)]  # exchange 0 as the blocks gave it when built, then their step of it
    kernel = [[tuple(float(v) for v in blocks[name][j]) for name in sim.topics] for j in range(len(given))]
    if kernel != [[tuple(v) for v in row] for row in given]:
        raise FastEngineError(f'{scenario}: the compiled rig engine\'s first exchanges are not the blocks\' own')
    exchanges = fast.signals.shape[1]
    status: Status = 'failed'
    reason: str | None = None
    last: Row | None = None
    written = 0
    try:
        (out / PARAMS_FILE).write_text(to_yaml(params), encoding='utf-8')
        gives = {t.name for block in sim.order for t in block.gives}
        with BagWriter(out / BAG_DIR, storage, DEFAULT_NAMESPACE, [t for t in ALL_TOPICS if t.name in gives]) as bag:
            for first, end in _batches(exchanges):
                written = end  # as `simulate` counts a batch that failed to write: computed
                write_samples(bag, first, params.run.exchange_ns, params.ros.frame_id,
                              {name: values[first:end] for name, values in blocks.items()})
        _account(sim, fast, blocks, len(given))
        last = tuple(tuple(float(v) for v in blocks[name][-1]) for name in sim.topics)
        status = 'finished'
        if sim.safety_stop is not None:  # as `simulate` says a stop
            status, reason = sim.safety_stop.status, str(sim.safety_stop)  # type: ignore[assignment]
    except OSError as err:  # as `simulate`: named, the bag kept as far as it reads back
        sim.exchange = written
        reason = f'{WriteError(out / BAG_DIR, err)} after {sim.samples} samples; {left_of(out)}'
    sim.end()  # before the summary, as `simulate`'s: the rig's ramp home and report that its drives are off
    summary = engine_summary(params, sim, last, scenario, status, reason, time.perf_counter() - started, storage,
                             parameter_files, overrides)
    summary.write(out)
    return summary


def _batches(exchanges: int) -> Iterator[tuple[int, int]]:
    """`simulate`'s batches on the rig: exchange 0 alone, then `RIG_CHUNK` at a time."""
    yield 0, min(1, exchanges)
    for first in range(1, exchanges, RIG_CHUNK):
        yield first, min(first + RIG_CHUNK, exchanges)


def _account(sim: Simulation, fast: FastRigRun, blocks: dict[str, Array], stepped: int) -> None:
    """The blocks given the kernel's exchanges after the ``stepped`` they ran: the count, the stop, the rig's account.

    The rig's measurement ages (its staleness) are the rows' rig/measurement age, age_ns · 1e-9
    (`measurement_age`); its end and its supervisor's account are `take_run`'s.
    """
    sim.exchange = fast.signals.shape[1]
    sim.safety_stop = fast.safety_stop
    rig = sim.models['rig']
    if not isinstance(rig, StewartRig):
        raise FastEngineError(f'the rig block is a {type(rig).__name__}, not the Stewart platform\'s')
    for age in blocks[RIG_MEASUREMENT.name][stepped:, 0].tolist():
        rig.ages.add(round(age * 1e9))
    take_run(rig, fast)


__all__ = ['fast_eligible', 'simulate_fast']
