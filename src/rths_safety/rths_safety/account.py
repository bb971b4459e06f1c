"""The supervisor's account of its checks as a compiled loop keeps it: peaks, warnings, the first warning per limit.

`Supervisor.check` keeps, per limit, the largest value seen (and where), how many times it warned
and its first warning; `account_check` keeps the same of one check in a flat table of floats, five
slots a limit (`ACCOUNT_SLOTS`), so that a numba kernel can keep the account a run's summary says
(`rths_engine.rig_account` hands it back to a `Supervisor`). Where is an exchange index: the caller
knows its sample and time.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from rths_safety.supervisor import limit_level

PEAK, PEAK_AT, WARNINGS, FIRST_WARNING, FIRST_WARNING_AT = 0, 1, 2, 3, 4
"""A limit's slots: its peak and the exchange of it, its warnings, its first warning's value and exchange."""
ACCOUNT_SLOTS = 5
"""Slots per limit."""


class Slots(Protocol):
    """A table of floats written in place (a numpy array in the kernel)."""

    def __getitem__(self, index: int, /) -> float: ...

    def __setitem__(self, index: int, value: float, /) -> None: ...


def account_check(values: Sequence[float], warns: Sequence[float], holds: Sequence[float],
                  hards: Sequence[float], account: Slots, at: int, exchange: int) -> None:
    """One check of ``values`` against their limits into ``account`` (limit i's slots from at + 5·i).

    As `Supervisor.check` keeps it: a peak is a value larger than any before (a NaN never is),
    a warning a value at the `Level` WARN (beyond its warn threshold, short of its hold bound).
    Before the first check a limit's slots are (−inf, −1, 0, nan, −1).
    """
    for i in range(len(values)):
        value, slot = values[i], at + ACCOUNT_SLOTS * i
        if value > account[slot + PEAK]:
            account[slot + PEAK] = value
            account[slot + PEAK_AT] = exchange
        if limit_level(value, warns[i], holds[i], hards[i]) == 1:
            account[slot + WARNINGS] = account[slot + WARNINGS] + 1
            if account[slot + FIRST_WARNING_AT] < 0:
                account[slot + FIRST_WARNING] = value
                account[slot + FIRST_WARNING_AT] = exchange


__all__ = ['ACCOUNT_SLOTS', 'FIRST_WARNING', 'FIRST_WARNING_AT', 'PEAK', 'PEAK_AT', 'WARNINGS', 'account_check']
