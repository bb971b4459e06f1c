"""Real-time mode and the supervisor over the distributed loop (docs/SAFETY.md): short `rths run`s.

A real-time run that keeps its deadlines equals the lock-step engine bit for bit; one that
cannot keep them stops after realtime.late_limit consecutive late exchanges; a limit the
transfer node's supervisor reaches holds the run at the engine's exchange. Each run has its own
ROS_DOMAIN_ID (80..99); every process started is ended, nothing is left in /dev/shm.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rths_analysis.compare import compare_bags
from rths_analysis.journal import read_journal
from rths_common import cdr
from rths_common.params import NS_PER_S
from tests.support import ROOT, messages, rig_emulator
from tests.support.domains import run_env

pytestmark = pytest.mark.ros
RTHS = [sys.executable, '-m', 'rths_bringup']
RUN_ENV = run_env(80, 99)
"""Each run's own ROS_DOMAIN_ID, in 80..99, taken by its launcher (test_distributed uses 150..229,
test_stewart_run 100..119)."""


def rths(command: str, out: Path, scenario: str, *overrides: str, realtime: bool = False) -> tuple[int, dict, str]:
    sets = [a for o in overrides for a in ('--set', o)]
    flag = ['--realtime'] if realtime else []
    done = subprocess.run([*RTHS, command, '-s', scenario, '-o', str(out), *sets, *flag], cwd=ROOT, env=RUN_ENV,
                          capture_output=True, text=True, timeout=300, check=False)
    return done.returncode, json.loads((out / 'summary.json').read_text()), done.stderr


def assert_prefix_of(out: Path, reference: Path, at_least: int, exchange_ns: int) -> None:
    """Every topic holds the reference's first messages, at least ``at_least`` of them, unchanged and complete."""
    got, want = messages(out), messages(reference)
    assert set(got) == set(want)
    for topic, raws in got.items():
        assert len(raws) >= at_least, topic
        assert raws == want[topic][:len(raws)], topic
        assert [cdr.stamp_of(r) for r in raws] == [j * exchange_ns for j in range(len(raws))], topic


def equal_to_the_engine(tmp_path: Path, *options: str) -> tuple[dict, dict]:
    """`rths sim` and `rths run --realtime` of high_damping with ``options``: both finished, their bags equal."""
    code, engine, _ = rths('sim', tmp_path / 'sim', 'high_damping', *options)
    assert code == 0
    code, summary, stderr = rths('run', tmp_path / 'run', 'high_damping', *options, realtime=True)
    assert code == 0, stderr[-2000:]
    result = compare_bags(tmp_path / 'run', tmp_path / 'sim')
    assert result.identical, result.differences
    return engine, summary


def test_a_real_time_run_that_keeps_its_deadlines_equals_the_engine(tmp_path, clean_machine):
    """T_x = N·ΔT = 1 ms; a tolerant late_limit so that one stall of the shared machine does not stop it."""
    _, summary = equal_to_the_engine(tmp_path, 'run.t_stop=0.2', 'run.exchange_every=10', 'realtime.late_limit=100000')
    realtime = summary['extra']['realtime']
    assert realtime['period_s'] == pytest.approx(1e-3) and realtime['lateness']['count'] == 199  # exchanges 1..199
    late = realtime['lateness']
    assert late['median_s'] <= late['p99_s'] <= late['max_s'] and late['late'] == round(late['late_share'] * 199)
    assert set(realtime['setup']) == set(realtime['busy']) == {'num_node', 'transfer_node', 'exp_node', 'npc_node'}
    for node, setup in realtime['setup'].items():
        scheduling = setup['scheduling']
        assert scheduling['requested'] == 'fifo' and (scheduling['applied'] or scheduling['reason']), node
        if scheduling['applied']:  # DDS's receive threads lifted with the loop's, none of the others
            assert setup['threads']['applied'] >= 1 and setup['threads']['left'] >= 1, (node, setup['threads'])
        assert realtime['busy'][node]['count'] == 201, node
    assert len(realtime['slack_series']['t_s']) == len(realtime['slack_series']['slack_s']) == 199


def test_a_real_time_run_on_the_rig_that_keeps_its_deadlines_equals_the_engine(tmp_path, clean_machine):
    """stewart_driver with the sim backend, T_x = 2 ms, its ramps paced by the wall clock: the engine's bag."""
    engine, summary = equal_to_the_engine(tmp_path, 'run.rig=stewart', 'run.t_stop=0.2', 'run.exchange_every=20',
                                          'safety.ramp_time=0.2', 'realtime.late_limit=100000')
    assert summary['extra']['ramps'] == engine['extra']['ramps']  # the same moves, the same legs
    assert summary['extra']['staleness']['max_s'] == 0.0  # lock-step: every measurement its exchange's
    assert set(summary['extra']['realtime']['setup']) == {'num_node', 'stewart_driver', 'npc_node'}


def test_a_period_the_loop_cannot_keep_stops_it_as_late(tmp_path, clean_machine):
    """T_x = ΔT = 0.1 ms at N = 1: no exchange makes its deadline; the tenth late one in a row holds the run."""
    options = ('run.t_stop=0.1', 'realtime.late_limit=10')
    code, summary, stderr = rths('run', tmp_path / 'run', 'high_damping', *options, realtime=True)
    assert code == 3, stderr[-2000:]
    stop = summary['extra']['safety_stop']
    assert summary['status'] == 'held' and (stop['level'], stop['limit'], stop['bound']) == ('hold', 'lateness', 10)
    assert stop['sample'] == 10 and summary['samples'] == 11  # exchanges 1..10 late: the master stops at the 10th
    assert 'hold by lateness = 10 consecutive late exchanges' in summary['reason']
    assert 'at exchange 10, sample 10, t = 0.0010 s' in summary['reason']
    realtime = summary['extra']['realtime']
    assert realtime['lateness']['late'] == 10 and realtime['slow_node'] in realtime['setup']
    code, _, _ = rths('sim', tmp_path / 'sim', 'high_damping', *options)
    assert_prefix_of(tmp_path / 'run', tmp_path / 'sim', summary['exchanges'], 100_000)


def test_the_transfer_node_holds_where_the_engine_holds(tmp_path, clean_machine):
    """no_npc against a low interface-force limit: the node's supervisor is the engine's (same stop, same report)."""
    options = ('run.t_stop=1', 'safety.chain=true', 'safety.force=5', 'safety.force_hard=300')
    engine_code, engine, _ = rths('sim', tmp_path / 'sim', 'no_npc', *options)
    code, summary, stderr = rths('run', tmp_path / 'run', 'no_npc', *options)
    assert code == engine_code == 3, stderr[-2000:]
    assert summary['status'] == engine['status'] == 'held'
    assert summary['reason'] == engine['reason'] and summary['samples'] == engine['samples']
    assert summary['extra']['safety_stop'] == engine['extra']['safety_stop']
    assert summary['extra']['safety'] == engine['extra']['safety']  # warnings, peaks, acted: every check alike
    assert summary['extra']['ramps'] == engine['extra']['ramps']
    _, free, _ = rths('sim', tmp_path / 'free', 'no_npc', 'run.t_stop=1')
    assert free['status'] == 'finished'
    assert_prefix_of(tmp_path / 'run', tmp_path / 'free', engine['exchanges'], 100_000)


def test_the_stewart_driver_holds_where_the_engine_holds(tmp_path, clean_machine):
    """A leg speed limit below the motion's (run.rig=stewart): stewart_driver stops as the in-process rig does."""
    options = ('run.rig=stewart', 'run.t_stop=0.3', 'stewart.v_leg_max=0.005')
    engine_code, engine, _ = rths('sim', tmp_path / 'sim', 'npc', *options)
    code, summary, stderr = rths('run', tmp_path / 'run', 'npc', *options)
    assert code == engine_code == 3, stderr[-2000:]
    assert summary['status'] == 'held' and summary['reason'] == engine['reason']
    assert summary['extra']['safety_stop'] == engine['extra']['safety_stop']
    assert summary['extra']['safety_stop']['limit'].startswith('leg_speed.')
    assert summary['extra']['nodes']['stewart_driver']['status'] == 'held'
    assert summary['extra']['ramps'] == engine['extra']['ramps']
    got, want = messages(tmp_path / 'run'), messages(tmp_path / 'sim')
    for topic, raws in got.items():  # the engine's bag ends at the stop's exchange; the nodes' holds it too
        assert len(raws) >= engine['exchanges'] and raws[:engine['exchanges']] == want[topic], topic


def pid_of(out: Path, module: str) -> int:
    """The process of the run in ``out`` that runs ``module``."""
    for proc in Path('/proc').iterdir():
        if proc.name.isdigit():
            try:
                cmdline = (proc / 'cmdline').read_bytes().replace(b'\0', b' ').decode(errors='replace')
            except OSError:
                continue
            if module in cmdline and str(out) in cmdline:
                return int(proc.name)
    raise LookupError(f'no {module} of {out}')


def test_a_node_stopped_for_a_moment_makes_the_loop_late_and_stops_it(tmp_path, clean_machine):
    """exp_node under SIGSTOP for 0.3 s at T_x = 1 ms: some 300 exchanges late in a row, the limit 100.

    The machine's own stalls (up to some 30 ms here) make at most some 40 in a row: they do not stop it.
    The hold comes after the last sample exp_node had journaled when it was stopped: it is the stop's.
    """
    out = tmp_path / 'run'
    options = ('--set', 'run.t_stop=4', '--set', 'run.exchange_every=10', '--set', 'realtime.late_limit=100')
    run = subprocess.Popen([*RTHS, 'run', '-s', 'high_damping', '-o', str(out), '--realtime', *options], cwd=ROOT,
                           env=RUN_ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        journal = out / 'journals' / 'exp_node.journal'  # exp_node's record-only samples: it grows once the loop runs
        deadline = time.monotonic() + 60
        while not (journal.is_file() and journal.stat().st_size > 4096) and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.3)  # the loop runs in real time meanwhile
        exp = pid_of(out, 'rths_exp.exp_node')
        os.kill(exp, signal.SIGSTOP)
        stopped_at = time.monotonic()
        _, records = read_journal(journal)
        last_journaled_s = max(stamp for _, stamp, _ in records) * 1e-9  # what it had written: no later than it was
        time.sleep(max(0.0, stopped_at + 0.3 - time.monotonic()))
        os.kill(exp, signal.SIGCONT)
        _, stderr = run.communicate(timeout=120)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    assert run.returncode == 3, stderr[-2000:]
    summary = json.loads((out / 'summary.json').read_text())
    stop = summary['extra']['safety_stop']
    assert summary['status'] == 'held' and (stop['limit'], stop['level']) == ('lateness', 'hold')
    assert 0.0 < last_journaled_s < stop['t'] < 3.5, (last_journaled_s, stop)  # the loop ran, then the stop held it
    assert stop['value'] == 100 and summary['samples'] == stop['sample'] + 1
    assert summary['extra']['realtime']['lateness']['max_s'] > 0.1  # the stop's lateness, in the distribution
    code, _, _ = rths('sim', tmp_path / 'sim', 'high_damping', 'run.t_stop=4', 'run.exchange_every=10')
    assert code == 0
    assert_prefix_of(out, tmp_path / 'sim', summary['exchanges'], 1_000_000)


def test_a_real_time_run_against_the_wall_clock_rig_completes_with_every_measurement_s_age(tmp_path,
                                                                                            clean_machine):
    """stewart_driver over udp to the paced rig_emulator (T_x = 5 ms, SCHED_FIFO as a controller's servo loop):
    asynchronous, every measurement's age t_reply − t_m in the bag, their distribution in the summary. A tolerant
    late_limit and data_age for the shared machine (both limits are tripped in tests of their own)."""
    overlay = ('run.exchange_every=50',)
    with rig_emulator('high_damping', *(a for o in overlay for a in ('--set', o)), '--mode', 'paced',
                      '--realtime') as (_, address):
        code, summary, stderr = rths('run', tmp_path / 'run', 'high_damping', *overlay, 'run.rig=stewart',
                                     'run.t_stop=0.5', f'stewart.backend={address}', 'realtime.late_limit=100000',
                                     'safety.data_age=0.5', 'safety.ramp_time=0.5', realtime=True)
    assert code == 0, stderr[-2000:]
    assert summary['status'] == 'finished' and summary['exchanges'] == 101
    raws = messages(tmp_path / 'run')['/rths/rig/measurement']
    t_x = 0.005
    assert [cdr.stamp_of(r) for r in raws] == [j * int(t_x * NS_PER_S) for j in range(101)]
    ages, t_m, seen = (list(column) for column in zip(*(cdr.decode_stamped(r, 3)[2] for r in raws), strict=True))
    assert all(a >= 0.0 for a in ages)  # t_reply − t_m on the rig's own clock: never negative (issue 23)
    assert ages[0] == 0.0 and 0.0 <= ages[1] < t_x  # setpoint 0 starts the rig's clock: answered at once, at t = 0
    answered = [a + t for a, t in zip(ages, t_m, strict=True)]  # the rig's clock at each reply: never back
    assert all(b >= a - 1e-12 for a, b in itertools.pairwise(answered))
    assert sum(seen[1:]) == pytest.approx(t_m[-1] / t_x)  # the rig's exchanges, each seen or skipped once
    assert t_m == sorted(t_m)
    staleness = summary['extra']['staleness']
    assert staleness['count'] == 101 and staleness['max_s'] == pytest.approx(max(ages), abs=1e-9)
    assert staleness['late'] == sum(1 for a in ages if round(a * NS_PER_S) > t_x * NS_PER_S)
    assert summary['extra']['ramps']['in']['driven']['moves'] > 0  # paced by the wall clock too
