"""The launcher of the distributed loop: the contract's nodes, each its own process (and a recorder if one is needed).

There is no ``ros2 launch`` here, so this does its job: it gives the run its own
ROS_DOMAIN_ID and localhost-only discovery, starts the nodes with the run's
resolved parameter file, chooses each process' scheduling and CPU, shows progress
(from the nodes' journals), and ends every process it started. Every bench node
journals its own outputs, so no recorder is on the loop's path: one is started
only for a node replaced by a lab's own (``--node``), which journals nothing, to
record that node's topics (it subscribes once the nodes are connected; they wait
for it before the first sample). A node that dies, hangs or refuses its input
ends the run: the others are stopped, the bag is written from every journal (all
that each process had flushed), and the summary names the node and the last t_k
it journaled. Its parts: `domains` (a ROS_DOMAIN_ID
per run), `placement` (CPUs and scheduling), `processes` (starting, watching, stopping),
`shm` (Fast DDS shared-memory clean-up), `diagnosis` (who ended the run), `run_bag` (the bag from
the journals: here, or by another process while the next run starts: `launch_graph`), `summary`.
"""

from __future__ import annotations

import os
import secrets
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from rths_bringup.activities import Activities
from rths_bringup.companions import LIVE, MANAGER, Manager, start_live
from rths_bringup.diagnosis import Fault, Stall, fault_of, finished, hung_node
from rths_bringup.domains import domain
from rths_bringup.errors import LaunchError
from rths_bringup.journal_watch import JournalWatch
from rths_bringup.placement import RECORDER, cpu_placement
from rths_bringup.processes import JOURNALS, LOGS, Graph, node_command
from rths_bringup.run_bag import BagWrite, write_run_bag
from rths_bringup.runs import PARAMS_FILE, ProgressCallback, StopRequest, probe_write
from rths_bringup.shm import clean_shared_memory
from rths_bringup.summary import BAG_DIR, Summary, graph_summary
from rths_common.errors import WriteError
from rths_common.lockstep_io import RECORDER_READY_ENV, RECORDER_READY_FILE, producers, startup_exchanges
from rths_common.paramfiles import to_yaml
from rths_common.params import Parameters
from rths_common.session import JOURNAL_DIR_ENV, RECORDER_GO_FILE, STATUS_DIR_ENV
from rths_common.step import Block, contract, loop_of
from rths_common.stops import PEER_STOPPED
from rths_common.topics import ALL_TOPICS, DEFAULT_NAMESPACE

CHAIN = contract('lag', 1)
"""The four-node chain's contract (its nodes whatever the transfer mode or exchange period)."""

STALL_MARGIN_S = 5.0
"""How much longer than a node's own input timeout the launcher waits on a silent graph (ros.startup_timeout over
the loop's first round, ros.timeout after it: `rths_common.lockstep_io.startup_exchanges`)."""
REPLACEMENT_READY_S = 2.0
"""How long a replacement node that does not say it is connected gets after the bench's own nodes."""
STARTUP_REPORT_GRACE_S = 10.0
"""Past ros.startup_timeout, how long the launcher waits for a node's own timeout report (its clock started
later, with its process): it names the topic and the producer it waits for, where the launcher knows only who."""


def graph_for(out: Path, domain_id: int, namespace: str, pin_cpus: bool, started: float,
              blocks: Sequence[Block] = CHAIN) -> Graph:
    """The processes of a run in ``out`` (its logs/ made): their own domain, localhost discovery, logs, CPUs.

    ``started`` (time.perf_counter) is when the run began, for the summary's timeline; ``blocks``
    the run's step contract (whose nodes it starts).
    """
    nodes = {block.node: block.module for block in blocks}
    logs, journals = (out / LOGS).resolve(), (out / JOURNALS).resolve()
    (logs / 'ros').mkdir(parents=True, exist_ok=True)
    journals.mkdir(exist_ok=True)
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain_id), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
           'ROS_LOG_DIR': str(logs / 'ros'), STATUS_DIR_ENV: str(logs), JOURNAL_DIR_ENV: str(journals),
           'PYTHONUNBUFFERED': '1', 'RCUTILS_COLORIZED_OUTPUT': '0'}
    return Graph(out.resolve(), env, namespace, cpu_placement(pin_cpus, sorted(os.sched_getaffinity(0)), list(nodes)),
                 nodes=nodes, producer_of=producers(blocks), started=started)


def launch(params: Parameters, out: Path, *, scenario: str, storage: str, domain_id: int | None,
           namespace: str = DEFAULT_NAMESPACE, parameter_files: list[str], overrides: list[str],
           replace: dict[str, str] | None = None, progress: ProgressCallback | None = None,
           live: tuple[str, int] | None = None) -> Summary:
    """Run the distributed loop into the (empty) run folder ``out``: bag, params.yaml, summary.json, logs/.

    ``live``: (host, port) of a live view (`rths_bringup.live`) to serve the loop's topics to Foxglove on.
    """
    return launch_graph(params, out, scenario=scenario, storage=storage, domain_id=domain_id, namespace=namespace,
                        parameter_files=parameter_files, overrides=overrides, replace=replace, progress=progress,
                        live=live).finish()


@dataclass
class Ended:
    """A run whose processes have all ended, its bag still to be written from the journals (`finish`)."""

    graph: Graph
    fault: Fault | None
    stop: StopRequest
    params: Parameters
    scenario: str
    storage: str
    domain_id: int
    parameter_files: list[str]
    overrides: list[str]
    progress: ProgressCallback | None
    start: float

    def finish(self, writer: BagWrite | None = None) -> Summary:
        """The bag written (by ``writer``, else here with progress) and the run's summary (not yet written)."""
        write_run_bag(self.graph, self.storage, self.progress, self.start, writer)
        self.graph.mark('cleaned_up')
        wall = time.perf_counter() - self.start
        return graph_summary(self.params, self.graph, self.fault, self.stop.requested, self.scenario, self.storage,
                             self.domain_id, wall, self.parameter_files, self.overrides)


def launch_graph(params: Parameters, out: Path, *, scenario: str, storage: str, domain_id: int | None,
                 namespace: str = DEFAULT_NAMESPACE, parameter_files: list[str], overrides: list[str],
                 replace: dict[str, str] | None = None, progress: ProgressCallback | None = None,
                 live: tuple[str, int] | None = None) -> Ended:
    """`launch` up to the end of the run's processes (its domain free again): the bag is `Ended.finish`'s."""
    replace = replace or {}
    blocks = loop_of(params)
    nodes = [block.node for block in blocks]
    unknown = set(replace) - set(nodes)
    if unknown:
        raise LaunchError(f'--node {", ".join(sorted(unknown))}: not a node of the loop ({", ".join(nodes)})')
    params_file = out / PARAMS_FILE
    try:
        (out / LOGS / 'ros').mkdir(parents=True)
        params_file.write_text(to_yaml(params), encoding='utf-8')
    except OSError as err:  # the folder was made and probed a moment ago: it stopped taking writes
        raise WriteError(out, err) from err
    samples, dt = params.run.exchanges, params.run.dt_exchange  # messages per topic, and their spacing
    start = time.perf_counter()
    fault: Fault | None = None
    stop = StopRequest()
    with domain(domain_id) as chosen, stop.installed():
        graph = graph_for(out, chosen, namespace, params.ros.pin_cpus, start, blocks)
        try:
            fault = _run(graph, params, params_file.resolve(), namespace, storage, replace, samples, dt, stop,
                         progress, start, run_id_of(params, out), live)
        except OSError as err:  # a process's log could not be opened: the folder stopped taking writes
            fault = Fault('launcher', 'failed', str(WriteError(out, err)))
        finally:
            graph.mark('run_ended')  # finished, a fault found or a stop asked: from here the launcher tears down
            graph.stop([MANAGER, LIVE, *graph.nodes])
            graph.stop([RECORDER], grace=10.0)
            graph.drain_events()
            graph.loop_window = loop_window(graph, RECORDER in graph.children)
            if fault is not None and fault.node in graph.nodes:  # the recorder's final word, not its last progress
                fault.last_t = graph.last_t(fault.node, dt)
            clean_shared_memory(graph.env)
            fault = _named_write_error(graph, fault)
    return Ended(graph, fault, stop, params, scenario, storage, chosen, parameter_files, overrides, progress, start)


def run_id_of(params: Parameters, out: Path) -> str:
    """The run's ros.run_id: the user's, or the run folder's name and a random token (a run of its own)."""
    return params.ros.run_id or f'{out.resolve().name}-{secrets.token_hex(4)}'


def _run(graph: Graph, params: Parameters, params_file: Path, namespace: str, storage: str,
         replace: dict[str, str], samples: int, dt: float, stop: StopRequest, progress: ProgressCallback | None,
         start: float, run_id: str, live: tuple[str, int] | None = None) -> Fault | None:
    # the bench's nodes journal every output; the recorder only takes what a replacement publishes
    graph.recorded = recorded_topics(graph, replace)
    graph.journals = JournalWatch(graph.out / JOURNALS, params.ros.frame_id,
                                  [name for name in graph.nodes if name not in replace])
    if graph.recorded:  # the bench's nodes wait for it (their first samples are the replacement's inputs)
        graph.env[RECORDER_READY_ENV] = str(graph.out / LOGS / RECORDER_READY_FILE)
    for name, module in graph.nodes.items():
        # the bench's own nodes run SCHED_BATCH; a replacement (a rig's driver) keeps its own policy
        # and a replacement publishes every sample of its record-only topics for the recorder (it may not journal)
        # a replacement's command runs where rths was started, so that its relative paths are the user's
        graph.start(name, node_command(name, module, params_file, namespace, replace, run_id),
                    policy='default' if name in replace else 'batch',
                    without=(JOURNAL_DIR_ENV,) if name in replace else (),
                    cwd=Path.cwd() if name in replace else None)
    manager = Manager(graph, params)
    # a recorder starts with the nodes (its start-up overlaps theirs) but subscribes only once the
    # loop is connected, so that every writer serves its loop readers before the recorder
    recorder = graph.start(RECORDER, [sys.executable, '-m', 'rths_bringup.recorder', '--out',
                                      str(graph.out / BAG_DIR), '--storage', storage,
                                      '--topics', *graph.recorded, '--ros-args',
                                      '--params-file', str(params_file), '-r', f'__ns:={namespace}',
                                      '-p', f'ros.run_id:={run_id}'],
                           stdout_pipe=True, policy='idle') if graph.recorded else None
    # the loop is connected when each of the bench's own nodes has matched its peers in both directions;
    # a replacement may say so too (a bench node from elsewhere, e.g. colcon's install/) or not (a
    # rig's driver): it gets REPLACEMENT_READY_S more, then its peers' matches stand for it
    ours = [name for name in graph.nodes if name not in replace]
    deadline = time.monotonic() + params.ros.startup_timeout
    ours_ready_at: float | None = None
    held_since: dict[str, float] = {}
    while True:
        ready = {name for name in graph.nodes if (graph.out / LOGS / f'{name}.ready').exists()}
        if ours_ready_at is None and ready.issuperset(ours):
            ours_ready_at = time.monotonic()
        if ours_ready_at is not None and (ready.issuperset(replace)
                                          or time.monotonic() - ours_ready_at > REPLACEMENT_READY_S):
            break
        for name in graph.nodes:
            code = graph.children[name].proc.poll()
            if code is not None:
                status = graph.status(name)
                # a node that waited for the recorder (the launcher held it back for a peer that did not connect)
                # or stopped because a peer did: that peer's own report comes within seconds and says more
                waited = status is not None and (status.get('waiting_for') == 'recorder'
                                                 or status.get('status') == PEER_STOPPED)
                if waited and time.monotonic() - held_since.setdefault(name, time.monotonic()) < (
                        STARTUP_REPORT_GRACE_S) and any(graph.children[n].proc.poll() is None
                                                        for n in graph.nodes if n != name):
                    continue
                return fault_of(graph, name, code, status, dt)
        refused = manager.fault(graph)
        if refused is not None:
            return refused
        if recorder is not None and recorder.proc.poll() is not None:
            # the recorder gives up as the nodes do (ros.startup_timeout); a node's own report, which it writes
            # after its log reached /rosout, says why the loop did not connect: it comes within the grace
            ended_at = held_since.setdefault(RECORDER, time.monotonic())
            if not (time.monotonic() - ended_at < STARTUP_REPORT_GRACE_S
                    and any(graph.children[n].proc.poll() is None for n in graph.nodes)):
                graph.drain_events()
                return Fault(RECORDER, 'failed', graph.write_error or
                             f'the recorder ended before the loop started (see {recorder.log})')
        if time.monotonic() > deadline + STARTUP_REPORT_GRACE_S:  # a node's own report names what it waits for
            late = [n for n in ours if n not in ready]
            return Fault(late[0], 'timeout', f'{", ".join(late)} did not connect to the loop within '
                         f'{params.ros.startup_timeout} s')
        if stop.requested:
            return None
        time.sleep(0.02)
    if recorder is not None:
        (graph.out / LOGS / RECORDER_GO_FILE).touch()
    graph.mark('connected')
    # no wait for the recorder here: the nodes wait for it to match, and the loop below watches it
    doings = Activities(graph)

    def report(note: str = '') -> None:
        if progress:
            done = min(graph.done().values(), default=0)  # every topic's exchanges on disk
            progress(min(done, samples), samples, time.perf_counter() - start, note or doings.line())

    first_timeout: float | None = None
    finished_at: dict[str, float] = {}
    # the nodes wait ros.startup_timeout over the loop's first round (their peers start), ros.timeout after it
    first_round = startup_exchanges(loop_of(params))
    stall = Stall(params.ros.startup_timeout + STALL_MARGIN_S)
    while True:
        graph.drain_events()
        doings.look()
        report()
        if _received_all(graph, first_round):
            stall.limit = params.ros.timeout + STALL_MARGIN_S
        if live is not None and LIVE not in graph.children and _received_all(graph, 1):
            start_live(graph, params_file, live)  # the loop runs (any recorder matched): the view is not its reader
        if stop.requested:
            return None
        refused = manager.fault(graph)
        if refused is not None:
            return refused
        ended = {name: child.proc.poll() for name, child in graph.children.items() if name in graph.nodes}
        for name, code in ended.items():
            status = graph.status(name)
            if status is not None and status['status'] == 'finished':
                ended[name] = finished(graph, name, code, finished_at)
            elif code is not None and code != 0:
                # a node that stopped because a peer told it so (rths_common.stops) is not to blame: the peer is
                if status is None or status['status'] not in ('timeout', 'interrupted', PEER_STOPPED):
                    return fault_of(graph, name, code, status, dt)
                if status['status'] == 'timeout' and first_timeout is None:
                    first_timeout = time.monotonic()
        reported = {name: graph.status(name) for name in graph.nodes}
        all_finished = all(r is not None and r['status'] == 'finished' for r in reported.values())
        # a node's work off the loop (a rig's ramps at its controller's pace) is life; a run whose every
        # node reported finished is never a stall, whatever its teardown takes
        if first_timeout is None and not all_finished and stall.stalled(graph.activity() + doings.count):
            newest = {**(graph.journals.read()[1] if graph.journals is not None else {}), **graph.last}
            return Fault('graph', 'stalled', f'no message for {stall.limit:g} s and no node reported why; '
                         f'the newest stamps: {newest}')
        if first_timeout is not None and (time.monotonic() - first_timeout > params.ros.timeout + 1.0
                                          or all(code is not None for code in ended.values())):
            return hung_node(graph, dt)
        told = [name for name, code in ended.items() if code not in (None, 0)
                and (graph.status(name) or {}).get('status') == 'interrupted']
        if told and all(code is not None for code in ended.values()):  # a node stopped by a signal, its peers told
            return fault_of(graph, told[0], ended[told[0]] or 1, graph.status(told[0]), dt)
        driving = [name for name in replace if ended[name] is None]
        if driving and all(ended[name] == 0 for name in ours) and _received_all(graph, samples):
            graph.stop(driving)  # a driver runs until it is stopped: the run has every sample
            ended.update(dict.fromkeys(driving, 0))
        if all(code == 0 for code in ended.values()):
            graph.mark('nodes_ended')
            break
        if recorder is not None and (recorder.proc.poll() not in (None, 0)
                                     or (recorder.proc.poll() == 0 and not _complete(graph))):
            return Fault(RECORDER, 'failed', graph.write_error or f'the recorder ended early (see {recorder.log})')
        time.sleep(0.05)
    if recorder is not None:  # it stops once it has every sample of the replaced node's topics
        stall = Stall(params.ros.timeout)
        while recorder.proc.poll() is None and not stall.stalled(graph.events_seen):
            graph.drain_events()
            report(graph.writing or 'writing the bag')
            time.sleep(0.02)
        graph.drain_events()
        graph.mark('recorder_ended')
    report()
    return None


def loop_window(graph: Graph, recorded: bool) -> tuple[float, float] | None:
    """When the loop ran (seconds since the epoch): the recorder's first and last message, else the nodes' own.

    A node reports when its loop started and when its last sample went out (journaled): the
    window is the earliest start to the latest end.
    """
    if recorded:
        done = graph.recorder_done or {}
        first, last = done.get('first_at'), done.get('last_at')
    else:
        reports = [graph.status(name) or {} for name in graph.nodes]
        starts = [r['loop_started_at'] for r in reports if r.get('loop_started_at')]
        ends = [r['last_sample_at'] for r in reports if r.get('last_sample_at')]
        first, last = (min(starts), max(ends)) if starts and ends else (None, None)
    return (float(first), float(last)) if first and last and last > first else None


def _named_write_error(graph: Graph, fault: Fault | None) -> Fault | None:
    """The fault of a run whose folder stopped taking writes names the path and the operating system's error.

    A node or the recorder that could write its report said so itself; one that could not (a full
    disk takes its report too) is known by its exit status only: the run folder is tried here.
    """
    if fault is None or 'cannot write ' in fault.message:
        return fault
    try:
        probe_write(graph.out / JOURNALS if (graph.out / JOURNALS).is_dir() else graph.out)
    except OSError as err:
        return Fault(fault.node, 'failed', f'{WriteError(graph.out, err)} (the run stopped where {fault.node} '
                     f'{fault.status}: {fault.message})', fault.last_t)
    return fault


def recorded_topics(graph: Graph, replace: dict[str, str]) -> list[str]:
    """What a recorder takes: every topic of a node replaced by a foreign one (the bench's nodes journal theirs)."""
    return [t.name for t in ALL_TOPICS if graph.producer_of.get(t.name) in replace]


def _received_all(graph: Graph, samples: int) -> bool:
    """Every topic of the run has ``samples`` exchanges on disk (the nodes' journals, the recorder's counts)."""
    done = graph.done()
    return len(done) == len(graph.producer_of) and min(done.values()) >= samples


def _complete(graph: Graph) -> bool:
    """The recorder said it has every sample."""
    graph.drain_events()
    return graph.recorder_done is not None and graph.recorder_done.get('reason') == 'complete'
