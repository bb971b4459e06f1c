"""summary.json: what a run says about itself, built here for the in-process and the distributed engine alike."""

from __future__ import annotations

import contextlib
import json
import tempfile
from dataclasses import asdict, dataclass, field
from importlib.metadata import version
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from rths_analysis.bag import read_topics
from rths_analysis.errors import BagError
from rths_analysis.realtime_report import realtime_summary
from rths_analysis.rundata import planar_pose, planar_wrench
from rths_bringup.placement import RECORDER
from rths_bringup.processes import JOURNALS, LOGS
from rths_common.params import Parameters
from rths_common.stable_step import early_divergence_note
from rths_common.topics import EXP_STATE, IP_ACTUAL, IP_COMMAND, NUM_STATE, WRENCH_FEEDBACK, WRENCH_MEASURED

if TYPE_CHECKING:
    from rths_bringup.diagnosis import Fault
    from rths_bringup.processes import Graph
    from rths_common.errors import SafetyStopError
    from rths_engine.engine import Row, Simulation

Status = Literal['finished', 'diverged', 'interrupted', 'failed', 'held', 'aborted']
"""'held' and 'aborted': the safety supervisor stopped the run at that level (docs/SAFETY.md)."""
SUMMARY_FILE = 'summary.json'
BAG_DIR = 'bag'
INITIAL_KEYS = ('beam_equilibrium', 'preloads', 'rig')
"""What a node's status says of its block's start, taken into the summary's initial_state."""


@dataclass
class Summary:
    """What summary.json says about a run."""

    scenario: str
    engine: str
    status: Status
    reason: str | None
    samples: int
    samples_expected: int
    exchanges: int
    exchanges_expected: int
    exchange_every: int
    t_end: float | None
    wall_time_s: float
    real_time_factor: float
    finished: bool
    storage: str
    parameter_files: list[str]
    overrides: list[str]
    final_state: dict[str, Any] = field(default_factory=dict)
    initial_state: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=dict)

    def write(self, out: Path) -> Path | None:
        """summary.json into the run folder or, where that cannot be written, `elsewhere`; None: printed on stdout.

        A full disk or a removed folder must not lose the run's account of itself.
        """
        text = json.dumps(asdict(self), indent=2) + '\n'
        for path in (out / SUMMARY_FILE, elsewhere(out)):
            try:
                path.write_text(text, encoding='utf-8')
            except OSError:
                with contextlib.suppress(OSError):
                    path.unlink(missing_ok=True)  # no half a summary
                continue
            return path
        print(text, end='', flush=True)
        return None


def summary_location(out: Path) -> Path | None:
    """Where `Summary.write` put a run's summary: its folder, `elsewhere`, or nowhere (printed)."""
    return next((path for path in (out / SUMMARY_FILE, elsewhere(out)) if path.is_file()), None)


def elsewhere(out: Path) -> Path:
    """Where a run's summary goes when its folder cannot take it: the system's temporary folder, named for the run."""
    name = str(out.absolute()).strip('/').replace('/', '_') or 'run'
    return Path(tempfile.gettempdir()) / f'rths-summary-{name}.json'


def versions() -> dict[str, str]:
    """Versions of what computed the run."""
    return {name: version(name) for name in ('rths_bringup', 'rosbags', 'numpy', 'ros-jazzy-rclpy')}


def summarize(params: Parameters, *, engine: str, scenario: str, status: Status, reason: str | None, samples: int,
              exchanges: int, wall: float, storage: str, parameter_files: list[str], overrides: list[str],
              final_state: dict[str, Any], initial_state: dict[str, Any], extra: dict[str, Any]) -> Summary:
    """The summary of either engine: the simulated span is the last exchange's t_j."""
    run = params.run
    t_end = (exchanges - 1) * run.dt_exchange if exchanges else None
    note = early_divergence_note(params.flat(), samples) if status == 'diverged' else None
    reason = f'{reason}; {note}' if note else reason
    return Summary(
        scenario=scenario, engine=engine, status=status, reason=reason, samples=samples,
        samples_expected=run.steps + 1, exchanges=exchanges, exchanges_expected=run.exchanges,
        exchange_every=run.exchange_every, t_end=t_end, wall_time_s=wall,
        real_time_factor=(t_end or 0.0) / wall if wall > 0 else 0.0, finished=status == 'finished',
        storage=storage, parameter_files=parameter_files, overrides=overrides, final_state=final_state,
        initial_state=initial_state, extra=extra, versions=versions())


def engine_summary(params: Parameters, sim: Simulation | None, last: Row | None, scenario: str, status: Status,
                   reason: str | None, wall: float, storage: str, parameter_files: list[str],
                   overrides: list[str]) -> Summary:
    """The summary of an in-process run: its final state from the last row, its start from the blocks' reports."""
    samples = sim.samples if sim else 0
    exchanges = sim.exchange if sim else 0
    t_end = (exchanges - 1) * params.run.dt_exchange if exchanges else None
    final: dict[str, Any] = {}
    initial: dict[str, Any] = {}
    extra: dict[str, Any] = {}
    if last is not None and sim is not None:
        row = dict(zip(sim.topics, last, strict=True))
        final = {'t': t_end, 'disc': _pose(row[NUM_STATE.name]), 'beam': _pose(row[EXP_STATE.name]),
                 'q_ip': _pose(row[IP_COMMAND.name]), 'q_ip_actual': _pose(row[IP_ACTUAL.name]),
                 'f_measured': _wrench(row[WRENCH_MEASURED.name]), 'f_npc': _wrench(row[WRENCH_FEEDBACK.name])}
    if sim is not None:
        initial = {'beam_table_5_1': _pose((params.exp.x_0, params.exp.y_0, params.exp.phi_0)), **sim.reports()}
        extra = {'contract': [block.name for block in sim.order], **safety_extra(sim.report(), sim.safety_stop)}
    return summarize(params, engine='inprocess', scenario=scenario, status=status, reason=reason, samples=samples,
                     exchanges=exchanges, wall=wall, storage=storage, parameter_files=parameter_files,
                     overrides=overrides, final_state=final, initial_state=initial, extra=extra)


def safety_extra(report: dict[str, Any], stop: SafetyStopError | dict[str, Any] | None) -> dict[str, Any]:
    """The summary's safety entries: the supervisor's account, the ramps, the stop (limit, level, t, value).

    On the rig also the staleness of its measurements (age t_j − t_m: median, p99, max, how many over one T_x).
    """
    acted = stop if isinstance(stop, dict) or stop is None else stop.as_dict()
    staleness = {'staleness': report['staleness']} if report.get('staleness') is not None else {}
    return {'safety': report.get('safety'), 'ramps': report.get('ramps'), 'safety_stop': acted, **staleness}


def _pose(pose: tuple[float, ...]) -> dict[str, float]:
    return dict(zip(('x', 'y', 'phi'), pose, strict=True))


def _wrench(wrench: tuple[float, ...]) -> dict[str, float]:
    return dict(zip(('f_x', 'f_y', 'm_z'), wrench, strict=True))


def graph_summary(params: Parameters, graph: Graph, fault: Fault | None, stopped_by: str | None, scenario: str,
                  storage: str, domain_id: int, wall: float, parameter_files: list[str],
                  overrides: list[str]) -> Summary:
    """The summary of a distributed run, from the nodes' reports and what the recorder counted."""
    statuses = {name: graph.status(name) for name in graph.nodes}
    run = params.run
    exchanges = min(graph.counts.values()) if graph.counts else 0
    samples = min(max(exchanges - 1, 0) * run.exchange_every + 1, run.steps + 1) if exchanges else 0
    status: Status
    reason = None
    diverged = sorted((s['sample'], i, s['message']) for i, s in enumerate(statuses.values())
                      if s and s['status'] == 'diverged')  # the earliest sample; the contract's order on a tie
    stops = sorted((s['sample'], i, s) for i, s in enumerate(statuses.values())
                   if s and s['status'] in ('held', 'aborted'))  # the supervisor's, or the master's lateness
    stop: dict[str, Any] | None = stops[0][2] if stops and (not diverged or stops[0][0] < diverged[0][0]) else None
    if stop is not None:
        status, reason = stop['status'], stop['message']
        if (stop.get('safety_stop') or {}).get('t', 0.0) < 0:  # on the ramp into the loop: before sample 0
            samples = exchanges = 0
        else:
            samples = stop['sample'] + 1
            exchanges = stop['sample'] // run.exchange_every + 1  # the engine's: every one up to the stop's
    elif diverged:
        status, reason = 'diverged', diverged[0][2]
        samples = diverged[0][0]
        exchanges = -(-samples // run.exchange_every)  # those the engine has: every one before the bad sample
    elif fault is not None:
        status, reason = 'failed', f'{fault.node} {fault.status}: {fault.message}'
    elif stopped_by is not None:
        status, reason = 'interrupted', f'stopped by {stopped_by} after {samples} samples'
    elif exchanges == run.exchanges and graph.bag_error is None:
        status = 'finished'
    elif exchanges == run.exchanges:
        status, reason = 'failed', 'every sample was recorded'
    else:
        status, reason = 'failed', f'the journals hold only {exchanges} of {run.exchanges} exchanges on every topic'
    if graph.bag_error is not None:
        reason = (f'{reason}; the bag could not be written ({graph.bag_error}): every message recorded is in '
                  f'{graph.out / JOURNALS}, and `rths merge {graph.out}` writes the bag from it')
    simulated = max(exchanges - 1, 0) * run.dt_exchange
    initial: dict[str, Any] = {'beam_table_5_1': {'x': params.exp.x_0, 'y': params.exp.y_0, 'phi': params.exp.phi_0}}
    for report in statuses.values():  # what each block says of its start (exp or the rig: the beam; num: preloads)
        initial.update({key: report[key] for key in INITIAL_KEYS if report and key in report})
    final = (_final_state(graph.out / BAG_DIR, graph.namespace, run.dt_exchange)
             if samples and (graph.out / BAG_DIR).is_dir() else {})
    checked = next((r for r in statuses.values() if r and r.get('safety') is not None), {})
    safety = {**safety_extra(checked, stop.get('safety_stop') if stop else None),
              'realtime': realtime_summary(params, graph.out / LOGS, statuses)}
    return summarize(
        params, engine='distributed', scenario=scenario, status=status, reason=reason, samples=samples,
        exchanges=exchanges, wall=wall, storage=storage, parameter_files=parameter_files, overrides=overrides,
        final_state=final, initial_state=initial,
        extra={'domain_id': domain_id,  # the CPU of each process that ran (no recorder without a replaced node)
               'cpu_placement': {name: cpu for name, cpu in graph.placement.items() if name in graph.children},
               'bag_written_by': graph.bag_written_by,
               'bag_write_s': (graph.recorder_done or {}).get('write_s'), 'timeline_s': graph.timeline,
               'messages_per_topic': graph.counts, **_loop_timing(graph, simulated),
               'cpu_s': {**{n: (r or {}).get('cpu_s') for n, r in statuses.items()},
                         **({RECORDER: (graph.recorder_done or {}).get('cpu_s')}
                            if RECORDER in graph.children else {})},
               'node_loop_s': {n: (r or {}).get('loop_s') for n, r in statuses.items()},
               'fault': None if fault is None else fault.__dict__,
               'foreign_publishers': {**{n: r['foreign_publishers'] for n, r in statuses.items()
                                         if r and r.get('foreign_publishers')},
                                      **({RECORDER: (graph.recorder_done or {})['foreign']}
                                         if (graph.recorder_done or {}).get('foreign') else {})},
               'nodes': {name: {'exit_code': graph.children[name].proc.returncode if name in graph.children else None,
                                'status': s['status'] if s else None, 'message': s['message'] if s else None}
                         for name, s in statuses.items()}, **safety})


def _loop_timing(graph: Graph, simulated: float) -> dict[str, float | list[float]]:
    """Wall time from the first sample to the last (the nodes' or a recorder's): the loop without start-up and teardown.

    Also when that was (seconds since the epoch), so that a benchmark can tell what the machine did meanwhile.
    """
    if graph.loop_window is None:
        return {}
    first, last = graph.loop_window
    return {'loop_wall_time_s': last - first, 'loop_real_time_factor': simulated / (last - first),
            'loop_window_epoch_s': [first, last]}


def _final_state(bag: Path, namespace: str, dt: float) -> dict[str, Any]:
    """The last sample every topic has, from the bag."""
    topics = {'disc': NUM_STATE, 'beam': EXP_STATE, 'q_ip': IP_COMMAND, 'q_ip_actual': IP_ACTUAL,
              'f_measured': WRENCH_MEASURED, 'f_npc': WRENCH_FEEDBACK}
    try:
        data, _ = read_topics(bag, [t.resolve(namespace) for t in topics.values()])
    except (BagError, OSError):  # a bag the run could not write whole: its journals are what counts
        return {}
    n = min(len(stamps) for stamps, _ in data.values())
    if n == 0:  # stopped before its first sample
        return {}
    out: dict[str, Any] = {'t': (n - 1) * dt}
    for key, topic in topics.items():
        values = data[topic.resolve(namespace)][1][n - 1:n]
        planar = planar_pose(values) if topic.msgtype.endswith('PoseStamped') else planar_wrench(values)
        names = ('x', 'y', 'phi') if topic.msgtype.endswith('PoseStamped') else ('f_x', 'f_y', 'm_z')
        out[key] = dict(zip(names, (float(v) for v in planar[0]), strict=True))
    return out
