"""recorder_node: every topic the run's step contract names (or ``--topics``), serialised as it travels, into a bag.

Bag timestamps are the messages' header stamps (simulated time), so a distributed
run gives the same bag as the in-process engine. During the run the messages go to a
journal beside the bag (`rths_common.journal`: raw bytes, one file write per batch); the
bag is written from it once the loop has ended, because writing it through rosbags while
the loop runs slowed the loop (docs/PERFORMANCE.md). Under the launcher the nodes journal their
own outputs; it runs only for a node replaced by a lab's own (``--node``), records that node's topics
into the run's journals/, and the launcher writes the bag from every journal. It
stops when every topic has all its samples, or on SIGINT/SIGTERM after draining what is
still in flight (exit 130, 143 as the nodes); either way the bag is written and closed valid (a second
signal does not cut that short). It records one run (`rths_bringup.recorder_guard`: the producers'
handshakes, ros.run_id) and gives up, with the bag of what it has and exit 1, when no publisher or
no first sample comes within ros.startup_timeout, or no sample for ros.idle_timeout. On stdout it
reports JSON lines: ``ready`` once subscribed, ``progress`` a few times a second,
``writing`` while it writes the bag, ``done`` at the end (started by hand, into a log file in
the ROS log folder instead); a person reads a line for each in the ROS log (console, /rosout,
ROS_LOG_DIR).

    recorder_node --out runs/x/bag [--storage mcap] --ros-args --params-file config/paper.yaml -r __ns:=/rths
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import FrameType

import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from rths_analysis.bag import Storage
from rths_analysis.journal import journal_of, write_bag
from rths_bringup.errors import RecorderError
from rths_bringup.recorder_guard import NAME, RunGuard, poll, wait_for_run
from rths_common import cdr
from rths_common.errors import ParameterError, WriteError
from rths_common.journal import SUFFIX, JournalWriter
from rths_common.lockstep_io import RECORDER_READY_FILE, WAIT_SLICE_NS
from rths_common.params import Parameters
from rths_common.ros import LOOP_QOS, msg_class, prepare_environment
from rths_common.session import (
    EXIT_FAILED,
    EXIT_FINISHED,
    EXIT_OF_SIGNAL,
    EXIT_WRITE_ERROR,
    JOURNAL_DIR_ENV,
    RECORDER_GO_FILE,
    STATUS_DIR_ENV,
    ros_parameters,
)
from rths_common.step import loop_of
from rths_common.topics import ALL_TOPICS, Topic

DRAIN_QUIET_S = 0.3
"""After a stop request, end once nothing has arrived for this long."""
DRAIN_MAX_S = 3.0
PROGRESS_EVERY_S = 0.2
GUARD_EVERY_S = 1.0
"""How often the recorder looks at the graph for a producer replaced by another run's (`RunGuard.replaced`);
twenty times as often before the first sample, so that a recorder whose run failed leaves the next one soon."""
BATCH_S = 0.02


READABLE_EVERY_S = 5.0
"""A person-readable progress line at most this often."""
_said: dict[str, object] = {'progress_at': 0.0, 'writing': False, 'log': None}
LOGGER = [get_logger(NAME)]
"""The recorder's ROS logger: the console (logs/recorder.log under the launcher); once its node is up, the node's
(`record`), on /rosout and in the ROS_LOG_DIR files too."""


def say(kind: str, **fields: object) -> None:
    """An event: JSON for the launcher (its pipe) or, started by hand, the log file; a readable line in the ROS log.

    The line is logged at INFO, a stop other than a complete recording at WARN, a failure at ERROR.
    """
    line = json.dumps({'event': kind, **fields})
    if os.environ.get(STATUS_DIR_ENV):
        print(line, flush=True)
    else:
        log = _said['log']
        if log is None:
            folder = Path(os.environ.get('ROS_LOG_DIR') or Path(os.environ.get('ROS_HOME', '~/.ros')) / 'log')
            folder = folder.expanduser()
            folder.mkdir(parents=True, exist_ok=True)
            log = _said['log'] = folder / f'recorder_{os.getpid()}_{time.strftime("%Y%m%d-%H%M%S")}.jsonl'
            LOGGER[0].info(f'its events (JSON lines) go to {log}')
        with Path(str(log)).open('a', encoding='utf-8') as stream:
            stream.write(line + '\n')
    text = readable(kind, fields)
    if text:
        reason = str(fields.get('reason', 'complete'))
        with contextlib.suppress(OSError):  # under the launcher stderr is a log in the run folder: it may be full
            if kind != 'done' or reason == 'complete':  # one call per severity: rclpy binds it to the call's line
                LOGGER[0].info(text)
            elif reason.startswith('stopped by SIG'):
                LOGGER[0].warning(text)
            else:
                LOGGER[0].error(text)


def readable(kind: str, fields: dict[str, object]) -> str | None:
    """The line a person reads for an event (progress at most every `READABLE_EVERY_S`), or None."""
    counts = fields.get('counts')
    least = min(counts.values()) if isinstance(counts, dict) and counts else 0
    if kind == 'ready':
        return f'subscribed in {fields.get("namespace")}, waiting for the samples'
    if kind == 'progress':
        now = time.monotonic()
        if now - float(str(_said['progress_at'])) < READABLE_EVERY_S:
            return None
        _said['progress_at'] = now
        last = fields.get('last')
        newest = max(last.values()) if isinstance(last, dict) and last else -1
        return f'{least} samples on every topic, newest t = {max(newest, 0) * 1e-9:.3f} s'
    if kind == 'writing':
        if _said['writing']:
            return None
        _said['writing'] = True
        return f'writing the bag ({fields.get("of")} messages)'
    if kind == 'done':
        written = float(str(fields.get('write_s') or 0.0))
        return (f'{fields.get("reason")}, {fields.get("messages")} messages ({least} samples on every '
                'topic)' + (f', bag written in {written:.1f} s' if written > 0 else ''))
    return None


class Recorder:
    """Raw subscriptions on every topic of the loop, appended to the journal as they arrive."""

    def __init__(self, node: Node, journal: JournalWriter, samples: int, topics: Sequence[Topic]) -> None:
        self.node, self.journal, self.samples, self.topics = node, journal, samples, tuple(topics)
        self.subscription_objects = [node.create_subscription(msg_class(topic.msgtype), topic.name, _unused,
                                                              LOOP_QOS, raw=True) for topic in self.topics]
        self.subscriptions = [(topic, sub.handle) for topic, sub in zip(self.topics, self.subscription_objects,
                                                                         strict=True)]
        self.classes = [msg_class(topic.msgtype) for topic in self.topics]
        self.counts = {topic.name: 0 for topic in self.topics}
        self.sequences: dict[str, int] = {}
        """Per topic, the publication sequence number of the last message recorded: its producer's."""
        self.foreign: dict[str, int] = {}
        """Per topic, the messages of a second publisher left out of the bag."""
        self.last = {topic.name: -1 for topic in self.topics}
        self.wait_set = _rclpy.WaitSet(len(self.subscriptions), 0, 0, 0, 0, 0, node.context.handle)
        self.first_at: float | None = None
        """Wall time (s since the epoch) when the first message arrived, and the newest."""
        self.last_at: float | None = None
        self.heard_at = time.monotonic()
        """When the newest message arrived (time.monotonic), for the idle timeout; at first when it subscribed."""

    @staticmethod
    def wait_for_go(timeout: float, stop: list[str]) -> None:
        """Under the launcher, until it says the loop is connected (`RECORDER_GO_FILE`): the recorder matches last."""
        folder = os.environ.get(STATUS_DIR_ENV)
        if folder:
            go = Path(folder) / RECORDER_GO_FILE
            poll(go.exists, timeout, stop, lambda: f'recorder: the loop did not connect within {timeout} s')

    def wait_for_match(self, timeout: float, stop: list[str]) -> None:
        """Until every subscription has matched its publisher: a reader drops samples of writers it does not know."""
        def missing() -> list[str]:
            return [self.node.resolve_topic_name(t.name) for t, sub in zip(
                self.topics, self.subscription_objects, strict=True) if sub.get_publisher_count() < 1]

        poll(lambda: not missing(), timeout, stop,
              lambda: f'recorder: no publisher of {", ".join(missing())} matched within {timeout} s')

    def check_timeouts(self, startup_timeout: float, idle_timeout: float) -> None:
        """Silence up to ``startup_timeout`` s until every topic has had a first sample, ``idle_timeout`` s after.

        Longer: the run it records has stopped (a `RecorderError` saying so); the nodes start meanwhile.
        """
        silent = time.monotonic() - self.heard_at
        waiting = [self.node.resolve_topic_name(name) for name, count in self.counts.items() if not count]
        if waiting and silent > startup_timeout:
            raise RecorderError(f'recorder: no sample of {", ".join(waiting)} within {startup_timeout} s '
                                '(ros.startup_timeout): the loop did not start')
        if not waiting and silent > idle_timeout:
            raise RecorderError(f'recorder: no sample for {idle_timeout} s (ros.idle_timeout): the loop stopped; '
                                'the bag holds what came')

    def report_progress(self) -> None:
        """Counts and newest stamps per topic, for the launcher's progress and fault reports."""
        say('progress', counts=self.counts, last=self.last, first_at=self.first_at, last_at=self.last_at,
            foreign=self.foreign)

    @property
    def complete(self) -> bool:
        """Every topic has every sample."""
        return all(count >= self.samples for count in self.counts.values())

    def spin(self, timeout_ns: int) -> int:
        """Wait for messages and journal all that arrived; returns how many.

        After a wake-up it lets messages gather for `BATCH_S` (20 ms, some 50 samples of
        each topic) before taking them: the recorder is off the loop's critical path, and
        every wake-up costs the loop CPU.
        """
        ws = self.wait_set
        ws.clear_entities()
        for _, handle in self.subscriptions:
            ws.add_subscription(handle)
        ws.wait(timeout_ns)
        time.sleep(BATCH_S)
        written = 0
        add = self.journal.add
        sequences, foreign = self.sequences, self.foreign
        for i, (topic, handle) in enumerate(self.subscriptions):
            while (taken := handle.take_message(self.classes[i], True)) is not None:
                data, sequence = taken[0], taken[1]['publication_sequence_number']
                last = sequences.get(topic.name)
                if last is not None and sequence != last + 1:  # a second publisher's: not the loop's
                    foreign[topic.name] = foreign.get(topic.name, 0) + 1
                    continue
                sequences[topic.name] = sequence
                stamp = cdr.stamp_of(data)
                add(topic.name, stamp, data)
                self.counts[topic.name] += 1
                self.last[topic.name] = stamp
                written += 1
        self.journal.flush()
        if written:
            self.last_at = time.time()
            self.heard_at = time.monotonic()
            self.first_at = self.first_at or self.last_at
        return written


def _unused(_msg: object) -> None:
    raise AssertionError('the recorder takes its messages from its wait set')


def contract_topics(params: Parameters) -> list[Topic]:
    """Every topic the run's step contract names (the rig's too), in the order a bag holds them."""
    given = {topic.name for block in loop_of(params) for topic in block.gives}
    return [topic for topic in ALL_TOPICS if topic.name in given]


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``recorder_node``."""
    argv = sys.argv if argv is None else argv
    parser = argparse.ArgumentParser(prog='recorder_node', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', type=Path, required=True, help='bag folder to create')
    parser.add_argument('--storage', choices=['mcap', 'sqlite3'], default='mcap')
    parser.add_argument('--topics', nargs='*', default=None, metavar='TOPIC',
                        help="record only these topics (default: every topic of the run's step contract)")
    options = parser.parse_args(remove_ros_args(argv)[1:])
    try:  # `--out runs/x/bag` in a fresh checkout: the folder is made, as `rths run -o` makes its own
        options.out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        LOGGER[0].error(f'cannot make the folder of {options.out}: {err}')
        sys.exit(2)
    stop: list[str] = []

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stop.append(signal.Signals(signum).name)

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, on_signal)
    prepare_environment()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = Node(NAME, namespace='/rths', automatically_declare_parameters_from_overrides=True,
                allow_undeclared_parameters=True)
    try:
        params = ros_parameters(node)
    except ParameterError as err:
        node.get_logger().error(str(err))
        node.destroy_node()
        rclpy.shutdown()
        sys.exit(2)
    sys.exit(record(node, params, options.out, options.storage, options.topics, stop))


def record(node: Node, params: Parameters, out: Path, storage: Storage, only: list[str] | None, stop: list[str]) -> int:
    """Record the run into ``out`` (under the launcher into its journals), end the node: the exit status."""
    LOGGER[0] = node.get_logger()
    recorder: Recorder | None = None
    reason = 'complete'
    # under the launcher the nodes journal their record-only topics themselves: the recorder takes
    # the loop's topics into its own journal there, and the launcher writes the bag from them all
    folder = os.environ.get(JOURNAL_DIR_ENV)
    everything = contract_topics(params)
    topics = [t for t in ALL_TOPICS if t.name in only] if only else everything
    journal = Path(folder) / f'recorder{SUFFIX}' if folder else journal_of(out)
    sink: JournalWriter | None = None
    write_error: WriteError | None = None
    start_error: RecorderError | None = None
    timeout, idle = params.ros.startup_timeout, params.ros.idle_timeout
    try:
        with JournalWriter(journal, [topic.name for topic in topics]) as sink:
            guard = RunGuard(node, params, topics)  # the handshakes first: they are latched, the loop's topics not
            Recorder.wait_for_go(timeout, stop)
            LOGGER[0].info(f'waiting for the publishers of {len(topics)} topics ({", ".join(t.name for t in topics)}) '
                           f'of run {params.ros.run_id!r}, for up to {timeout:g} s (ros.startup_timeout)')
            wait_for_run(guard, timeout, stop)
            recorder = Recorder(node, sink, params.run.exchanges, topics)
            recorder.wait_for_match(timeout, stop)
            say('ready', namespace=node.get_namespace())
            if os.environ.get(STATUS_DIR_ENV):  # the bench's nodes wait for it before their first sample
                (Path(os.environ[STATUS_DIR_ENV]) / RECORDER_READY_FILE).touch()
            next_report = next_guard = time.monotonic()
            while not recorder.complete and not stop:
                recorder.spin(WAIT_SLICE_NS)
                if time.monotonic() >= next_report:
                    recorder.report_progress()
                    next_report = time.monotonic() + PROGRESS_EVERY_S
                    recorder.check_timeouts(timeout, idle)
                if time.monotonic() >= next_guard:  # a graph query per topic: not at every report
                    next_guard = time.monotonic() + (GUARD_EVERY_S if recorder.first_at else GUARD_EVERY_S / 20)
                    replaced = guard.replaced()
                    if replaced:
                        raise RecorderError(f'recorder: {replaced}')
            recorder.report_progress()  # the launcher knows at once when every sample is in
            if stop:
                reason = f'stopped by {stop[0]}'
                quiet_since = drain_start = time.monotonic()
                while time.monotonic() - quiet_since < DRAIN_QUIET_S and time.monotonic() - drain_start < DRAIN_MAX_S:
                    if recorder.spin(50_000_000):
                        quiet_since = time.monotonic()
    except RecorderError as err:  # no loop to record, or not this one's: said, not a traceback
        start_error = err
        reason = str(err).removeprefix('recorder: ')  # its 'done' line says it, once
        if recorder is None:  # before it subscribed: no 'done' event, the reason in its log
            LOGGER[0].error(reason)
    except WriteError as err:  # a full disk, the folder removed: what reached the journal stays in it
        write_error = err
        reason = f'stopped by a write error: {err}'
        say('write_error', message=str(err))
    finally:
        namespace = node.get_namespace()
        node.destroy_node()  # its subscriptions go with it: nothing of a later run is taken, nor held up
        rclpy.shutdown()
        if sink is not None and folder:  # the launcher writes the bag from every journal
            if recorder is not None:
                say('done', reason=reason, counts=recorder.counts, last=recorder.last, messages=sink.count,
                    foreign=recorder.foreign, first_at=recorder.first_at, last_at=recorder.last_at, write_s=0.0,
                    cpu_s=time.process_time())
        elif sink is not None and write_error is None:  # whatever ended the run, the bag holds every message
            started = time.monotonic()
            total = sink.count
            counts = write_bag(journal, out, storage, namespace, lambda written: say('writing', written=written,
                                                                                        of=total))
            journal.unlink()
            if recorder is not None:
                say('done', reason=reason, counts=recorder.counts, last=recorder.last, messages=sum(counts.values()),
                    first_at=recorder.first_at, last_at=recorder.last_at, write_s=time.monotonic() - started,
                    cpu_s=time.process_time())
    if write_error is not None:
        LOGGER[0].error(f'{write_error}; what it received before is in {journal}')
        return EXIT_WRITE_ERROR
    if start_error is not None:
        return EXIT_FAILED
    return EXIT_OF_SIGNAL.get(stop[0], EXIT_FAILED) if stop else EXIT_FINISHED


if __name__ == '__main__':
    main()
