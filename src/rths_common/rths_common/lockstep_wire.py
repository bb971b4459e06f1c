"""A lock-step node's per-sample path: each output's sender and each input's receiver, bound once at the loop's start.

A node publishes each output and takes each input once per exchange. Bound as one closure each
(the encoder with its struct, the publisher, the journal, the stamp discipline), a sample
costs a few calls instead of a dozen lookups and calls: on a machine where the four nodes share
two CPUs, that CPU is the loop's step (docs/PERFORMANCE.md, "The distributed
loop"). The bytes are those of `rths_common.cdr.StampedLayout.encode` and
`rths_common.journal.JournalWriter.add`, and every check of an input is
`rths_common.lockstep_io.LockstepIO.receive`'s: a sample that is not the next one in order
goes the general way.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from rths_common import cdr
from rths_common.errors import LockstepError
from rths_common.journal import RECORD
from rths_common.planar import pose_to_fields, wrench_to_fields
from rths_common.ros import PUBLISH_ERROR, qualified_name
from rths_common.step import Values, as_wrench
from rths_common.topics import CLOCK, POSE, WRENCH, Topic

if TYPE_CHECKING:
    from rths_common.lockstep_io import LockstepIO

Sender = Callable[[int, Values], None]
"""``send(j, value)``: an output's value of exchange j, published (or journaled) as `LockstepIO.publish` does."""
Receiver = Callable[[int], tuple[float, float, float]]
"""``receive(j)``: an input's decoded value of exchange j, as `LockstepIO.receive` gives it."""


def wrench_fields(value: Values) -> tuple[float, float, float, float, float, float]:
    """The six doubles of a wrench topic's value (a planar force has no moment: `as_wrench`)."""
    return wrench_to_fields(as_wrench(value))


def fields_of(topic: Topic) -> cdr.Fields | None:
    """The codec's doubles of a topic's value (None: the value is its doubles, as a vector's)."""
    return pose_to_fields if topic.msgtype == POSE else wrench_fields if topic.msgtype == WRENCH else None


def encoder(topic: Topic, frame: str) -> cdr.Encoder:
    """(stamp, value) to the message's bytes: a Clock carries only the stamp."""
    if topic.msgtype == CLOCK:
        return lambda stamp, _values: cdr.encode_clock(stamp)
    return cdr.StampedLayout(frame, cdr.DOUBLES[topic.msgtype]).encoder(fields_of(topic))


def record_encoder(topic: Topic, frame: str, index: int) -> cdr.Encoder:
    """(stamp, value) to a journal record of the message (topic ``index`` of the journal), in one pack."""
    if topic.msgtype == CLOCK:
        return cdr.clock_record_encoder(RECORD, index)
    return cdr.StampedLayout(frame, cdr.DOUBLES[topic.msgtype]).record_encoder(RECORD, index, fields_of(topic))


def sender(io: LockstepIO, topic: Topic) -> Sender:
    """The output's `LockstepIO.publish` as one closure: at once on a loop topic, gathered on a record-only one.

    Under the launcher (a journal) a loop topic's record is packed once: its message is what goes out.
    """
    name, exchange_ns = topic.name, io.exchange_ns
    publish = io._outputs[name].publish
    journal = io._journal
    if name not in io._batched and journal is not None:
        record = record_encoder(topic, io.params.ros.frame_id, journal.index[name])
        append, head = journal.append, RECORD.size

        def send_now_journaled(j: int, value: Values) -> None:
            data = record(j * exchange_ns, value)
            try:
                publish(data[head:])
            except PUBLISH_ERROR as err:
                raise blocked(io, name, j * exchange_ns, err) from err
            append(data)

        return send_now_journaled
    if name not in io._batched:
        encode = io._encode[name]

        def send_now(j: int, value: Values) -> None:
            stamp = j * exchange_ns
            data = encode(stamp, value)
            try:
                publish(data)
            except PUBLISH_ERROR as err:
                raise blocked(io, name, stamp, err) from err

        return send_now
    pending = io._pending.append
    if journal is None:
        encode = io._encode[name]
        return lambda j, value: pending((publish, encode(j * exchange_ns, value)))
    record = record_encoder(topic, io.params.ros.frame_id, journal.index[name])
    append, head = journal.append, RECORD.size

    def send_journaled(j: int, value: Values) -> None:
        data = record(j * exchange_ns, value)
        append(data)
        if not j % io._live_every:  # live for viewers every ros.live_every-th exchange (set while running too)
            pending((publish, data[head:]))

    return send_journaled


def blocked(io: LockstepIO, topic: str, stamp: int, err: Exception) -> LockstepError:
    """A publish that failed: a stop naming the topic, the readers not of the loop, and t_k.

    A reader that does not take its samples fills a keep-all writer's history; such a reader is,
    as a rule, one that is not of the loop.
    """
    name = io.node.resolve_topic_name(topic)
    ours = {*io.consumers_of.get(topic, ()), 'recorder_node'}
    readers = [qualified_name(i) for i in io.node.get_subscriptions_info_by_topic(name)]
    others = [r for r in readers if r.rsplit('/', 1)[-1] not in ours]
    who = (f'a reader that is not of the loop: {", ".join(others)} (e.g. a viewer with keep-all reliable QoS '
           'that does not keep up; a viewer subscribes best-effort or keep-last)' if others else
           f'its readers: {", ".join(readers) or "none left"}')
    t_k = stamp * 1e-9
    return LockstepError('blocked', f'{io.name}: cannot publish {name} at t_k = {t_k:.4f} s: the writer\'s '
                         f'history is full because a reader does not take its samples; {who} ({err})',
                         topic=name, readers=others or readers, t_k=t_k)


def receiver(io: LockstepIO, topic: Topic) -> Receiver:
    """The input's `LockstepIO.receive` as one closure: the next sample in order taken and decoded at once.

    Anything else (no sample yet, another stamp or publisher, a non-finite value) goes through
    `LockstepIO.receive`'s own steps, which wait, refuse or stop exactly as there.
    """
    entry = io._inputs[topic.name]
    raw = entry.raw
    take, msg_class, taken_as = raw.take_serialized, raw.msg_class, raw.decode
    reading, signature = cdr.StampedLayout(io.params.ros.frame_id, cdr.DOUBLES[topic.msgtype]).reading
    unpack, size, little, ns_per_s = reading.unpack, reading.size, cdr.LITTLE_ENDIAN, cdr.NS_PER_S
    decode, exchange_ns, isfinite = entry.decode, io.exchange_ns, math.isfinite
    accept, received = io._accept, io._received

    def receive(j: int) -> tuple[float, float, float]:
        taken = take(msg_class, True)
        if taken is None:
            return received(entry, j, None)
        data, info = taken
        sequence = info['publication_sequence_number']
        if len(data) == size:  # the peers' layout: one unpack, then the stamp and the sequence checked
            fields = unpack(data)
            if (fields[0] == little and fields[3] == signature and fields[1] * ns_per_s + fields[2] == entry.next_stamp
                    and (sequence == entry.sequence + 1 or entry.sequence < 0)):
                values = fields[4:]
                entry.next_stamp += exchange_ns
                entry.sequence = sequence
                if isfinite(sum(values)):
                    return decode(values)
                return received(entry, j, values)  # refuses it, naming the value
        return received(entry, j, accept(entry, taken_as(data, info)))

    return receive
