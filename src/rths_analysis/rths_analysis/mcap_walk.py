"""The message records of an MCAP chunk, found without Python per record where the chunk repeats a pattern.

A run's bag repeats itself: each exchange the same topics in the same order, each topic's messages of
one length. The walk reads the first records in Python, finds the period of their (channel id, length),
predicts every later record's offset at once with numpy and verifies at each predicted offset that the
opcode is MESSAGE and the length and channel id are the predicted ones. Every record's length being
verified proves the walk (record k+1 starts where record k's length says). Where the prediction breaks,
the Python walk goes on from the first period that differs and tries the pattern again later; a chunk of
no pattern (rosbags' own writer, channels inside a chunk) is walked in Python as a whole, record by record,
giving what it always gave.
"""

from __future__ import annotations

import struct
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
from mcap.opcode import Opcode

from rths_analysis.periods import layout, smallest_period, verified_periods

Offsets = npt.NDArray[np.int64]
Segment = tuple[bytes, Offsets, Offsets]
"""Messages of one topic in one chunk: the chunk's bytes and each message's start and stop in them."""

_MESSAGE = struct.Struct('<HIQQ')  # channel id, sequence, log time, publish time
_HEAD = 9  # opcode and record length
_MESSAGE_HEAD = _MESSAGE.size  # channel id, sequence, log time, publish time: the message data follows
_SEEN = 128
"""Records walked in Python before a pattern is looked for; a period up to half of it is found."""

Definition = Callable[[int, bytes], dict[int, str]]
"""Reads a schema or channel record (opcode, body) and gives the channel ids now wanted, to their topic."""


def walk_chunk(data: bytes, topic_of: dict[int, str], definition: Definition,
               out: dict[str, list[Segment]], fast: bool = True) -> None:
    """Append to ``out`` the message segments of each wanted topic of one decompressed chunk, in file order.

    ``topic_of`` maps the channel ids wanted so far to their topic; ``definition`` is called with every
    schema or channel record met and returns the mapping after it. ``fast`` False walks every record in
    Python (the reference the fast walk is tested against).
    """
    end, i = len(data), 0
    starts: dict[str, list[int]] = {}
    stops: dict[str, list[int]] = {}
    keys: list[tuple[int, int]] = []  # (channel id, length) of the trailing run of message records
    unpack = _MESSAGE.unpack_from

    def flush() -> None:
        for topic, first in starts.items():
            if first:
                out.setdefault(topic, []).append((data, np.array(first, dtype=np.int64),
                                                  np.array(stops[topic], dtype=np.int64)))
        starts.clear()
        stops.clear()

    while i < end:
        if fast and len(keys) >= _SEEN:
            period = _period(keys)
            if period:
                flush()
                i = _predicted(data, i, keys[-period:], topic_of, out)
                keys.clear()
                continue
            keys.clear()
        opcode, length = data[i], int.from_bytes(data[i + 1:i + 9], 'little')
        body = i + _HEAD
        if opcode == Opcode.MESSAGE:
            channel = unpack(data, body)[0]  # raises on a header cut short, as it always did
            keys.append((channel, length))
            topic = topic_of.get(channel)
            if topic is not None:
                starts.setdefault(topic, []).append(body + _MESSAGE_HEAD)
                stops.setdefault(topic, []).append(min(body + length, end))
        else:
            keys.clear()
            if opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
                topic_of = definition(opcode, data[body:body + length])
        i = body + length
    flush()


def _period(keys: list[tuple[int, int]]) -> int:
    """The smallest period of the records seen (0: none), of message records each with a whole header."""
    if any(length < _MESSAGE_HEAD for _, length in keys):
        return 0
    return smallest_period(keys)


def _predicted(data: bytes, base: int, pattern: list[tuple[int, int]], topic_of: dict[int, str],
               out: dict[str, list[Segment]]) -> int:
    """Verify the pattern's records from ``base`` on; append the verified messages; where the walk goes on."""
    sizes = [_HEAD + length for _, length in pattern]
    prefix, stride = layout(sizes)
    fields = [((0, 'u1', int(Opcode.MESSAGE)), (1, '<u8', length), (_HEAD, '<u2', channel))
              for channel, length in pattern]
    runs, end = verified_periods(data, base, sizes, fields)
    for start, periods in runs:
        _append(data, start, prefix, stride, periods, pattern, topic_of, out)
    return end


def _append(data: bytes, start: int, prefix: npt.NDArray[np.int64], stride: int, periods: int,
            pattern: list[tuple[int, int]], topic_of: dict[int, str], out: dict[str, list[Segment]]) -> None:
    """The messages of ``periods`` verified periods, per topic in file order (a topic twice a period too)."""
    slots: dict[str, list[int]] = {}
    for slot, (channel, _) in enumerate(pattern):
        topic = topic_of.get(channel)
        if topic is not None:
            slots.setdefault(topic, []).append(slot)
    ks = np.arange(periods, dtype=np.int64) * stride + start
    for topic, chosen in slots.items():
        first = np.stack([ks + int(prefix[s]) + _HEAD + _MESSAGE_HEAD for s in chosen], axis=1).ravel()
        lengths = np.array([pattern[s][1] - _MESSAGE_HEAD for s in chosen], dtype=np.int64)
        out.setdefault(topic, []).append((data, first, first + np.tile(lengths, periods)))
