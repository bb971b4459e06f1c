"""The lock-step node: one block of the step contract run over ROS 2, exchange by exchange.

A `LockstepNode` runs its block exactly as `rths_common.step` declares it: it takes
the ``start`` inputs once, then per exchange the ``needs`` inputs, publishes what the
block gives, sends ahead where the block leads, takes the ``then`` inputs and advances
(how it publishes and takes them, stamp by stamp: `rths_common.lockstep_io`; an input is
awaited for ros.startup_timeout over the loop's first round, while the peers start, and
ros.timeout after it). In real-time
mode the master (the contract's first block) releases exchange j at t_0 + j·T_x and stops
the run after ``realtime.late_limit`` consecutive late exchanges (docs/SAFETY.md); every
node records the time each exchange kept it busy.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from array import array
from collections.abc import Callable, Mapping
from pathlib import Path

from rclpy.logging import get_logger

from rths_common import activity, lockstep_wire, realtime
from rths_common.errors import DivergedError, LockstepError, SafetyStopError, WriteError
from rths_common.lockstep_io import LockstepIO
from rths_common.operator import operator_services
from rths_common.params import Parameters, RealtimeParams
from rths_common.ros import PUBLISH_ERROR
from rths_common.session import (
    EXIT_FAILED,
    EXIT_FINISHED,
    EXIT_OF_SIGNAL,
    EXIT_WRITE_ERROR,
    PROFILE_DIR_ENV,
    STATUS_DIR_ENV,
    write_status,
)
from rths_common.status import ERROR, LEVEL_OF_SAFETY, OK, WARN, Diagnostics, Report
from rths_common.step import BlockModel, Inputs, Values
from rths_common.stops import PEER_STOPPED

STOP_ACK_S = 1.5
"""After a fault, how long a node waits for its readers to acknowledge what it published."""
ROSOUT_LINGER_S = 2.0
"""After it logged why it stops, how long a node stays up at least: the /rosout writer goes with the node, and a
record not yet taken by a reader (rqt_console, a listener) goes with it."""
EXIT_HELD, EXIT_ABORTED = 3, 4
"""Exit status of a node (and of `rths sim`/`rths run`) the safety supervisor stopped (docs/SAFETY.md)."""

STOPPED_PHASES = frozenset({'timeout', 'refused', 'diverged', 'interrupted', 'failed', 'held', 'aborted'})
"""The phases of a stop (a `LockstepError`'s status): an error in the node's diagnostics."""

BlockFactory = Callable[[Parameters, Inputs], BlockModel]


class LockstepNode(LockstepIO):
    """One block of the loop as a process: its contract, its model, raw I/O, stamp discipline, a clean end."""

    def __init__(self, name: str, block: str, factory: BlockFactory, args: list[str] | None = None) -> None:
        super().__init__(name, block, args, (factory.__doc__ or "").strip())
        self.factory = factory
        for warning in getattr(factory, 'start_warnings', lambda _params: [])(self.params):
            self.log.warning(warning)  # e.g. a limit set where it will not act (rths_safety.inert)
        self.last_stamp = -1
        """The last exchange this node published."""
        self.busy_ns = array('q', bytes(8 * self.exchanges))
        """Per exchange, the time it kept this node busy: its iteration less the time it waited for inputs (ns)."""
        self.pacer: realtime.Pacer | None = None
        self.stop_requested: tuple[str, str] | None = None
        """An operator's stop (`request_stop`): the level and why, taken at the next exchange."""
        self.model: BlockModel | None = None
        """The block's model once built: a stop reports what it says then (the supervisor's account)."""
        self.phase = 'waiting for its peers'
        """Where the node is, for its diagnostics: waiting for its peers, connected, running, finished or a stop."""
        self.diagnostics = Diagnostics(self.node, self.status_reports, self.node.get_fully_qualified_name())
        self.services = operator_services(self.node, self.request_stop, lambda: self.phase) if self.master else []
        """The master's hold and stop (std_srvs/Trigger, `rths_common.operator`)."""

    def apply_live(self, keys: set[str]) -> None:
        """safety.warn_ratio set while running: the supervisor warns by it from the next check on."""
        super().apply_live(keys)
        supervisor = getattr(self.model, 'supervisor', None)
        if 'safety.warn_ratio' in keys and supervisor is not None:
            supervisor.set_warn_ratio(self.params.safety.warn_ratio)

    # -- the loop ------------------------------------------------------------------------------

    def run(self) -> None:
        """The block over every exchange, in the order the contract declares (`rths_common.step`).

        In real-time mode the process is set up first (`realtime.prepare`: policy, locked memory)
        and the collector is paused for the loop.
        """
        rt = self.params.realtime
        if rt.enabled:
            setup = realtime.prepare(rt)
            self.report['realtime_setup'] = {**setup.as_dict(), 'threads': self._schedule_threads(rt)}
        self.wait_for_readers()
        self.phase = 'connected'
        self.before_loop()
        with realtime.collector_paused(rt.enabled and rt.freeze_gc):
            self._loop()

    def before_loop(self) -> None:
        """Connected to its peers, before the first sample: nothing to wait for (a managed node waits to be active)."""

    def request_stop(self, level: str, why: str) -> None:
        """Stop the loop at its next exchange, after its samples went out: ``level`` 'hold' or 'abort' (any thread).

        An abort asked after a hold escalates it; a hold after an abort changes nothing.
        """
        if self.stop_requested is None or level == 'abort':
            self.stop_requested = (level, why)
        self.log.warning(f'{self.name}: {level} {why}: the loop stops at its next exchange')

    @staticmethod
    def _schedule_threads(rt: RealtimeParams) -> dict[str, int]:
        """The policy for DDS's receive threads too, which wake the loop: how many took it, refused, were left.

        Only those: a thread at the loop's priority that spins (DDS's asynchronous writer, once seen spinning
        while a peer was stopped) keeps the loop's own thread from running on its CPU, and with it the handler
        of SIGTERM, so that the node could not even be stopped.
        """
        took = refused = left = 0
        own = os.gettid() if hasattr(os, 'gettid') else -1
        for task in os.listdir('/proc/self/task'):
            if int(task) == own:
                continue
            try:
                name = Path(f'/proc/self/task/{task}/comm').read_text().strip()
            except OSError:  # the thread has ended
                continue
            if not realtime.DDS_RECEIVER.fullmatch(name):
                left += 1
                continue
            result = realtime.set_scheduling(rt.policy, rt.priority, pid=int(task))
            took, refused = took + result.applied, refused + (not result.applied)
        return {'applied': took, 'refused': refused, 'left': left}

    def _loop(self) -> None:
        block, last = self.block, self.exchanges - 1
        start = {t.name: self.receive(t.name, 0) for t in block.start}
        folder = os.environ.get(STATUS_DIR_ENV)
        if folder:  # what the model does off the loop (a rig's ramps) is life to the launcher
            activity.install(activity.FileListener(Path(folder) / f'{self.name}{activity.ACTIVITY_SUFFIX}'))
        model = self.model = self.factory(self.params, start)
        self.report.update(model.report())
        self.phase = 'running'
        t_x = self.exchange_ns * 1e-9
        rt = self.params.realtime
        pacer = self.pacer = realtime.Pacer(self.exchange_ns) if rt.enabled and self.master else None
        leads = block.leads and pacer is None  # a paced master sends nothing before its release
        late_run, late_limit = 0, rt.late_limit
        busy, now = self.busy_ns, time.monotonic_ns
        # the exchange positionally (`BlockModel.give`/`step`, as the engine runs it), each input and output
        # through its own closure (`rths_common.lockstep_wire`): the per-sample path of the node
        give, step = model.give, model.step
        needs = [lockstep_wire.receiver(self, t) for t in block.needs]
        then = [(t.name, lockstep_wire.receiver(self, t)) for t in block.then]
        needed = {t.name: i for i, t in enumerate(block.needs)}
        given_to = [(t.name, self.sender(t)) for t in block.gives]
        send_of = dict(given_to)
        ahead: Mapping[str, Values] = {}
        for j in range(self.exchanges):
            began = pacer.release(j) if pacer is not None and j else now()
            self._waited_ns = 0
            if j:
                have = [receive(j) for receive in needs]
            else:  # the start inputs stand for exchange 0's
                have = [start[t.name] if t.name in start else receive(0)
                        for t, receive in zip(block.needs, needs, strict=True)]
            given = give(j, *have)
            for (name, send), value in zip(given_to, given, strict=True):
                if name not in ahead:
                    send(j, value)
            self.last_stamp = j
            if j == last:
                busy[j] = now() - began - self._waited_ns
                break
            ahead = {}
            if leads:
                sent = model.ahead()
                if sent is not None:
                    for topic_name, value in sent.items():
                        send_of[topic_name](j + 1, value)
                    ahead = sent
            late = [have[needed[name]] if name in needed else start[name] if not j and name in start else receive(j)
                    for name, receive in then]
            if pacer is not None and not j:
                # exchange 0 is the handshake: the peers leave their start-up one by one, so the clock
                # starts when its feedback is back, and exchange 1 is released at once (t_0 + T_x = now)
                pacer.start(now() - self.exchange_ns)
            elif pacer is not None:
                late_run = late_run + 1 if pacer.feedback(j) else 0
                if late_run >= late_limit:
                    busy[j] = now() - began - self._waited_ns
                    raise self._late_stop(j, late_run)
            if self.stop_requested is not None:
                busy[j] = now() - began - self._waited_ns
                raise self._requested_stop(j, *self.stop_requested)
            step(j, *late)
            busy[j] = now() - began - self._waited_ns
            self.progress(j * t_x)
        model.end()  # after the last exchange's samples went out: the rig ramps home off the loop's clock
        self.report.update(model.report())
        self.phase = 'finished'

    def _late_stop(self, j: int, late_run: int) -> SafetyStopError:
        """The supervisor's lateness limit, reached at exchange j: a hold naming the exchange, t and the lateness."""
        assert self.pacer is not None
        k = j * self.n
        t = k * self.params.run.dt
        after = self.pacer.feedback_times.values[-1] * 1e-9
        return SafetyStopError(
            f'safety supervisor: hold by lateness = {late_run} consecutive late exchanges (hold bound '
            f'{self.params.realtime.late_limit}) at exchange {j}, sample {k}, t = {t:.4f} s: its feedback came '
            f'{1e3 * after:.3f} ms after the release of exchange {j + 1} (T_x = {self.exchange_ns * 1e-6:g} ms)',
            'hold', 'lateness', float(late_run), float(self.params.realtime.late_limit), k, t)

    def status_reports(self) -> list[Report]:
        """The node's diagnostics now (`rths_common.status`): phase, samples done, lateness; its model's own.

        Read from the service thread while the loop runs: only values the loop has already computed.
        """
        done = self.last_stamp * self.n + 1 if self.last_stamp >= 0 else 0
        values: dict[str, object] = {'phase': self.phase, 'samples done': done, 'samples': self.samples,
                                     'exchanges done': self.last_stamp + 1, 't (s)': max(self.last_stamp, 0) *
                                     self.exchange_ns * 1e-9}
        level, message = (ERROR if self.phase in STOPPED_PHASES else OK), self.phase
        if self.last_stamp >= 0:
            values['busy, last exchange (s)'] = self.busy_ns[self.last_stamp] * 1e-9
        pacer = self.pacer
        if pacer is not None and pacer.feedback_times.count:
            feedback = pacer.feedback_times
            values['lateness, last feedback (s)'] = feedback.values[-1] * 1e-9
            values['late exchanges'] = feedback.late
            if feedback.late and level == OK:
                level, message = WARN, f'{self.phase}; {feedback.late} late exchanges'
        reports = [Report(self.name, level, message, values)]
        status = getattr(self.status_source(), 'status', None)
        own = status() if callable(status) else {}
        if own:
            safety = LEVEL_OF_SAFETY.get(str(own.get('level')), OK)
            reports.append(Report(f'{self.name}: supervisor', safety, f'safety level {own.get("level")}', own))
        return reports

    def status_source(self) -> object:
        """What has a ``status()`` for the diagnostics: the block's model once built."""
        return self.model

    def close(self, exit_code: int = EXIT_FAILED) -> None:
        """The last diagnostics (how the node ended), then the node goes."""
        diagnostics = getattr(self, 'diagnostics', None)
        if diagnostics is not None:
            with contextlib.suppress(Exception):  # status only: the node's end is reported elsewhere
                diagnostics.publish()
        super().close(exit_code)

    def _requested_stop(self, j: int, level: str, why: str) -> SafetyStopError:
        """An operator's hold or abort, taken at exchange j after its samples went out: naming who, j and t."""
        k = j * self.n
        t = k * self.params.run.dt
        return SafetyStopError(f'{self.name}: {level} by the operator ({why}) at exchange {j}, sample {k}, '
                               f't = {t:.4f} s', level, 'operator', math.nan, math.nan, k, t)

    def timing_report(self) -> dict[str, object]:
        """Busy time per exchange (median, p99, max), the master's lateness; their series into the status folder."""
        done = max(self.last_stamp + 1, 0)
        stats = realtime.LatenessStats(late_ns=self.exchange_ns)
        for value in self.busy_ns[:done]:
            stats.add(value)
        report: dict[str, object] = {'exchange_busy': stats.summary()}
        if self.pacer is not None:
            report['realtime'] = self.pacer.summary()
        folder = os.environ.get(STATUS_DIR_ENV)
        if folder:
            path = Path(folder) / f'{self.name}{realtime.BUSY_SUFFIX}'
            try:
                with open(path, 'wb') as f:
                    self.busy_ns[:done].tofile(f)
                if self.pacer is not None:
                    path = Path(folder) / f'{self.name}{realtime.FEEDBACK_SUFFIX}'
                    with open(path, 'wb') as f:
                        self.pacer.feedback_times.values.tofile(f)
            except OSError as err:
                raise WriteError(path, err) from err
        return report


def run_node(name: str, build: Callable[[list[str] | None], LockstepNode], args: list[str] | None = None) -> int:
    """Construct a node, run its loop, report how it ended, end cleanly: the process exit code."""
    node: LockstepNode | None = None
    code = EXIT_FAILED
    try:
        node = build(args)
        node.answer_services()  # only now: a request must not meet a half-built node
        profile_dir = os.environ.get(PROFILE_DIR_ENV)
        if profile_dir:
            import cProfile  # noqa: PLC0415 - a development aid

            cProfile.runctx('node.run()', globals(), {'node': node}, str(Path(profile_dir) / f'{name}.prof'))
        else:
            node.run()
        node.finish()
        node.report.update(node.timing_report())
        node.report['cpu_s'] = time.process_time()
        if node.loop_started is not None:
            node.report['loop_s'] = wall = time.monotonic() - node.loop_started
            node.report['loop_ended_at'] = time.time()  # seconds since the epoch, for benchmarks
            node.log.info(f'done: {node.exchanges} exchanges, {node.samples} samples in {wall:.2f} s')
        node.write_status('finished', f'{name}: all {node.samples} samples', last_sample=node.last_stamp * node.n,
                          **node.report)
        code = EXIT_FINISHED
    except DivergedError as err:
        code = _stopped(node, name, LockstepError('diverged', str(err), sample=err.sample, body=err.body))
    except SafetyStopError as err:  # the supervisor's hold or abort, or the master's lateness limit
        code = _stopped(node, name, LockstepError(err.status, str(err), sample=err.sample, safety_stop=err.as_dict()))
    except LockstepError as err:
        code = _stopped(node, name, err)
    except WriteError as err:  # its journal (a full disk, the run folder removed): the run cannot keep its samples
        _stopped(node, name, LockstepError('failed', f'{name}: {err}', write_error=str(err)))
        code = EXIT_WRITE_ERROR
    except Exception as err:
        write_status(name, 'failed', f'{name}: {type(err).__name__}: {err}',
                     last_sample=node.last_stamp * node.n if node is not None else -1)
        if node is not None:  # a fault of the bench itself: its peers stop at once, the traceback follows
            with contextlib.suppress(Exception):
                node.stops.tell('failed', f'{name}: {type(err).__name__}: {err}')
        raise
    finally:
        if node is not None:
            node.close(code)
    return code


def _stopped(node: LockstepNode | None, name: str, err: LockstepError) -> int:
    """Report a stop in the ROS log and in the status for the launcher (where they can be written); the exit code.

    The peers are told at once (`rths_common.stops`), unless this node stops because one of them did.
    """
    log = node.log if node is not None else get_logger(name)
    with contextlib.suppress(OSError):  # stderr is a log file in the run folder: a full disk takes it too
        if err.status == 'interrupted':  # one call per severity: rclpy binds it to the call's line
            log.warning(str(err))
        else:
            log.error(str(err))
    logged_at = time.monotonic()
    # a timeout is not told: the peers waiting on the same silent node time out as soon, each naming what it
    # waited for (the launcher follows those to the node that hangs; a link down is named from both sides)
    if node is not None and err.status not in (PEER_STOPPED, 'timeout'):
        try:
            node.stops.tell(err.status, str(err))
        except PUBLISH_ERROR as tell_error:  # its peers learn it from their timeout then
            log.warning(f'its peers could not be told: {tell_error}')
    if node is not None:
        try:
            node.finish(STOP_ACK_S)  # every sample computed before the stop reaches the bag
            node.report.update(node.timing_report())
        except WriteError as write_error:  # a full disk takes the journal's last batch: the stop is still reported
            node.report['write_error'] = str(write_error)
        if node.model is not None:
            try:
                node.model.end()
                node.report.update(node.model.report())
            except Exception as report_err:  # noqa: BLE001 - the stop is the error to report, not this
                node.report['report_error'] = f'{type(report_err).__name__}: {report_err}'

    if node is not None:
        node.phase = err.status
    time.sleep(max(0.0, logged_at + ROSOUT_LINGER_S - time.monotonic()))
    last = node.last_stamp * node.n if node is not None and node.last_stamp >= 0 else -1
    write_status(name, err.status, str(err), last_sample=last, **(node.report if node else {}), **err.details)
    if err.status == 'interrupted':
        return EXIT_OF_SIGNAL.get(str(err.details.get('signal')), 130)
    return {'held': EXIT_HELD, 'aborted': EXIT_ABORTED}.get(err.status, EXIT_FAILED)
