"""Real-time helpers without ROS: scheduling, locked memory, the collector, absolute deadlines, lateness.

The master releases exchange j no earlier than t_0 + j·T_x on the monotonic clock
(absolute deadlines: a slow exchange never shifts the later ones). Each step that
needs a privilege (a real-time policy, mlockall) reports what it did, or why it fell
back, as data for the run's summary; none of them raises for a refusal
(docs/SAFETY.md, "Real-time mode").
"""

from __future__ import annotations

import ctypes
import errno
import gc
import math
import os
import re
import resource
import time
from array import array
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

from rths_common.errors import LifecycleError
from rths_common.params import NS_PER_S, RealtimeParams

POLICIES = {'fifo': 'SCHED_FIFO', 'rr': 'SCHED_RR', 'batch': 'SCHED_BATCH', 'default': 'unchanged'}
MCL_CURRENT, MCL_FUTURE = 1, 2
"""mlockall's flags on Linux."""
CLOCK_MONOTONIC, TIMER_ABSTIME = 1, 1
"""clock_nanosleep's clock and flag on Linux; time.monotonic_ns reads the same clock."""
CAP_IPC_LOCK = 14
SPIN_NS = 200_000
"""The sleep-then-spin fallback sleeps until this long before a deadline, then spins (ns)."""
DDS_RECEIVER = re.compile(r'dds\.(?:shm|udp|tcp)\.\d+')
"""Fast DDS's names of its receive threads (one per port, e.g. dds.shm.7411): the threads a real-time node lifts too."""
BUSY_SUFFIX, FEEDBACK_SUFFIX = '.busy_ns', '.feedback_ns'
"""Under the launcher, in the status folder: each node's busy time per exchange and the master's feedback
lateness per exchange from exchange 1 on (native int64, ns)."""


def _policy_name(value: int) -> str:
    names = {os.SCHED_OTHER: 'SCHED_OTHER', os.SCHED_FIFO: 'SCHED_FIFO', os.SCHED_RR: 'SCHED_RR',
             os.SCHED_BATCH: 'SCHED_BATCH', os.SCHED_IDLE: 'SCHED_IDLE'}
    value &= ~os.SCHED_RESET_ON_FORK
    return names.get(value, str(value))


@dataclass(frozen=True)
class Scheduling:
    """What `set_scheduling` asked for and what is in effect; ``reason`` says why it fell back (else None)."""

    requested: str
    priority: int
    applied: bool
    in_effect: str
    reason: str | None

    def as_dict(self) -> dict[str, object]:
        """For the summary."""
        return asdict(self)


def _refusal(err: OSError, policy: str, priority: int) -> str:
    """Why a real-time policy was refused, in the words an operator can act on."""
    code = errno.errorcode.get(err.errno or 0, str(err.errno))
    if err.errno == errno.EPERM:
        soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
        return (f'{code}: {policy} at priority {priority} not permitted (RLIMIT_RTPRIO {soft}, no CAP_SYS_NICE; '
                'in a container: run with --cap-add=SYS_NICE or an rtprio ulimit)')
    if err.errno == errno.EINVAL:
        return f'{code}: {policy} does not take priority {priority} here'
    return f'{code}: {err.strerror}'


def set_scheduling(policy: str, priority: int, pid: int = 0,
                   setter: Callable[[int, int, os.sched_param], None] = os.sched_setscheduler) -> Scheduling:
    """The process ``pid`` (0: this one) under ``policy`` ('fifo', 'rr', 'batch', 'default'); never raises.

    A refusal leaves the policy as it was, and the returned ``reason`` says why (EPERM, …).
    ``setter`` is `os.sched_setscheduler`; tests inject a refusing one. A real-time policy is set
    with SCHED_RESET_ON_FORK: a thread the elevated one starts later (DDS's writers, an executor's)
    starts under SCHED_OTHER, so that none of them can spin at the loop's priority.
    """
    if policy not in POLICIES:
        raise ValueError(f'unknown scheduling policy {policy!r}: one of {", ".join(POLICIES)}')
    if policy == 'default':
        return Scheduling(policy, priority, True, _policy_name(os.sched_getscheduler(pid)), None)
    value = {'fifo': os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, 'rr': os.SCHED_RR | os.SCHED_RESET_ON_FORK,
             'batch': os.SCHED_BATCH}[policy]
    try:
        setter(pid, value, os.sched_param(priority if policy in ('fifo', 'rr') else 0))
    except OSError as err:
        return Scheduling(policy, priority, False, _policy_name(os.sched_getscheduler(pid)),
                          _refusal(err, POLICIES[policy], priority))
    return Scheduling(policy, priority, True, _policy_name(os.sched_getscheduler(pid)), None)


def _libc() -> ctypes.CDLL | None:
    """The C library, through the process' own symbols (glibc has clock_nanosleep since 2.17, no librt needed)."""
    try:
        return ctypes.CDLL(None, use_errno=True)
    except OSError:
        return None


_LIBC = _libc()


def _mlockall(flags: int) -> int:
    """mlockall(flags) through libc: 0, or the errno of the refusal."""
    if _LIBC is None:
        return errno.ENOSYS
    ctypes.set_errno(0)
    return 0 if _LIBC.mlockall(ctypes.c_int(flags)) == 0 else ctypes.get_errno()


def _has_capability(bit: int, status: Path = Path('/proc/self/status')) -> bool:
    try:
        for line in status.read_text(encoding='ascii').splitlines():
            if line.startswith('CapEff:'):
                return bool(int(line.split()[1], 16) >> bit & 1)
    except OSError:
        pass
    return False


@dataclass(frozen=True)
class MemoryLock:
    """Whether mlockall(MCL_CURRENT | MCL_FUTURE) holds, and why not where it does not."""

    locked: bool
    reason: str | None

    def as_dict(self) -> dict[str, object]:
        """For the summary."""
        return asdict(self)


def lock_memory(call: Callable[[int], int] = _mlockall, memlock_limit: int | None = None,
                can_lock_unbounded: bool | None = None) -> MemoryLock:
    """Lock every page of the process now and later, so that the loop takes no page fault; never raises.

    Not attempted under a finite RLIMIT_MEMLOCK without CAP_IPC_LOCK: with MCL_FUTURE, an
    allocation beyond the limit would then fail inside the loop. ``call`` returns 0 or an errno
    (tests inject one); the limit and the capability are read from the process unless given.
    """
    limit = resource.getrlimit(resource.RLIMIT_MEMLOCK)[0] if memlock_limit is None else memlock_limit
    unbounded = _has_capability(CAP_IPC_LOCK) if can_lock_unbounded is None else can_lock_unbounded
    if limit != resource.RLIM_INFINITY and not unbounded:
        return MemoryLock(False, f'not attempted: RLIMIT_MEMLOCK is {limit} bytes and no CAP_IPC_LOCK '
                                 '(MCL_FUTURE would make allocations beyond it fail)')
    code = call(MCL_CURRENT | MCL_FUTURE)
    if code == 0:
        return MemoryLock(True, None)
    name = errno.errorcode.get(code, str(code))
    return MemoryLock(False, f'{name}: {os.strerror(code)}')


def unlock_memory() -> None:
    """munlockall: undo `lock_memory`."""
    if _LIBC is not None:
        _LIBC.munlockall()


@contextmanager
def collector_paused(freeze: bool = True) -> Iterator[None]:
    """No collection pause inside the loop: everything alive now frozen out of the collector, the collector off.

    Restored on leaving: what was frozen is unfrozen and the collector is on again if it was.
    The loop must not build reference cycles meanwhile (they are freed only afterwards).
    """
    if not freeze:
        yield
        return
    enabled = gc.isenabled()
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        gc.unfreeze()
        if enabled:
            gc.enable()


@dataclass(frozen=True)
class Setup:
    """What `prepare` did, for the summary: the scheduling, the memory lock, whether the collector is paused."""

    scheduling: Scheduling
    memory: MemoryLock | None
    freeze_gc: bool

    def as_dict(self) -> dict[str, object]:
        """For the summary."""
        return {'scheduling': self.scheduling.as_dict(),
                'memory': self.memory.as_dict() if self.memory else {'locked': False, 'reason': 'not asked'},
                'freeze_gc': self.freeze_gc}


def prepare(p: RealtimeParams) -> Setup:
    """The calling process set up as ``p`` asks (policy, memory); `collector_paused` then goes around the loop."""
    return Setup(set_scheduling(p.policy, p.priority), lock_memory() if p.lock_memory else None, p.freeze_gc)


class _Timespec(ctypes.Structure):
    _fields_ = (('tv_sec', ctypes.c_long), ('tv_nsec', ctypes.c_long))


def _clock_nanosleep() -> Callable[[int], None] | None:
    """clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME) through ctypes (the GIL released), if libc has it."""
    if _LIBC is None or not hasattr(_LIBC, 'clock_nanosleep'):
        return None
    call = _LIBC.clock_nanosleep
    call.argtypes = (ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec), ctypes.POINTER(_Timespec))
    call.restype = ctypes.c_int

    def sleep_until(deadline_ns: int) -> None:
        spec = _Timespec(deadline_ns // NS_PER_S, deadline_ns % NS_PER_S)
        while call(CLOCK_MONOTONIC, TIMER_ABSTIME, ctypes.byref(spec), None) == errno.EINTR:
            pass  # a signal woke it early: the deadline is absolute, so simply sleep again

    return sleep_until


def spin_sleep_until(deadline_ns: int, now: Callable[[], int] = time.monotonic_ns, spin_ns: int = SPIN_NS) -> None:
    """The fallback: a relative sleep to ``spin_ns`` before the deadline, then spin on the clock."""
    remaining = deadline_ns - now()
    if remaining > spin_ns:
        time.sleep((remaining - spin_ns) / NS_PER_S)
    while now() < deadline_ns:
        pass


class DeadlineClock:
    """Absolute deadlines t_0 + j·period on the monotonic clock; `wait` sleeps to one and says how late it woke.

    ``now`` and ``sleep_until`` are the clock (ns) and the absolute sleep; by default
    time.monotonic_ns and clock_nanosleep(TIMER_ABSTIME), or sleep-then-spin where libc lacks it.
    Tests inject both. A deadline already passed is not slept for; no deadline ever moves.
    """

    def __init__(self, period_ns: int, now: Callable[[], int] = time.monotonic_ns,
                 sleep_until: Callable[[int], None] | None = None) -> None:
        if period_ns <= 0:
            raise ValueError(f'a deadline clock needs a positive period, got {period_ns} ns')
        self.period_ns = period_ns
        self._now = now
        native = _clock_nanosleep() if sleep_until is None else None
        self.sleeper = 'injected' if sleep_until else 'clock_nanosleep' if native else 'sleep-then-spin'
        """How it sleeps: 'clock_nanosleep', 'sleep-then-spin' (the fallback) or 'injected'."""
        self._sleep_until = sleep_until or native or (lambda deadline: spin_sleep_until(deadline, now))
        self.t0_ns: int | None = None

    def start(self, t0_ns: int | None = None) -> int:
        """Set t_0 (default: now) and return it; deadline j is t_0 + j·period from then on."""
        self.t0_ns = self._now() if t0_ns is None else t0_ns
        return self.t0_ns

    def now(self) -> int:
        """The clock's time (ns)."""
        return self._now()

    def deadline(self, j: int) -> int:
        """t_0 + j·period (ns), exactly."""
        if self.t0_ns is None:
            raise LifecycleError('DeadlineClock.start first')
        return self.t0_ns + j * self.period_ns

    def wait(self, j: int) -> int:
        """Sleep until deadline j (not at all if it has passed); the lateness now − deadline (ns), ≥ 0 if slept."""
        deadline = self.deadline(j)
        if self._now() < deadline:
            self._sleep_until(deadline)
        return self._now() - deadline


class LatenessStats:
    """Lateness per exchange (ns), in order: median, p99, max, the late count and share (fed by the master).

    An exchange is late when the caller says so, or else when its lateness exceeds ``late_ns``
    (the period, for a bare loop: woken after the next deadline). The series is kept (8 bytes an
    exchange) for the figure of slack over time.
    """

    __slots__ = ('late_ns', 'values', 'late')

    def __init__(self, late_ns: int) -> None:
        self.late_ns = late_ns
        self.values = array('q')
        """Every lateness fed, in ns, in order."""
        self.late = 0

    def add(self, lateness_ns: int, late: bool | None = None) -> None:
        """One exchange's lateness; ``late`` where the caller decides (the master: feedback after the next release)."""
        self.values.append(lateness_ns)
        self.late += (lateness_ns > self.late_ns) if late is None else late

    @property
    def count(self) -> int:
        """Exchanges fed."""
        return len(self.values)

    @property
    def late_share(self) -> float:
        """Late exchanges over all (0 with none fed)."""
        return self.late / len(self.values) if self.values else 0.0

    def quantile(self, q: float) -> int:
        """The nearest-rank q-quantile (ns), q in (0, 1]: the smallest value with at least q of them at or below."""
        if not self.values:
            raise ValueError('no lateness fed yet')
        if not 0.0 < q <= 1.0:
            raise ValueError(f'a quantile in (0, 1], got {q!r}')
        ordered = sorted(self.values)
        return ordered[max(0, math.ceil(q * len(ordered)) - 1)]

    def summary(self) -> dict[str, float | int | None]:
        """Median, p99 and max lateness (s), the late count and share, the count: for the run's summary."""
        if not self.values:
            return {'count': 0, 'late': 0, 'late_share': 0.0, 'median_s': None, 'p99_s': None, 'max_s': None,
                    'late_threshold_s': self.late_ns / NS_PER_S}
        ordered = sorted(self.values)
        n = len(ordered)

        def rank(q: float) -> float:
            return ordered[max(0, math.ceil(q * n) - 1)] / NS_PER_S

        return {'count': n, 'late': self.late, 'late_share': self.late / n, 'median_s': rank(0.5),
                'p99_s': rank(0.99), 'max_s': ordered[-1] / NS_PER_S, 'late_threshold_s': self.late_ns / NS_PER_S}


class Pacer:
    """The master's real-time pacing: release exchange j at its deadline, judge its feedback against the next one.

    `release` sleeps to t_0 + j·T_x and records how late it woke (``wake``); `feedback` records
    when the loop's feedback of exchange j came back against the release of j + 1 (``feedback``:
    positive late, negative the slack left) and says whether the exchange was late, which the
    supervisor counts (`Supervisor.check(late=…)`).
    """

    __slots__ = ('clock', 'wake', 'feedback_times')

    def __init__(self, period_ns: int, now: Callable[[], int] = time.monotonic_ns,
                 sleep_until: Callable[[int], None] | None = None) -> None:
        self.clock = DeadlineClock(period_ns, now, sleep_until)
        self.wake = LatenessStats(late_ns=period_ns)
        """How late each release woke after its deadline (ns)."""
        self.feedback_times = LatenessStats(late_ns=0)
        """Each exchange's feedback after the next release (ns): late where positive, the slack where negative."""

    def start(self, t0_ns: int | None = None) -> int:
        """t_0 (default now): exchange 0 is released at once."""
        return self.clock.start(t0_ns)

    def release(self, j: int) -> int:
        """Wait for exchange j's deadline; the time of release (ns)."""
        self.wake.add(self.clock.wait(j))
        return self.clock.now()

    def feedback(self, j: int) -> bool:
        """The feedback of exchange j has arrived now: late if after the release of j + 1."""
        after = self.clock.now() - self.clock.deadline(j + 1)
        late = after > 0
        self.feedback_times.add(after, late)
        return late

    def summary(self) -> dict[str, object]:
        """For the run's summary: the feedback's lateness (late count and share), the wake-ups, the sleeper."""
        return {'period_s': self.clock.period_ns / NS_PER_S, 'sleeper': self.clock.sleeper,
                'feedback': self.feedback_times.summary(), 'wake': self.wake.summary()}
