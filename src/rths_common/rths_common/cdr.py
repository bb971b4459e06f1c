"""CDR (XCDR1, as rmw_fastrtps writes it) of the few message types the bench uses.

Every type here is a std_msgs/Header followed by float64 fields (PoseStamped,
WrenchStamped, Vector3Stamped), or rosgraph_msgs/Clock. Encoding them with
`struct`, and whole runs at once with numpy, is far cheaper than rclpy's Python
message conversion; the tests check the bytes against rclpy's and rosbags'
serialisers. Decoding accepts any frame_id and either byte order, so bags
written by other tools read too.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import numpy.typing as npt

from rths_common.errors import CdrError

NS_PER_S = 1_000_000_000
_LITTLE = b'\x00\x01\x00\x00'
LITTLE_ENDIAN = _LITTLE
"""The encapsulation of plain little-endian CDR, as rmw_fastrtps writes it."""
_BIG = b'\x00\x00\x00\x00'
_HEADER = 4  # encapsulation; CDR alignment counts from the byte after it

DOUBLES = {
    'geometry_msgs/msg/PoseStamped': 7,
    'geometry_msgs/msg/WrenchStamped': 6,
    'geometry_msgs/msg/Vector3Stamped': 3,
}
CLOCK = 'rosgraph_msgs/msg/Clock'
Fields = Callable[[Any], Sequence[float]]
"""The doubles of a value in message order (a codec's: `rths_common.planar.pose_to_fields`)."""
Encoder = Callable[[int, Any], bytes]
"""(stamp in ns, value) to the bytes of one message, or of one journal record."""


def split_stamp(stamp_ns: int) -> tuple[int, int]:
    """builtin_interfaces/Time (sec, nanosec) of integer nanoseconds."""
    return stamp_ns // NS_PER_S, stamp_ns % NS_PER_S


@dataclass(frozen=True)
class StampedLayout:
    """Header(stamp, frame_id) + ``n_doubles`` float64, for one fixed frame_id."""

    frame_id: str
    n_doubles: int

    @cached_property
    def _fid(self) -> bytes:
        return self.frame_id.encode() + b'\x00'

    @cached_property
    def values_offset(self) -> int:
        """Byte offset of the first double in the serialised message."""
        end = 12 + len(self._fid)  # sec, nanosec, string length, characters
        return _HEADER + end + (-end) % 8

    @cached_property
    def size(self) -> int:
        """Bytes per message."""
        return self.values_offset + 8 * self.n_doubles

    @cached_property
    def _struct(self) -> struct.Struct:
        pad = self.values_offset - _HEADER - 12 - len(self._fid)
        return struct.Struct(f'<4siII{len(self._fid)}s{pad}x{self.n_doubles}d')

    @cached_property
    def dtype(self) -> np.dtype[np.void]:
        """Numpy record of one message, for whole runs at once."""
        return np.dtype({
            'names': ['encapsulation', 'sec', 'nanosec', 'length', 'frame_id', 'values'],
            'formats': ['V4', '<i4', '<u4', '<u4', f'S{len(self._fid)}', ('<f8', (self.n_doubles,))],
            'offsets': [0, _HEADER, _HEADER + 4, _HEADER + 8, _HEADER + 12, self.values_offset],
            'itemsize': self.size,
        })

    def encode(self, stamp_ns: int, values: Sequence[float]) -> bytes:
        """One serialised message."""
        sec, nanosec = split_stamp(stamp_ns)
        return self._struct.pack(_LITTLE, sec, nanosec, len(self._fid), self._fid, *values)

    def encoder(self, fields: Fields | None = None) -> Encoder:
        """``encode(stamp_ns, fields(value))`` with its struct and frame bound once: the same bytes, fewer calls.

        A node's loop encodes every output once per exchange through this (``fields``: the codec's
        doubles of a value, e.g. `rths_common.planar.pose_to_fields`; None: the value is its doubles).
        """
        pack, fid, length = self._struct.pack, self._fid, len(self._fid)
        if fields is None:
            return lambda stamp_ns, value: pack(_LITTLE, stamp_ns // NS_PER_S, stamp_ns % NS_PER_S, length, fid,
                                                *value)
        convert = fields
        return lambda stamp_ns, value: pack(_LITTLE, stamp_ns // NS_PER_S, stamp_ns % NS_PER_S, length, fid,
                                            *convert(value))

    def record_encoder(self, head: struct.Struct, index: int, fields: Fields | None = None) -> Encoder:
        """A journal record of topic ``index``: ``head`` (topic index, stamp, size) and the message, in one pack.

        The bytes are ``head``'s packed before `encoder`'s message (as `rths_common.journal.JournalWriter.add`
        writes them); the message is the record's tail from ``head.size`` on.
        """
        pack = struct.Struct(head.format + self._struct.format[1:]).pack
        fid, length, size = self._fid, len(self._fid), self.size
        if fields is None:
            return lambda stamp_ns, value: pack(index, stamp_ns, size, _LITTLE, stamp_ns // NS_PER_S,
                                                stamp_ns % NS_PER_S, length, fid, *value)
        convert = fields
        return lambda stamp_ns, value: pack(index, stamp_ns, size, _LITTLE, stamp_ns // NS_PER_S,
                                            stamp_ns % NS_PER_S, length, fid, *convert(value))

    @cached_property
    def reading(self) -> tuple[struct.Struct, bytes]:
        """How to read a message of exactly this layout in one unpack, and the frame's bytes that tell it.

        The struct's fields: encapsulation, sec, nanosec, the frame_id's length and bytes (compare with
        the signature returned beside it), then the doubles. A node's inputs come from peers of its own
        frame_id: its loop reads them so, and anything else with `StampedReader`, which reads every layout.
        """
        signature = struct.pack('<I', len(self._fid)) + self._fid
        gap = self.values_offset - _HEADER - 8 - len(signature)
        return struct.Struct(f'<4siI{len(signature)}s{gap}x{self.n_doubles}d'), signature

    def encode_many(self, stamps_ns: npt.NDArray[np.int64], values: npt.NDArray[np.float64]) -> bytes:
        """Messages for every row, concatenated; message i is bytes [i·size, (i+1)·size)."""
        records = np.zeros(len(stamps_ns), dtype=self.dtype)
        records['encapsulation'] = np.frombuffer(_LITTLE, dtype='V4')[0]
        records['sec'] = stamps_ns // NS_PER_S
        records['nanosec'] = stamps_ns % NS_PER_S
        records['length'] = len(self._fid)
        records['frame_id'] = self._fid
        records['values'] = values
        return records.tobytes()


def decode_stamped(data: bytes | memoryview, n_doubles: int) -> tuple[int, str, tuple[float, ...]]:
    """(stamp in ns, frame_id, doubles) of a Header + n float64 message, any frame_id, either byte order."""
    if len(data) < _HEADER + 12:
        raise CdrError(f'{len(data)} bytes is too short for a stamped message')
    order = _byte_order(data)
    sec, nanosec, length = struct.unpack_from(order + 'iII', data, _HEADER)
    end = 12 + length
    start = _HEADER + end + (-end) % 8
    if length == 0 or start + 8 * n_doubles > len(data):
        raise CdrError(f'{len(data)} bytes cannot hold a frame_id of {length} bytes and {n_doubles} doubles')
    frame_id = bytes(data[_HEADER + 12:_HEADER + 12 + length - 1]).decode(errors='replace')
    values = struct.unpack_from(f'{order}{n_doubles}d', data, start)
    return sec * NS_PER_S + nanosec, frame_id, values


class StampedReader:
    """Stamps and doubles of one stream of Header + ``n_doubles`` float64 messages (a node's input).

    A stream keeps the layout of its first message (one producer, one frame_id), so after
    the first, a message of that layout is decoded by one precompiled struct: the input
    path runs once per sample and hop, and `decode_stamped` costs several times as much.
    Anything else still goes through `decode_stamped`.
    """

    def __init__(self, n_doubles: int) -> None:
        self.n_doubles = n_doubles
        self._fast: struct.Struct | None = None
        self._signature = b''
        """String length and frame_id bytes of the layout the fast path accepts."""

    def decode(self, data: bytes | memoryview) -> tuple[int, tuple[float, ...]]:
        """(stamp in ns, doubles) of one message."""
        if not isinstance(data, bytes):
            data = bytes(data)
        fast = self._fast
        if (fast is not None and len(data) == fast.size and data.startswith(_LITTLE)
                and data.startswith(self._signature, _HEADER + 8)):
            fields = fast.unpack(data)
            return fields[0] * NS_PER_S + fields[1], fields[2:]
        stamp, frame_id, values = decode_stamped(data, self.n_doubles)
        layout = StampedLayout(frame_id, self.n_doubles)
        if fast is None and data.startswith(_LITTLE) and len(data) == layout.size:
            self._signature = struct.pack('<I', len(layout._fid)) + layout._fid
            gap = layout.values_offset - _HEADER - 8
            self._fast = struct.Struct(f'<{_HEADER}xiI{gap}x{self.n_doubles}d')
        return stamp, values


_STAMP = {_LITTLE: struct.Struct('<iI'), _BIG: struct.Struct('>iI')}


def stamp_of(data: bytes | memoryview) -> int:
    """The header stamp (ns) of a serialised stamped message, or the time of a Clock."""
    unpacker = _STAMP.get(bytes(data[:4]))
    if unpacker is None:
        _byte_order(data)  # raises, naming the encapsulation
    assert unpacker is not None
    sec, nanosec = unpacker.unpack_from(data, _HEADER)
    return int(sec) * NS_PER_S + int(nanosec)


def _byte_order(data: bytes | memoryview) -> str:
    kind = bytes(data[:4])
    if kind == _LITTLE:
        return '<'
    if kind == _BIG:
        return '>'
    raise CdrError(f'unsupported CDR encapsulation {kind.hex()} (expected plain CDR)')


_CLOCK = struct.Struct('<4siI')


def encode_clock(stamp_ns: int) -> bytes:
    """A serialised rosgraph_msgs/Clock."""
    return _CLOCK.pack(_LITTLE, *split_stamp(stamp_ns))


def clock_record_encoder(head: struct.Struct, index: int) -> Encoder:
    """A journal record of a Clock (topic ``index``): ``head`` and the message in one pack, as `record_encoder`."""
    pack, size = struct.Struct(head.format + _CLOCK.format[1:]).pack, _CLOCK.size
    return lambda stamp_ns, _value: pack(index, stamp_ns, size, _LITTLE, stamp_ns // NS_PER_S, stamp_ns % NS_PER_S)


def encode_clocks(stamps_ns: npt.NDArray[np.int64]) -> bytes:
    """Clock messages for every stamp, concatenated, 12 bytes each."""
    records = np.zeros(len(stamps_ns), dtype=np.dtype([('e', 'V4'), ('sec', '<i4'), ('nanosec', '<u4')]))
    records['e'] = np.frombuffer(_LITTLE, dtype='V4')[0]
    records['sec'] = stamps_ns // NS_PER_S
    records['nanosec'] = stamps_ns % NS_PER_S
    return records.tobytes()


def decode_many(raws: Sequence[bytes | memoryview], n_doubles: int) -> tuple[
        npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """Stamps (ns) and an (n, n_doubles) array of many messages; fast when they share one layout."""
    if not raws:
        return np.zeros(0, dtype=np.int64), np.zeros((0, n_doubles))
    size = len(raws[0])
    if size and bool((np.fromiter(map(len, raws), dtype=np.int64, count=len(raws)) == size).all()):
        fast = decode_rows(np.frombuffer(b''.join(raws), dtype=np.uint8).reshape(len(raws), size), n_doubles)
        if fast is not None:
            return fast
    else:
        decode_stamped(raws[0], n_doubles)  # the first message's fault, named first
    return _decode_each(raws, n_doubles)


def decode_rows(rows: npt.NDArray[np.uint8], n_doubles: int) -> tuple[
        npt.NDArray[np.int64], npt.NDArray[np.float64]] | None:
    """`decode_many` of messages of one length, row i of ``rows`` message i, in one frombuffer.

    None where they are not all of the first message's layout (little endian, its frame_id's length):
    `decode_many` then decodes each. Raises as `decode_stamped` if the first message is not stamped.
    """
    first = rows[0].tobytes()
    _, frame_id, _ = decode_stamped(first, n_doubles)
    layout = StampedLayout(frame_id, n_doubles)
    if first[:4] != _LITTLE or rows.shape[1] != layout.size:
        return None
    records = np.ascontiguousarray(rows).reshape(-1).view(layout.dtype)
    if not (records['length'] == len(frame_id) + 1).all():
        return None
    stamps = records['sec'].astype(np.int64) * NS_PER_S + records['nanosec']
    return stamps, records['values'].astype(np.float64)


def _decode_each(raws: Sequence[bytes | memoryview], n_doubles: int) -> tuple[
        npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    decoded = [decode_stamped(r, n_doubles) for r in raws]
    return (np.array([d[0] for d in decoded], dtype=np.int64),
            np.array([d[2] for d in decoded], dtype=np.float64).reshape(-1, n_doubles))


def clock_stamps(rows: npt.NDArray[np.uint8]) -> npt.NDArray[np.int64] | None:
    """`stamp_of` of every row of messages of one length (Clocks), at once; None unless all are little endian."""
    if rows.shape[1] < _HEADER + 8:
        return None
    rows = np.ascontiguousarray(rows)
    if not (rows[:, :_HEADER] == np.frombuffer(_LITTLE, dtype=np.uint8)).all():
        return None
    sec = rows[:, _HEADER:_HEADER + 4].copy().view('<i4').ravel()
    nanosec = rows[:, _HEADER + 4:_HEADER + 8].copy().view('<u4').ravel()
    stamps: npt.NDArray[np.int64] = sec.astype(np.int64) * NS_PER_S + nanosec
    return stamps
