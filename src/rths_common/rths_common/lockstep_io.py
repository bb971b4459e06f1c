"""The lock-step node's traffic: matching its peers, publishing its outputs, taking its inputs stamp by stamp.

Loop topics (another block reads them) go out at once; record-only ones are gathered and go
out in bursts while the node would wait anyway. Under the launcher every output also goes into
the node's own journal, exactly the bytes it publishes: the bag is merged from the journals, and
a recorder runs only for a node replaced by a lab's own (which journals nothing). An input is
used only if its stamp is exactly the one expected, so nothing is computed from stale, missing,
duplicated or reordered data; a wait longer than the timeout stops the node with a report naming
the input, its producer and t_j. The exchange loop that drives this is `rths_common.lockstep`.
"""

from __future__ import annotations

import math
import os
import time
from collections import deque
from collections.abc import Callable, Sequence
from pathlib import Path

from rths_common import cdr, lockstep_wire
from rths_common.errors import LockstepError
from rths_common.graph import named_publishers, unused_topics
from rths_common.handshake import Handshake
from rths_common.journal import JournalWriter
from rths_common.planar import pose_from_fields, wrench_from_fields
from rths_common.ros import PUBLISH_ERROR, RawInput, RawOutput
from rths_common.session import JOURNAL_DIR_ENV, NodeSession
from rths_common.step import Block, Values, loop_of
from rths_common.topics import POSE, Topic

SETTLE_S = 0.5
"""Pause between the last match and the first sample."""
FLUSH_CHUNK = 8
"""Record-only messages published between two looks at the awaited input."""
WAIT_SLICE_NS = 100_000_000
"""Longest single wait: signals are handled between slices."""
RECORDER_READY_ENV = 'RTHS_RECORDER_READY'
"""Set by a launcher that runs a recorder (for a replaced node's topics): the file it makes once matched."""
RECORDER_READY_FILE = 'recorder.ready'


def startup_exchanges(blocks: Sequence[Block]) -> int:
    """The exchanges of the loop's first round: its inputs may wait on a peer's start-up, not only its step.

    A block builds its model once its start inputs are there (exp_node solves the beam's static
    equilibrium), and the nodes leave their handshake one by one; meanwhile a block that sends
    ahead has already given its peers samples of the next exchange. Each block sends at most one
    exchange ahead, so within as many exchanges as the loop has blocks every node's next input
    follows one that came after every peer had started: from then on an input late by more than
    ros.timeout is a hung or dead peer, not a slow start.
    """
    return len(blocks)


def producers(blocks: Sequence[Block]) -> dict[str, str]:
    """The node that gives each topic of a contract."""
    return {topic.name: block.node for block in blocks for topic in block.gives}


class _Input:
    __slots__ = ('raw', 'next_stamp', 'producer', 'decode', 'sequence')

    def __init__(self, raw: RawInput, producer: str) -> None:
        self.raw, self.producer, self.next_stamp = raw, producer, 0
        self.sequence = -1
        """The producer's publication sequence number of the last sample used (-1: none yet)."""
        self.decode = pose_from_fields if raw.topic.msgtype == POSE else wrench_from_fields


class LockstepIO(NodeSession):
    """A node's side of the contract's traffic: its block's outputs and inputs, the peers it waits for."""

    def __init__(self, name: str, block: str, args: list[str] | None, description: str) -> None:
        super().__init__(name, args, description, block)
        p = self.params
        blocks = loop_of(p)
        self.block = next(b for b in blocks if b.name == block)
        self.master = blocks[0].name == block
        """The first block of the contract (num): in real-time mode it paces the loop."""
        self.producer_of = producers(blocks)
        self.consumers_of = {t.name: [b.node for b in blocks if t in b.inputs] for b in blocks for t in b.gives}
        run = p.run
        self.exchange_ns, self.exchanges, self.n = run.exchange_ns, run.exchanges, run.exchange_every
        self.samples = run.steps + 1
        self.timeout_ns = round(p.ros.timeout * 1e9)
        self.startup_timeout_ns = round(p.ros.startup_timeout * 1e9)
        self.startup_exchanges = startup_exchanges(blocks)
        """The loop's first round, over which the inputs are awaited for ros.startup_timeout (`startup_exchanges`)."""
        frame = p.ros.frame_id
        self.handshake = Handshake(self.node, name, p)  # first: discovered with the node, before its loop topics
        self._outputs = {t.name: RawOutput(self.node, t) for t in self.block.gives}
        self._encode = {t.name: lockstep_wire.encoder(t, frame) for t in self.block.gives}
        # topics no node of the loop reads go out in bursts: one wake-up of the recorder per burst
        self._batched = {t.name for t in self.block.gives if not self.consumers_of[t.name]}
        self._batch_limit = p.ros.record_batch * max(len(self._batched), 1)
        self._pending: deque[tuple[Callable[[bytes], None], bytes]] = deque()
        self._draining = False
        # under the launcher every output goes to the node's own journal (the bag is merged from them), and
        # the record-only ones to DDS (for live viewers) only every ros.live_every exchanges: no recorder needs them
        folder = os.environ.get(JOURNAL_DIR_ENV)
        self._journal = (JournalWriter(Path(folder) / f'{name}.journal', [t.name for t in self.block.gives])
                         if folder else None)
        self._journal_limit = p.ros.record_batch * len(self.block.gives)
        """Records gathered before one write of the journal: ros.record_batch exchanges."""
        self._live_every = p.ros.live_every
        self._inputs = {t.name: _Input(RawInput(self.node, t), self.producer_of[t.name]) for t in self.block.inputs}
        self.foreign: dict[str, dict[str, object]] = {}
        """Per loop input, the samples of a second publisher that were not used (docs/ARCHITECTURE.md)."""
        self._waited_ns = 0
        """In the exchange under way, the time spent waiting for inputs (ns)."""

    def apply_live(self, keys: set[str]) -> None:
        """ros.live_every set while running: from the next record-only sample on."""
        super().apply_live(keys)
        self._live_every = self.params.ros.live_every

    # -- outputs -------------------------------------------------------------------------------

    def wait_for_readers(self) -> None:
        """Block until every publisher has matched its consumers, then (unless told not to) the recorder.

        Both directions of every match are awaited: a reader that has not yet discovered a
        writer drops its samples. Then the node tells the launcher it is connected, which lets
        the recorder subscribe only then, so that every writer serves its loop readers before
        the recorder (Fast DDS delivers in matching order). Under the launcher the node journals
        its outputs itself; it waits only for a recorder the launcher runs (`RECORDER_READY_ENV`).
        """
        deadline = time.monotonic_ns() + self.startup_timeout_ns
        self.log.info('waiting for its peers')
        self._wait_for_readers_of_outputs(0, deadline, '')
        for entry in self._inputs.values():  # and the other way round: each input knows its producer
            def has_writer(e: _Input = entry) -> bool:
                return e.raw.writers() >= 1

            def no_writer(e: _Input = entry) -> str:
                return f'no publisher of {self._resolved(e.raw.topic)} (the loop waits for it from {e.producer})'

            self._wait_until(has_writer, deadline, no_writer, self._resolved(entry.raw.topic))
        self._refuse_a_second_publisher()
        self.mark_ready()
        by_hand = self._journal is None
        if self.params.ros.wait_for_recorder:
            if by_hand:
                self._wait_for_readers_of_outputs(1, deadline, ' and the recorder')
            else:
                self._wait_for_launched_recorder(deadline)
        # Matched is not yet settled: a sample published the moment a match is reported was lost
        # at times here (twice in some fifty runs, never repaired), so let discovery finish.
        time.sleep(SETTLE_S)
        differ = self.handshake.disagreements(max(deadline, time.monotonic_ns() + 2_000_000_000), self.check_signal)
        if differ:
            raise LockstepError('refused', f'{self.name}: its peers do not run what it runs, refused before the '
                                f'first sample: {"; ".join(differ)}', disagreements=differ)
        self._refuse_a_second_publisher()  # once more: a stray discovered only after the producer (a loaded machine)
        if by_hand and self.params.ros.wait_for_recorder and self._recorder_left():
            # the reader taken for the recorder left (a recorder of another run, which refused it): this run's
            self._wait_for_readers_of_outputs(1, max(deadline, time.monotonic_ns() + self.startup_timeout_ns),
                                              ' and the recorder')
            time.sleep(SETTLE_S)
        self.loop_started = time.monotonic()
        self.report['loop_started_at'] = time.time()  # seconds since the epoch: the loop's window in the summary
        self.log.info(f'started: {self.exchanges} exchanges of {self.exchange_ns * 1e-6:g} ms')

    def _refuse_a_second_publisher(self) -> None:
        """Each loop topic has its one producer: a second publisher is another run's or a stray node's."""
        for entry in self._inputs.values():
            if len(entry.raw.publishers(self.node)) > 1:
                publishers = named_publishers(self.node, entry.raw)
                topic = self._resolved(entry.raw.topic)
                self.foreign[topic] = {'samples': 0, 'publishers': publishers, 'refused_at_start': True}
                self.report['foreign_publishers'] = self.foreign  # the summary records it as one seen in a run
                raise LockstepError('refused', f'{self.name}: {len(publishers)} publishers of {topic} '
                                    f'({", ".join(publishers)}) where only {entry.producer} should be: another '
                                    'run or a stray node on this domain', topic=topic, publishers=publishers)

    def _recorder_left(self) -> bool:
        """Some output has no reader besides its consumers any more (started by hand: the recorder takes them all)."""
        return any(output.readers() < len(self.consumers_of[name]) + 1 for name, output in self._outputs.items())

    def _wait_for_launched_recorder(self, deadline: int) -> None:
        """Under the launcher, until its recorder (if it runs one) has matched the replaced node's topics."""
        ready = os.environ.get(RECORDER_READY_ENV)
        if ready:
            self._wait_until(Path(ready).exists, deadline, lambda: 'no recorder (recorder_node, for the replaced '
                             'node\'s topics) — see logs/recorder.log, or set ros.wait_for_recorder:=false',
                             RECORDER_READY_FILE)

    def _wait_for_readers_of_outputs(self, extra_readers: int, deadline: int, extra: str) -> None:
        """Each output's readers: its consumers and ``extra_readers`` more (the recorder)."""
        for name, output in self._outputs.items():
            consumers = self.consumers_of[name]
            wanted = len(consumers) + extra_readers
            who = ', '.join(consumers) or 'no node'

            def missing(o: RawOutput = output, w: int = wanted, n: str = name, c: str = who) -> str:
                if extra_readers and o.readers() == w - extra_readers:  # its loop readers are there: the recorder not
                    return (f'no recorder (a reader of {self.node.resolve_topic_name(n)} besides {c}) — '
                            'start recorder_node, or set ros.wait_for_recorder:=false')
                return f'{o.readers()} of {w} readers of {self.node.resolve_topic_name(n)} ({c}{extra})'

            def matched(o: RawOutput = output, w: int = wanted) -> bool:
                return o.readers() >= w

            self._wait_until(matched, deadline, missing, name)

    def _wait_until(self, ready: Callable[[], bool], deadline: int, missing: Callable[[], str], topic: str) -> None:
        """Poll ``ready`` until it holds; past ``deadline`` (monotonic ns) say what is ``missing``."""
        while not ready():
            self.check_signal()
            if time.monotonic_ns() > deadline:
                strays = unused_topics(self.node, self.producer_of)
                beside = ''.join(f'; a publisher of {stray} ({", ".join(nodes) or "unnamed"}), which the loop does not '
                                 f'use' for stray, nodes in strays.items())
                what, dash, hint = missing().partition(' — ')
                raise LockstepError('timeout', f'{self.name}: {what} appeared within '
                                    f'{self.params.ros.startup_timeout} s{beside}{dash}{hint}',
                                    topic=topic, unused_topics=list(strays), waiting_for='recorder' if hint else 'loop')
            time.sleep(0.005)

    def publish(self, topic: str, j: int, values: Values) -> None:
        """The output of exchange j: at once on a loop topic, gathered on a record-only one."""
        stamp = j * self.exchange_ns
        data = self._encode[topic](stamp, values)
        journal = self._journal
        if topic not in self._batched:
            try:
                self._outputs[topic].publish(data)
            except PUBLISH_ERROR as err:
                raise lockstep_wire.blocked(self, topic, stamp, err) from err
            if journal is not None:
                journal.add(topic, stamp, data)
            return
        if journal is not None:
            journal.add(topic, stamp, data)
            if j % self._live_every:
                return
        self._pending.append((self._outputs[topic].publish, data))

    def flush(self) -> None:
        """Publish what the record-only topics have gathered, in order, and write the journal."""
        pending = self._pending
        while pending:
            publish, data = pending.popleft()
            try:
                publish(data)
            except PUBLISH_ERROR as err:
                raise lockstep_wire.blocked(self, self._topic_of(publish), cdr.stamp_of(data), err) from err
        if self._journal is not None:
            self._journal.flush()

    def _topic_of(self, publish: Callable[[bytes], None]) -> str:
        return next(name for name, output in self._outputs.items() if output.publish == publish)

    def _flush_while_idle(self, entry: _Input) -> tuple[float, ...] | None:
        """Publish gathered record-only samples in bursts, while the awaited input has not arrived.

        A burst keeps the recorder's receiving thread awake across its messages (one wake-up
        instead of one per message); doing it only while the node would wait anyway keeps the
        bursts off the loop's critical path. Returns the input's sample if it arrived meanwhile.
        """
        journal = self._journal
        if journal is not None and journal.pending >= self._journal_limit:
            journal.flush()  # one write per batch, while the node would wait anyway
        if not self._draining and len(self._pending) < self._batch_limit:
            return None
        self._draining = True
        pending = self._pending
        while pending:
            for _ in range(min(FLUSH_CHUNK, len(pending))):
                publish, data = pending.popleft()
                try:
                    publish(data)
                except PUBLISH_ERROR as err:
                    raise lockstep_wire.blocked(self, self._topic_of(publish), cdr.stamp_of(data), err) from err
            values = self._take(entry)
            if values is not None:
                return values
        self._draining = False
        return None

    # -- inputs --------------------------------------------------------------------------------

    def receive(self, topic: str, j: int) -> tuple[float, float, float]:
        """The decoded value of exchange j of an input, once it is there and stamped exactly t_j.

        Only this input's subscription is waited on, so samples of other inputs that arrive
        meanwhile do not wake the node; they wait in their readers until asked for.
        """
        entry = self._inputs[topic]
        return self._received(entry, j, self._take(entry))

    def _received(self, entry: _Input, j: int, values: tuple[float, ...] | None) -> tuple[float, float, float]:
        """`receive` once the first take gave ``values`` (None: nothing in order yet, so wait)."""
        if values is None:
            waiting = time.monotonic_ns()
            values = self._flush_while_idle(entry)
            if values is None:
                values = self._wait_for(entry, j)
            self._waited_ns += time.monotonic_ns() - waiting
        if not math.isfinite(sum(values)):
            raise LockstepError('refused', f'{self.name}: {self._resolved(entry.raw.topic)} at t_k = '
                                f'{j * self.exchange_ns * 1e-9:.4f} s from {entry.producer} carries a '
                                f'non-finite value {values}', topic=self._resolved(entry.raw.topic), sample=j * self.n)
        return entry.decode(values)

    def sender(self, topic: Topic) -> lockstep_wire.Sender:
        """`publish` of one output, bound once for the loop; a node that overrides `publish` (a fault test) keeps it."""
        if type(self).publish is not LockstepIO.publish:
            return lambda j, values: self.publish(topic.name, j, values)
        return lockstep_wire.sender(self, topic)

    def _wait_for(self, entry: _Input, j: int) -> tuple[float, ...]:
        """Wait for the input's sample of exchange j; past the timeout a `LockstepError` naming it."""
        timeout = self.startup_timeout_ns if j < self.startup_exchanges else self.timeout_ns
        deadline = time.monotonic_ns() + timeout
        while True:
            self.check_signal()
            now = time.monotonic_ns()
            if now > deadline:
                t_j = j * self.exchange_ns * 1e-9
                raise LockstepError(
                    'timeout', f'{self.name}: no {self._resolved(entry.raw.topic)} from {entry.producer} for '
                    f't_k = {t_j:.4f} s within {timeout * 1e-9:g} s', topic=self._resolved(entry.raw.topic),
                    producer=entry.producer, t_k=t_j, sample=j * self.n)
            entry.raw.wait(min(deadline - now, WAIT_SLICE_NS))
            values = self._take(entry)
            if values is not None:
                return values

    def _resolved(self, topic: Topic) -> str:
        return topic.resolve(self.node.get_namespace())

    def _take(self, entry: _Input) -> tuple[float, ...] | None:
        """The doubles of the input's next sample if it has arrived (its stamp checked), else None."""
        taken = entry.raw.take()
        return None if taken is None else self._accept(entry, taken)

    def _accept(self, entry: _Input, taken: tuple[int, tuple[float, ...], int]) -> tuple[float, ...] | None:
        """The doubles of a taken sample if it is the input's next (its stamp checked); None for a foreign one."""
        stamp, values, sequence = taken
        if entry.sequence >= 0 and sequence != entry.sequence + 1:
            self._foreign(entry, stamp, sequence)
            return None
        if stamp != entry.next_stamp:
            expected = entry.next_stamp
            kind = ('a duplicate of the last sample' if stamp == expected - self.exchange_ns else
                    'an out-of-order (older) sample' if stamp < expected else 'a gap (samples missing)')
            raise LockstepError(
                'refused', f'{self.name}: refused {kind} on {self._resolved(entry.raw.topic)} from '
                f'{entry.producer}: stamp {stamp * 1e-9:.4f} s where t_k = {expected * 1e-9:.4f} s was due',
                topic=self._resolved(entry.raw.topic), stamp_ns=stamp, expected_ns=expected)
        entry.next_stamp = stamp + self.exchange_ns
        entry.sequence = sequence
        return values

    def _foreign(self, entry: _Input, stamp: int, sequence: int) -> None:
        """A sample of a second publisher on a loop topic: never used, reported once per topic, counted."""
        topic = self._resolved(entry.raw.topic)
        seen = self.foreign.get(topic)
        if seen is None:
            publishers = entry.raw.publishers(self.node)
            self.log.warning(f'a second publisher on {topic} (publishers now: {", ".join(publishers)}): its '
                             f'samples are not used (the first with stamp {stamp * 1e-9:.4f} s, publication '
                             f'sequence {sequence} where {entry.producer}\'s was at {entry.sequence})')
            seen = self.foreign[topic] = {'samples': 0, 'first_stamp_s': stamp * 1e-9, 'publishers': publishers}
        seen['samples'] = int(seen['samples']) + 1  # type: ignore[call-overload]  # a count, set above
        self.report['foreign_publishers'] = self.foreign

    # -- the end -------------------------------------------------------------------------------

    def finish(self, timeout: float | None = None) -> None:
        """Publish what is gathered and wait until every reader has every message (at most ``timeout`` s)."""
        self.flush()
        self.report['last_sample_at'] = time.time()  # every sample out and journaled: the loop's window ends
        limit = self.params.ros.timeout if timeout is None else timeout
        deadline = time.monotonic() + limit
        for topic, output in self._outputs.items():
            if not output.wait_for_all_acked(max(deadline - time.monotonic(), 0.0)):
                self.log.warning(f'not every reader acknowledged {topic} within {limit} s')
        if self._journal is not None:
            self._journal.close()
