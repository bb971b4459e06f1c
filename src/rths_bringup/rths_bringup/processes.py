"""The processes of one run: started with their logs, watched (reports, journals, a recorder's events), stopped."""

from __future__ import annotations

import contextlib
import json
import os
import queue
import shlex
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from rths_bringup.journal_watch import JournalWatch
from rths_bringup.placement import Policy, prepare_child
from rths_common.topics import TOPICS

STOP_GRACE_S = 8.0  # longer than a node's own teardown watchdog (rths_common.ros.shut_down)
LOGS = 'logs'
JOURNALS = 'journals'
"""Where, in a run folder, the processes journal what the bag will hold (the launcher writes it from there)."""


@dataclass
class Child:
    """One started process."""

    name: str
    proc: subprocess.Popen[bytes]
    log: Path


@dataclass
class Graph:
    """The processes of one run and what is known of them."""

    out: Path
    env: dict[str, str]
    namespace: str
    placement: dict[str, int] = field(default_factory=dict)
    """CPU of each process, see `cpu_placement`."""
    children: dict[str, Child] = field(default_factory=dict)
    events: queue.Queue[dict[str, Any]] = field(default_factory=queue.Queue)
    counts: dict[str, int] = field(default_factory=dict)
    last: dict[str, int] = field(default_factory=dict)
    recorder_done: dict[str, Any] | None = None
    events_seen: int = 0
    writing: str = ''
    """What the recorder says while it writes the bag."""
    nodes: dict[str, str] = field(default_factory=dict)
    """The run's nodes: name, module of its entry point (from the step contract)."""
    producer_of: dict[str, str] = field(default_factory=dict)
    """The node that publishes each topic."""
    recorded: list[str] = field(default_factory=list)
    """The topics the recorder takes (a replaced node's; the others the nodes journal themselves)."""
    journals: JournalWatch | None = None
    """The bench nodes' journals, watched: how far the run has got."""
    loop_window: tuple[float, float] | None = None
    """When the loop ran, seconds since the epoch (`rths_bringup.launcher.loop_window`)."""
    bag_written_by: str = 'recorder'
    bag_error: str | None = None
    """Why the bag could not be written from the journals (they are kept: `rths merge` writes it later)."""
    write_error: str | None = None
    """The recorder's word that it could not write its journal (path and the operating system's error)."""
    started: float = field(default_factory=time.perf_counter)
    """When the run began (time.perf_counter)."""
    timeline: dict[str, float] = field(default_factory=dict)
    """Seconds from the start to each phase's end (in the summary: where a run's wall time went)."""

    def mark(self, phase: str) -> None:
        """Note that ``phase`` has ended now."""
        self.timeline[phase] = round(time.perf_counter() - self.started, 3)

    def start(self, name: str, command: Sequence[str], stdout_pipe: bool = False,
              policy: Policy = 'default', without: Sequence[str] = (), cwd: Path | None = None) -> Child:
        """Start one process with its log file, less the variables ``without`` (``policy``: `prepare_child`).

        It runs in the run folder, or in ``cwd`` (a user's command: where its relative paths were typed).
        """
        log = self.out / LOGS / f'{name}.log'
        handle = log.open('wb')
        cpu = self.placement.get(name)
        env = {k: v for k, v in self.env.items() if k not in without}
        proc = subprocess.Popen(list(command), env=env, stdout=subprocess.PIPE if stdout_pipe else handle,
                                stderr=handle, stdin=subprocess.DEVNULL, cwd=cwd or self.out,
                                preexec_fn=lambda: prepare_child(policy, cpu))  # noqa: PLW1509 - no locks taken
        handle.close()
        child = Child(name, proc, log)
        self.children[name] = child
        if stdout_pipe:
            assert proc.stdout is not None
            threading.Thread(target=self._read_events, args=(proc.stdout,), daemon=True).start()
        return child

    def _read_events(self, stream: IO[bytes]) -> None:
        for line in stream:
            with contextlib.suppress(ValueError):
                self.events.put(json.loads(line))

    def drain_events(self) -> list[dict[str, Any]]:
        """Recorder events since the last call; keeps counts up to date."""
        events: list[dict[str, Any]] = []
        while True:
            try:
                event = self.events.get_nowait()
            except queue.Empty:
                return events
            self.events_seen += 1
            if 'counts' in event:
                self.counts, self.last = event['counts'], event['last']
            if event.get('event') == 'writing':
                self.writing = f'writing the bag: {event["written"]} of {event["of"]} messages'
            if event.get('event') == 'done':
                self.recorder_done = event
            if event.get('event') == 'write_error':
                self.write_error = str(event['message'])
            events.append(event)

    def status(self, name: str) -> dict[str, Any] | None:
        """What a node wrote about how it ended."""
        path = self.out / LOGS / f'{name}.status.json'
        return json.loads(path.read_text(encoding='utf-8')) if path.is_file() else None

    def done(self) -> dict[str, int]:
        """Per topic, the exchanges on disk so far: the nodes' journals' (from their sizes), the recorder's counts."""
        return {**(self.journals.exchanges() if self.journals is not None else {}), **self.counts}

    def activity(self) -> int:
        """A count that grows while the loop runs: bytes journaled by the nodes and messages the recorder got."""
        return (self.journals.sizes() if self.journals is not None else 0) + sum(self.counts.values())

    def last_t(self, name: str, dt: float) -> float | None:
        """The last t_k a node's journal or the recorder holds of it (its newest output stamp)."""
        last = dict(self.last)
        if self.journals is not None and name not in self.recorded_nodes():
            last.update(self.journals.read([name])[1])
        stamps = [last.get(t.name, -1) for t in TOPICS if self.producer_of.get(t.name) == name]
        newest = max(stamps, default=-1)
        return newest * 1e-9 if newest >= 0 else None

    def recorded_nodes(self) -> set[str]:
        """The nodes whose topics the recorder takes (replaced ones: they journal nothing)."""
        return {self.producer_of[t] for t in self.recorded if t in self.producer_of}

    def stop(self, names: Sequence[str], grace: float = STOP_GRACE_S) -> None:
        """End the named processes (`end_processes`)."""
        end_processes([self.children[n].proc for n in names if n in self.children], grace)


def end_processes(procs: Sequence[subprocess.Popen[bytes]], grace: float = STOP_GRACE_S) -> None:
    """SIGCONT (a stopped process cannot take a signal otherwise) and SIGINT, then SIGKILL after ``grace`` s."""
    live = [proc for proc in procs if proc.poll() is None]
    for proc in live:
        with contextlib.suppress(ProcessLookupError):
            os.kill(proc.pid, signal.SIGCONT)
            proc.send_signal(signal.SIGINT)
    deadline = time.monotonic() + grace
    for proc in live:
        try:
            proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


NODE_LOG_LEVEL_ENV = 'RTHS_NODE_LOG_LEVEL'
"""The log level of the bench's nodes under the launcher (default warn: quiet unless asked, e.g. info)."""


def node_command(name: str, module: str, params_file: Path, namespace: str, replace: dict[str, str],
                 run_id: str = '') -> list[str]:
    """How a node is started: its module with the run's parameters (and its ros.run_id), or the user's replacement."""
    ros = ['--ros-args', '--params-file', str(params_file), '-r', f'__ns:={namespace}',
           *(['-p', f'ros.run_id:={run_id}'] if run_id else [])]
    if name in replace:
        return [*shlex.split(replace[name]), *ros]
    return [sys.executable, '-m', module, *ros, '--log-level', os.environ.get(NODE_LOG_LEVEL_ENV, 'warn')]
