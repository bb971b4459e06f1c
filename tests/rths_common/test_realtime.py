"""Real-time helpers: absolute deadlines (an injected clock), lateness statistics, scheduling and memory fallbacks."""

from __future__ import annotations

import errno
import gc
import json
import os
import subprocess
import sys

import pytest

from rths_common.errors import LifecycleError
from rths_common.params import RealtimeParams
from rths_common.realtime import (
    MCL_CURRENT,
    MCL_FUTURE,
    DeadlineClock,
    LatenessStats,
    Pacer,
    collector_paused,
    lock_memory,
    prepare,
    set_scheduling,
    spin_sleep_until,
)

PERIOD = 1_000_000  # 1 ms in ns
T0 = 5_000_000_000


class FakeClock:
    """A monotonic clock that only moves when told: by a sleep (to the deadline, plus a wake-up delay) or by work."""

    def __init__(self, start: int, wake_delay: int = 0) -> None:
        self.now_ns = start
        self.wake_delay = wake_delay
        self.sleeps: list[int] = []

    def now(self) -> int:
        return self.now_ns

    def sleep_until(self, deadline: int) -> None:
        self.sleeps.append(deadline)
        self.now_ns = max(self.now_ns, deadline) + self.wake_delay

    def work(self, ns: int) -> None:
        self.now_ns += ns


def test_deadlines_are_absolute_and_a_slow_iteration_moves_none_of_the_later_ones():
    fake = FakeClock(T0, wake_delay=30_000)
    clock = DeadlineClock(PERIOD, now=fake.now, sleep_until=fake.sleep_until)
    assert clock.sleeper == 'injected'
    assert clock.start() == T0
    lateness = {}
    for j in range(1, 13):
        lateness[j] = clock.wait(j)
        fake.work(200_000 if j != 4 else 3_500_000)  # iteration 4 is slow: 3.5 periods of work
    # it slept to exactly t_0 + j·T whenever the deadline lay ahead; the slow iteration cost 5-8 their sleep
    assert fake.sleeps == [T0 + j * PERIOD for j in (1, 2, 3, 4, 9, 10, 11, 12)]
    assert [clock.deadline(j) for j in range(13)] == [T0 + j * PERIOD for j in range(13)]
    # woken 30 µs late when it slept; each missed deadline late by what is left of the overrun
    assert all(lateness[j] == 30_000 for j in (1, 2, 3, 4, 9, 10, 11, 12))
    end_4 = clock.deadline(4) + 30_000 + 3_500_000
    assert lateness[5] == end_4 - clock.deadline(5) == 2_530_000
    assert [lateness[j] for j in (6, 7, 8)] == [1_730_000, 930_000, 130_000]


def test_an_accumulated_sleep_would_have_drifted():
    """The same work with relative sleeps of one period drifts by every overrun: what absolute deadlines avoid."""
    fake = FakeClock(T0, wake_delay=30_000)
    clock = DeadlineClock(PERIOD, now=fake.now, sleep_until=fake.sleep_until)
    clock.start()
    for j in range(1, 101):
        clock.wait(j)
        fake.work(200_000)
    assert fake.now_ns - clock.deadline(100) == 230_000  # on schedule after 100 periods
    relative = FakeClock(T0, wake_delay=30_000)
    for _ in range(100):
        relative.sleep_until(relative.now() + PERIOD)
        relative.work(200_000)
    assert relative.now_ns - clock.deadline(100) == 100 * 230_000  # drifted by every one of the 100 overruns


def test_a_clock_needs_a_start_and_a_period():
    with pytest.raises(LifecycleError, match='start'):
        DeadlineClock(PERIOD).deadline(1)
    with pytest.raises(ValueError, match='positive period'):
        DeadlineClock(0)
    clock = DeadlineClock(PERIOD, now=lambda: 7, sleep_until=lambda _: None)
    assert clock.start(1000) == 1000 and clock.deadline(3) == 1000 + 3 * PERIOD


def test_the_real_absolute_sleep_never_wakes_before_its_deadline():
    clock = DeadlineClock(200_000)  # 0.2 ms; clock_nanosleep(TIMER_ABSTIME) where libc has it
    assert clock.sleeper in ('clock_nanosleep', 'sleep-then-spin')
    clock.start()
    assert all(clock.wait(j) >= 0 for j in range(1, 21))


def test_sleep_then_spin_reaches_the_deadline_on_the_clock_it_spins_on():
    ticks = iter(range(0, 10_000_000, 10_000))  # the clock advances 10 µs per reading
    readings: list[int] = []

    def now() -> int:
        readings.append(next(ticks))
        return readings[-1]

    spin_sleep_until(150_000, now=now, spin_ns=200_000)  # within the spin window: no sleep, only spinning
    assert readings[-1] >= 150_000 and readings[-2] < 150_000


def test_lateness_statistics_by_nearest_rank():
    stats = LatenessStats(late_ns=90)
    for value in range(100, 0, -1):  # fed out of order: 100 … 1 ns
        stats.add(value)
    assert stats.count == 100 and stats.late == 10 and stats.late_share == pytest.approx(0.1)
    assert (stats.quantile(0.5), stats.quantile(0.99), stats.quantile(1.0)) == (50, 99, 100)
    assert list(stats.values[:3]) == [100, 99, 98]  # the series in order, for the figure of slack over time
    summary = stats.summary()
    assert summary == {'count': 100, 'late': 10, 'late_share': 0.1, 'median_s': 50e-9, 'p99_s': 99e-9,
                       'max_s': 100e-9, 'late_threshold_s': 90e-9}
    json.dumps(summary)


def test_lateness_statistics_where_the_caller_says_what_is_late():
    stats = LatenessStats(late_ns=PERIOD)
    stats.add(5, late=True)  # the feedback came after the next release, however early the master woke
    stats.add(2 * PERIOD, late=False)
    assert stats.late == 1 and stats.late_share == 0.5
    assert LatenessStats(PERIOD).summary()['median_s'] is None
    with pytest.raises(ValueError, match='no lateness'):
        LatenessStats(PERIOD).quantile(0.5)


def refusing(code: int):
    def setter(pid, policy, param):
        raise OSError(code, os.strerror(code))
    return setter


def test_a_refused_real_time_policy_falls_back_with_its_reason():
    before = os.sched_getscheduler(0)
    result = set_scheduling('fifo', 80, setter=refusing(errno.EPERM))
    assert not result.applied and result.requested == 'fifo' and result.priority == 80
    assert result.reason is not None and result.reason.startswith('EPERM: SCHED_FIFO at priority 80 not permitted')
    assert 'RLIMIT_RTPRIO' in result.reason and os.sched_getscheduler(0) == before
    assert result.in_effect == set_scheduling('default', 1).in_effect != 'SCHED_FIFO'
    invalid = set_scheduling('rr', 99, setter=refusing(errno.EINVAL))
    assert invalid.reason == 'EINVAL: SCHED_RR does not take priority 99 here'
    json.dumps(result.as_dict())


def test_each_policy_asks_the_kernel_for_its_own_class_and_priority():
    calls = []
    for policy in ('fifo', 'rr', 'batch'):
        assert set_scheduling(policy, 42, setter=lambda pid, value, param: calls.append(
            (pid, value, param.sched_priority))).applied
    reset = os.SCHED_RESET_ON_FORK  # a thread the lifted one starts later starts under SCHED_OTHER
    assert calls == [(0, os.SCHED_FIFO | reset, 42), (0, os.SCHED_RR | reset, 42), (0, os.SCHED_BATCH, 0)]
    assert set_scheduling('default', 42, setter=refusing(errno.EPERM)).applied  # never asks
    with pytest.raises(ValueError, match='unknown scheduling policy'):
        set_scheduling('deadline', 1)


@pytest.mark.parametrize(('policy', 'name'), [('batch', 'SCHED_BATCH'), ('fifo', 'SCHED_FIFO')])
def test_the_policy_of_another_process(policy, name):
    """On a sleeping child, so that the test's own process keeps its policy; FIFO may be refused (then said why)."""
    child = subprocess.Popen(['sleep', '30'])
    try:
        result = set_scheduling(policy, 10, pid=child.pid)
        if result.applied:
            assert result.in_effect == name and result.reason is None
            assert os.sched_getscheduler(child.pid) & ~os.SCHED_RESET_ON_FORK == getattr(os, name)
        else:
            assert policy == 'fifo' and result.reason and result.in_effect != name
    finally:
        child.kill()
        child.wait()


def test_memory_lock_and_its_refusals():
    asked = []
    assert lock_memory(call=lambda flags: asked.append(flags) or 0, can_lock_unbounded=True).locked
    assert asked == [MCL_CURRENT | MCL_FUTURE]
    refused = lock_memory(call=lambda flags: errno.ENOMEM, can_lock_unbounded=True)
    assert not refused.locked and refused.reason == f'ENOMEM: {os.strerror(errno.ENOMEM)}'
    skipped = lock_memory(call=lambda flags: asked.append(flags) or 0, memlock_limit=8 << 20,
                          can_lock_unbounded=False)
    assert not skipped.locked and skipped.reason and 'not attempted: RLIMIT_MEMLOCK is 8388608 bytes' in skipped.reason
    assert len(asked) == 1  # the risky lock was never attempted


def test_the_real_memory_lock_in_a_child_process():
    """Locks where the process may (then the kernel counts locked pages), else says why: in a child, not in pytest."""
    code = ('import json, sys; from rths_common.realtime import lock_memory; r = lock_memory(); '
            'vm = [l for l in open("/proc/self/status") if l.startswith("VmLck")][0].split()[1]; '
            'print(json.dumps([r.locked, r.reason, int(vm)]))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True, timeout=60)
    locked, reason, vm_lck_kb = json.loads(out.stdout)
    assert (locked and reason is None and vm_lck_kb > 0) or (not locked and reason and vm_lck_kb == 0)


def test_collector_paused_around_the_loop_and_restored_after():
    assert gc.isenabled()
    frozen_before = gc.get_freeze_count()
    with collector_paused():
        assert not gc.isenabled()
        assert gc.get_freeze_count() > frozen_before
    assert gc.isenabled() and gc.get_freeze_count() == 0
    with collector_paused(freeze=False):
        assert gc.isenabled()


def test_prepare_reports_what_it_did():
    setup = prepare(RealtimeParams(enabled=True, late_limit=3, policy='default', priority=1, lock_memory=False,
                                   freeze_gc=True))
    report = setup.as_dict()
    assert report['scheduling']['applied'] is True and report['scheduling']['reason'] is None
    assert report['memory'] == {'locked': False, 'reason': 'not asked'} and report['freeze_gc'] is True
    json.dumps(report)


def test_the_pacer_judges_each_feedback_against_the_next_release():
    fake = FakeClock(T0, wake_delay=10_000)
    pacer = Pacer(PERIOD, now=fake.now, sleep_until=fake.sleep_until)
    pacer.start()
    loop_times = [300_000, 1_200_000, 400_000, 900_000, 2_500_000, 100_000, 100_000]  # release to feedback, ns
    lates = []
    for j, busy in enumerate(loop_times):
        released = pacer.release(j)
        assert released >= pacer.clock.deadline(j)  # never before its deadline
        fake.work(busy)
        lates.append(pacer.feedback(j))
    # 1 and 4 overran their period; 2 and 5 were released late for it, 2 caught up, 5 not yet, 6 did
    assert lates == [False, True, False, False, True, True, False]
    assert pacer.wake.values[2] == 210_000 and pacer.wake.values[5] == 1_510_000
    feedback = list(pacer.feedback_times.values)
    assert feedback[0] == 300_000 - PERIOD and feedback[1] == 10_000 + 1_200_000 - PERIOD
    summary = pacer.summary()
    assert summary['feedback']['late'] == 3 and summary['feedback']['count'] == 7
    assert summary['wake']['count'] == 7
    json.dumps(summary)


THREADS = """
import ctypes, os, threading, time
from rths_common.lockstep import LockstepNode
from rths_common.params import RealtimeParams
from rths_common.realtime import set_scheduling

libc = ctypes.CDLL(None)
ready, done, tids = threading.Barrier(3), threading.Event(), {}

def named(name):
    libc.prctl(15, name.encode(), 0, 0, 0)  # PR_SET_NAME: the name Fast DDS gives its threads
    tids[name] = threading.get_native_id()
    ready.wait()
    done.wait()

for name in ('dds.shm.7411', 'dds.asyn.0.0'):
    threading.Thread(target=named, args=(name,), daemon=True).start()
ready.wait()
main = set_scheduling('fifo', 10)
threads = LockstepNode._schedule_threads(RealtimeParams(enabled=True, late_limit=1, policy='fifo', priority=10,
                                                         lock_memory=False, freeze_gc=False))
later = threading.Thread(target=lambda: (tids.__setitem__('later', threading.get_native_id()), time.sleep(0.5)))
later.start()  # started by the lifted main thread
time.sleep(0.1)
policy = {name: os.sched_getscheduler(tid) & ~os.SCHED_RESET_ON_FORK for name, tid in tids.items()}
print(main.applied, threads, policy['dds.shm.7411'] == os.SCHED_FIFO, policy['dds.asyn.0.0'] == os.SCHED_OTHER,
      policy['later'] == os.SCHED_OTHER)
done.set()
"""


def test_a_real_time_node_lifts_only_dds_receivers_and_its_later_threads_start_unlifted():
    """A DDS writer's thread spinning at the loop's priority once kept a node's own thread, and its SIGTERM
    handler, from running: only the receive threads are lifted, and threads started later are not."""
    done = subprocess.run([sys.executable, '-c', THREADS], capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    applied, rest = done.stdout.split(' ', 1)
    if applied == 'True':  # FIFO permitted here
        assert rest.split("} ", 1)[1].split() == ['True', 'True', 'True'], done.stdout
        assert "'applied': 1," in rest and "'refused': 0," in rest, done.stdout
    else:
        assert 'left' in rest, done.stdout
