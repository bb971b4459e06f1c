"""Records that repeat in a pattern, verified at their predicted offsets with numpy: MCAP chunks' and journals' walk.

A run's files hold the same records exchange after exchange: the same topics in the same order,
each of one size. Once the first records show the pattern, every later record's offset is
predicted, and each predicted record's fields (its opcode, length, channel or topic index) are
checked there, a window of periods at a time, so that the walk is proven wherever it is taken.
Where a field does not hold, the walk stops at the last whole verified period and the caller's
record-by-record walk takes over.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

FIRST_WINDOW = 64
"""Periods verified at first; each window that holds whole is followed by one eight times longer."""

Field = tuple[int, str, int]
"""A field a record must hold: its offset in the record, its numpy dtype, its value."""


def smallest_period(keys: Sequence[tuple[int, int]]) -> int:
    """The smallest period of the records seen, (kind, size) each (0: none)."""
    for period in range(1, len(keys) // 2 + 1):
        if keys[:-period] == keys[period:]:
            return period
    return 0


def layout(sizes: Sequence[int]) -> tuple[npt.NDArray[np.int64], int]:
    """Each record's offset within a period, and the period's length in bytes."""
    return np.cumsum([0, *sizes[:-1]]), sum(sizes)


def verified_periods(data: bytes, base: int, sizes: Sequence[int],
                     fields: Sequence[Sequence[Field]]) -> tuple[list[tuple[int, int]], int]:
    """Whole periods from ``base`` on whose every record holds its ``fields``; where the walk goes on.

    ``sizes`` and ``fields`` are per record of the pattern. The runs are (offset of the run's first
    period, periods in it), in order; the offset returned is the first byte not verified.
    """
    prefix, stride = layout(sizes)
    whole = (len(data) - base) // stride  # periods that fit in the data entirely
    runs: list[tuple[int, int]] = []
    done, window = 0, FIRST_WINDOW
    while done < whole:
        count = min(window, whole - done)
        start = base + done * stride
        held = np.ones(count, dtype=bool)
        for record, offset in zip(fields, prefix.tolist(), strict=True):
            for at, dtype, value in record:
                held &= _strided(data, start + offset + at, dtype, stride, count) == value
        verified = count if held.all() else int(np.argmin(held))
        if verified:
            runs.append((start, verified))
        done += verified
        if verified < count:
            break
        window *= 8
    return runs, base + done * stride


def _strided(data: bytes, offset: int, dtype: str, stride: int, count: int) -> npt.NDArray[np.generic]:
    return np.ndarray(shape=(count,), dtype=dtype, buffer=data, offset=offset, strides=(stride,))


__all__ = ['FIRST_WINDOW', 'Field', 'layout', 'smallest_period', 'verified_periods']
