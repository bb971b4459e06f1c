"""The distributed loop (issue: four ROS 2 nodes, a recorder and a launcher): determinism and faults.

Every test starts `rths run` on its own ROS_DOMAIN_ID and checks that it ends every process it
started and leaves no Fast DDS shared-memory file behind.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rths_analysis.compare import compare_bags
from rths_bringup.journal_watch import JournalWatch
from rths_bringup.placement import NODES, cpu_placement
from rths_common import cdr
from rths_common.lockstep import STOP_ACK_S
from rths_common.paramfiles import load
from rths_common.ros import CLOSE_TIMEOUT_S
from rths_common.topics import TOPICS
from tests.support import ROOT, STUDY, SUPPORT, messages
from tests.support.domains import free_domain, run_env
from tests.support.wording import divergence_in_units

pytestmark = [pytest.mark.ros, pytest.mark.spread]  # its long runs over both workers
RTHS = [sys.executable, '-m', 'rths_bringup']
FAULTY = [sys.executable, str(SUPPORT / 'faulty_nodes.py')]
DOMAINS = (150, 229)
"""Each run's own ROS_DOMAIN_ID, in 150..229, taken by its launcher (replay's tests use 120..139, the benchmarks
230 and 231)."""
RUN_ENV = run_env(*DOMAINS)


def processes_of(out: Path) -> list[str]:
    """Command lines of live processes that belong to the run in ``out``."""
    found = []
    for proc in Path('/proc').iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmdline = (proc / 'cmdline').read_bytes().replace(b'\0', b' ').decode(errors='replace')
        except OSError:
            continue
        if str(out) in cmdline:
            found.append(cmdline)
    return found


def rths_run(out: Path, scenario: str, *options: str) -> list[str]:
    return [*RTHS, 'run', '--scenario', scenario, '--out', str(out), *options]


RUN_TIMEOUT_S = 300.0
"""How long a test waits for `rths run` to end: a backstop against a hung launcher only (a run's own limits end
it when something hangs; a whole run beside CPU hogs takes a minute or two)."""


def finish(command: list[str], timeout: float = RUN_TIMEOUT_S) -> subprocess.CompletedProcess[str]:
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=timeout, check=False,
                          env=RUN_ENV)


def summary_of(out: Path) -> dict:
    return json.loads((out / 'summary.json').read_text())


def assert_prefix_of_reference(out: Path, reference: Path) -> dict[str, int]:
    """Every topic of the run's bag holds the reference bag's first messages, unchanged and in order."""
    got, want = messages(out / 'bag'), messages(reference / 'bag')
    assert set(got) == set(want)
    for topic, raws in got.items():
        assert raws == want[topic][:len(raws)], topic
        stamps = [cdr.stamp_of(r) for r in raws]
        assert stamps == [k * 100_000 for k in range(len(raws))], topic  # complete up to its last sample
    return {topic: len(raws) for topic, raws in got.items()}


@pytest.mark.slow
@pytest.mark.parametrize('scenario', STUDY)
def test_distributed_bag_equals_the_in_process_bag(scenario, study_dir, tmp_path, clean_machine):
    out = tmp_path / scenario
    done = finish(rths_run(out, scenario))
    assert done.returncode == 0, done.stderr[-2000:]
    summary = summary_of(out)
    assert summary['engine'] == 'distributed' and summary['status'] == 'finished'
    assert summary['samples'] == 40001
    assert summary['extra']['bag_written_by'] == 'launcher, from the journals' and not (out / 'journals').exists()
    result = compare_bags(out, study_dir / scenario)
    assert result.identical, result.differences
    assert result.messages == 40001 * 11
    assert sorted(p.name for p in (out / 'logs').glob('*.log')) == [
        'exp_node.log', 'npc_node.log', 'num_node.log', 'transfer_node.log']  # no recorder: the nodes journal
    assert summary['initial_state']['preloads']['f_0y'] == pytest.approx(98.1, rel=1e-12)
    assert not processes_of(out)


def test_a_diverging_run_stops_where_the_engine_stops(tmp_path, clean_machine):
    """The study's signed normalisation diverges (docs/MODEL.md §8, §10); nodes working ahead send two more at most.

    The engine with a wider bound computes past the divergence with the same numbers, so it
    checks the samples the nodes sent ahead of the stop too.
    """
    signed = ('--set', 'npc.normalization=signed')
    engine = finish([*RTHS, 'sim', '-s', 'npc', '-o', str(tmp_path / 'sim'), *signed])
    stopped = summary_of(tmp_path / 'sim')
    wider = finish([*RTHS, 'sim', '-s', 'npc', '-o', str(tmp_path / 'wider'), *signed, '--set', 'run.state_bound=1e6'])
    assert summary_of(tmp_path / 'wider')['samples'] > stopped['samples'] + 2, wider.stderr
    done = finish(rths_run(tmp_path / 'run', 'npc', *signed))
    assert done.returncode == engine.returncode == 1, done.stderr[-2000:]
    summary = summary_of(tmp_path / 'run')
    assert summary['status'] == stopped['status'] == 'diverged'
    assert summary['samples'] == stopped['samples'] < 40001
    assert summary['reason'] == stopped['reason']  # both engines report it alike
    worded = divergence_in_units(summary['reason'])  # the one message, in units (rths_common.step)
    assert worded is not None and worded['sample'] == str(stopped['samples']) and worded['body'] == 'disc'
    got, wanted = messages(tmp_path / 'run' / 'bag'), messages(tmp_path / 'wider' / 'bag')
    for topic, raws in got.items():
        assert stopped['samples'] <= len(raws) <= stopped['samples'] + 2, topic
        assert raws == wanted[topic][:len(raws)], topic
    assert not processes_of(tmp_path / 'run')


@pytest.mark.parametrize('n', [2, 5, 10])
def test_the_distributed_loop_equals_the_engine_at_every_exchange_period(n, tmp_path, clean_machine):
    """docs/MODEL.md §12: one message per exchange on every topic, the same numbers as the engine's, bit for bit."""
    options = ('--set', 'run.t_stop=0.5', '--set', f'run.exchange_every={n}')
    engine = finish([*RTHS, 'sim', '-s', 'high_damping', '-o', str(tmp_path / 'sim'), *options])
    assert engine.returncode == 0, engine.stderr
    done = finish(rths_run(tmp_path / 'run', 'high_damping', *options))
    assert done.returncode == 0, done.stderr[-2000:]
    summary = summary_of(tmp_path / 'run')
    assert (summary['samples'], summary['exchanges'], summary['exchange_every']) == (5001, 5000 // n + 1, n)
    result = compare_bags(tmp_path / 'run', tmp_path / 'sim')
    assert result.identical, result.differences
    assert result.messages == (5000 // n + 1) * 11
    stamps = [cdr.stamp_of(r) for r in messages(tmp_path / 'run' / 'bag')['/rths/ip/command']]
    assert stamps == [j * n * 100_000 for j in range(5000 // n + 1)]
    assert not processes_of(tmp_path / 'run')


def test_a_run_lost_to_a_long_exchange_period_stops_where_the_engine_stops(tmp_path, clean_machine):
    """At N = 5 the npc run diverges within an exchange (§12): both engines name the same sample and body.

    The nodes downstream of num have their outputs of the next exchange out before num finds the
    divergence: those are the numbers the engine computes when it is let go on (a wider bound).
    """
    options = ('--set', 'run.t_stop=0.3', '--set', 'run.exchange_every=5')
    finish([*RTHS, 'sim', '-s', 'npc', '-o', str(tmp_path / 'sim'), *options])
    stopped = summary_of(tmp_path / 'sim')
    assert stopped['status'] == 'diverged' and stopped['samples'] % 5 != 0  # within an exchange
    finish([*RTHS, 'sim', '-s', 'npc', '-o', str(tmp_path / 'wider'), *options, '--set', 'run.state_bound=1e6'])
    done = finish(rths_run(tmp_path / 'run', 'npc', *options))
    assert done.returncode == 1, done.stderr[-2000:]
    summary = summary_of(tmp_path / 'run')
    assert (summary['status'], summary['samples'], summary['exchanges'], summary['reason']) == (
        'diverged', stopped['samples'], stopped['exchanges'], stopped['reason'])
    got, wanted = messages(tmp_path / 'run' / 'bag'), messages(tmp_path / 'wider' / 'bag')
    for topic, raws in got.items():
        assert stopped['exchanges'] <= len(raws) <= stopped['exchanges'] + 1, topic
        assert raws == wanted[topic][:len(raws)], topic
    assert not processes_of(tmp_path / 'run')


SHORT = ('--set', 'run.t_stop=1.0')
"""The fault tests' runs: one second, at the study's ros.timeout (the tests about the timeout set their own)."""


@pytest.fixture(scope='module')
def short_reference(tmp_path_factory) -> Path:
    """The in-process run of the fault tests' scenario, to check what the faulty runs recorded."""
    out = tmp_path_factory.mktemp('short') / 'sim'
    done = finish([*RTHS, 'sim', '--scenario', 'npc', '--out', str(out), '--set', 'run.t_stop=1.0'])
    assert done.returncode == 0, done.stderr
    return out


def start(out: Path, *options: str) -> subprocess.Popen[str]:
    return subprocess.Popen(rths_run(out, 'npc', *SHORT, *options), cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=RUN_ENV)


def domain_of(out: Path) -> str:
    """The ROS_DOMAIN_ID the launcher took for the run in ``out`` (its nodes' environment)."""
    environ = Path(f'/proc/{pid_of(out, "rths_num.num_node")}/environ').read_bytes().split(b'\0')
    return next(v.split(b'=', 1)[1].decode() for v in environ if v.startswith(b'ROS_DOMAIN_ID='))


def wait_until_running(out: Path, proc: subprocess.Popen[str], journal: str = 'num_node') -> None:
    """Until a journal (num_node's, or the recorder's) holds some thousand exchanges (the bag is written at the end)."""
    watch = JournalWatch(out / 'journals', 'world', [journal])
    deadline = time.monotonic() + 120
    while min(watch.exchanges().values(), default=0) < 1750:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.05)


def pid_of(out: Path, module: str) -> int:
    for proc in Path('/proc').iterdir():
        if proc.name.isdigit():
            try:
                cmdline = (proc / 'cmdline').read_bytes().decode(errors='replace')
            except OSError:
                continue
            if module in cmdline and str(out) in cmdline:
                return int(proc.name)
    raise AssertionError(f'no {module} of {out}')


def ended(proc: subprocess.Popen[str], timeout: float = RUN_TIMEOUT_S) -> tuple[int, str]:
    _, stderr = proc.communicate(timeout=timeout)
    return proc.returncode, stderr


def ros_timeout(out: Path) -> float:
    """The ros.timeout the run in ``out`` used (its resolved parameters)."""
    return load([str(out / 'params.yaml')], []).ros.timeout


def seconds_to_stop(out: Path, since: float) -> float:
    """From ``since`` (time.monotonic) until the launcher, just ended, decided to end the run.

    Its teardown after that (stopping every process, writing the bag from the journals) is its
    own summary's timeline: that part takes as long as the machine is slow and is not what a
    fault test measures.
    """
    timeline = summary_of(out)['extra']['timeline_s']
    return time.monotonic() - since - (timeline['cleaned_up'] - timeline['run_ended'])


@pytest.mark.parametrize('node', ['num_node', 'transfer_node', 'exp_node', 'npc_node'])
def test_a_killed_node_ends_the_run_with_a_valid_bag(node, tmp_path, short_reference, clean_machine):
    out = tmp_path / node
    proc = start(out)
    wait_until_running(out, proc)
    module = {'num_node': 'rths_num', 'transfer_node': 'rths_transfer', 'exp_node': 'rths_exp',
              'npc_node': 'rths_npc'}[node]
    killed_at = time.monotonic()
    os.kill(pid_of(out, f'{module}.{node}'), signal.SIGKILL)
    code, _ = ended(proc)
    assert seconds_to_stop(out, killed_at) < ros_timeout(out)  # the launcher saw the death, no peer's timeout
    assert code == 1
    summary = summary_of(out)
    assert summary['status'] == 'failed'
    assert summary['reason'].startswith(f'{node} died: {node} was killed by SIGKILL')
    last_t = summary['extra']['fault']['last_t']
    assert 0.05 < last_t < 1.0
    counts = assert_prefix_of_reference(out, short_reference)
    assert min(counts.values()) >= 500
    outputs = [t.resolve() for t in TOPICS if t.producer == node.removesuffix('_node') and t.consumers]
    assert last_t == pytest.approx(max(counts[topic] - 1 for topic in outputs) * 1e-4)  # its last output recorded
    assert not processes_of(out)


def test_a_killed_recorder_loses_nothing_it_received(tmp_path, short_reference, clean_machine):
    """A recorder runs for a replaced node's topics (the bench's nodes journal their own): killed, it keeps them."""
    out = tmp_path / 'recorder'
    proc = start(out, '--node', f'transfer_node={sys.executable} tests/support/plain_driver.py')
    wait_until_running(out, proc, 'recorder')
    pid = pid_of(out, 'rths_bringup.recorder')
    placement = cpu_placement(True, sorted(os.sched_getaffinity(0)))
    assert os.sched_getaffinity(pid) == ({placement['recorder']} if placement else os.sched_getaffinity(0))
    assert os.sched_getscheduler(pid) == os.SCHED_IDLE
    os.kill(pid, signal.SIGKILL)
    code, _ = ended(proc)
    assert code == 1
    summary = summary_of(out)
    assert summary['status'] == 'failed'
    assert summary['reason'].startswith('recorder failed: the recorder ended early')
    assert summary['extra']['bag_written_by'] == 'launcher, from the journals'
    counts = assert_prefix_of_reference(out, short_reference)  # the journal up to the kill, as a valid bag
    assert min(counts.values()) >= 1000
    assert summary['samples'] == min(counts.values())
    assert not (out / 'journals').exists()
    assert not processes_of(out)


def test_a_plain_rclpy_driver_replaces_the_actuator_twin(tmp_path, short_reference, clean_machine):
    """A rig's driver knows nothing of the bench: it subscribes and publishes, and runs until it is stopped."""
    out = tmp_path / 'driver'
    driver = f'{sys.executable} tests/support/plain_driver.py'  # as docs/GUIDE.md writes it, from the checkout
    done = finish(rths_run(out, 'npc', *SHORT, '--node', f'transfer_node={driver}'))
    assert done.returncode == 0, done.stderr[-2000:]
    summary = summary_of(out)
    assert summary['status'] == 'finished' and summary['samples'] == 10001
    assert summary['extra']['nodes']['transfer_node']['status'] is None  # it wrote no report: the bench's nodes do
    assert summary['extra']['cpu_s']['recorder'] > 0  # a recorder ran, for the replaced node's topics
    result = compare_bags(out, short_reference)
    assert result.identical, result.differences
    assert not processes_of(out)


def test_a_stop_before_the_first_sample_writes_its_summary_with_the_stop_s_code(tmp_path, clean_machine):
    """The supervisor holds the rig's start ramp (a ringing leg servo behind a 10 ms ramp) at t < 0: exit 3."""
    out = tmp_path / 'ramp'
    done = finish(rths_run(out, 'high_damping', '--rig', 'stewart', '--set', 'run.t_stop=0.1', '--set',
                           'stewart.f_n=5', '--set', 'stewart.zeta=0.05', '--set', 'safety.ramp_time=0.01'))
    assert done.returncode == 3, done.stderr[-2000:]
    assert 'Traceback' not in done.stderr
    summary = summary_of(out)
    assert summary['status'] == 'held' and (summary['samples'], summary['exchanges']) == (0, 0)
    assert summary['final_state'] == {} and summary['t_end'] is None
    assert summary['reason'].endswith('(driving the ramp into the loop)')
    assert summary['extra']['safety_stop']['t'] < 0
    assert not processes_of(out)


def test_a_peer_slower_to_start_than_ros_timeout_does_not_stop_the_run(tmp_path, short_reference, clean_machine):
    """exp_node builds its model once q'_IP(0) is there, after num_node and transfer_node have sent ahead: the
    loop's first round waits ros.startup_timeout (rths_common.lockstep_io.startup_exchanges), not ros.timeout."""
    out = tmp_path / 'slow-start'
    done = finish(rths_run(out, 'npc', *SHORT, '--set', 'ros.timeout=2.0',
                           '--node', f'exp_node={" ".join(FAULTY)} exp-slow-start'))
    assert done.returncode == 0, done.stderr[-2000:]
    result = compare_bags(out, short_reference)
    assert result.identical, result.differences
    assert not processes_of(out)


def test_a_hanging_node_is_named_and_the_run_stops(tmp_path, short_reference, clean_machine):
    """exp_node waits ros.timeout for the stopped node, reports and ends; the launcher waits ros.timeout + 1 s
    for the others, follows who waited for whom and ends the run: within the limits the code sets itself."""
    out = tmp_path / 'hang'
    proc = start(out, '--set', 'ros.timeout=2.0')  # past the first round, an exchange here took 30 ms at most
    # beside four CPU hogs (its first round, while exp_node starts, waits ros.startup_timeout)
    wait_until_running(out, proc)
    os.kill(pid_of(out, 'rths_transfer.transfer_node'), signal.SIGSTOP)
    stopped_at = time.monotonic()
    code, _ = ended(proc)
    timeout = ros_timeout(out)
    # the waiter's timeout, its wait for the acknowledgements and its end, then the launcher's wait for the rest
    assert seconds_to_stop(out, stopped_at) < timeout + STOP_ACK_S + CLOSE_TIMEOUT_S + timeout + 1.0
    assert code == 1
    summary = summary_of(out)
    assert summary['reason'].startswith('transfer_node hung: transfer_node stopped publishing')
    assert 'exp_node: no /rths/ip/actual from transfer_node for t_k = ' in summary['reason']
    assert_prefix_of_reference(out, short_reference)
    assert not processes_of(out)


@pytest.mark.parametrize(('fault', 'node', 'expected'), [
    ('exp-nan', 'exp_node', 'npc_node: /rths/wrench/measured at t_k = 0.0300 s from exp_node carries a non-finite'),
    ('transfer-duplicate', 'transfer_node',
     'refused a duplicate of the last sample on /rths/ip/actual from transfer_node: stamp 0.0300 s where '
     't_k = 0.0301 s was due'),
    ('transfer-out-of-order', 'transfer_node',
     'refused an out-of-order (older) sample on /rths/ip/actual from transfer_node: stamp 0.0295 s where '
     't_k = 0.0301 s was due'),
])
def test_bad_input_is_refused(fault, node, expected, tmp_path, short_reference, clean_machine):
    out = tmp_path / fault
    proc = start(out, '--node', f'{node}={" ".join(FAULTY)} {fault} 300')
    code, _ = ended(proc)
    assert code == 1
    summary = summary_of(out)
    assert summary['status'] == 'failed'
    assert expected in summary['reason']
    assert ' refused: ' in summary['reason']
    counts = assert_prefix_of_reference_allowing_the_fault(out, short_reference, fault)
    assert min(counts.values()) >= 290
    assert not processes_of(out)


def assert_prefix_of_reference_allowing_the_fault(out: Path, reference: Path, fault: str) -> dict[str, int]:
    """What was recorded equals the engine's run, except the injected message itself."""
    got, want = messages(out / 'bag'), messages(reference / 'bag')
    counts = {}
    for topic, recorded in got.items():
        raws = recorded
        if fault.startswith('transfer') and topic == '/rths/ip/actual':
            samples = [cdr.stamp_of(r) // 100_000 for r in raws]  # the bag is in time order
            injected = 300 if fault == 'transfer-duplicate' else 295
            assert samples[:302] == sorted([*range(301), injected])  # the injected message is on the wire
            assert raws[injected] == raws[injected + 1]  # a copy of an earlier sample
            raws = raws[:injected] + raws[injected + 1:301]
        if fault == 'exp-nan' and topic == '/rths/wrench/measured':
            moment = cdr.decode_stamped(raws[300], 6)[2][5]
            assert math.isnan(moment)  # recorded as it was sent
            raws = raws[:300]
        assert raws == want[topic][:len(raws)], topic
        counts[topic] = len(raws)
    return counts


def test_ctrl_c_stops_every_process_and_keeps_the_bag(tmp_path, short_reference, clean_machine):
    out = tmp_path / 'ctrl-c'
    proc = start(out)
    wait_until_running(out, proc)
    placement = cpu_placement(True, sorted(os.sched_getaffinity(0)))
    for name, module in NODES.items():  # while they run (no recorder: the nodes journal their outputs)
        pid = pid_of(out, module)
        assert os.sched_getaffinity(pid) == ({placement[name]} if placement else os.sched_getaffinity(0))
        assert os.sched_getscheduler(pid) == os.SCHED_BATCH
    proc.send_signal(signal.SIGINT)
    code, _ = ended(proc)
    assert code == 130  # as a shell reports a command that Ctrl-C stopped
    summary = summary_of(out)
    assert summary['status'] == 'interrupted'
    assert summary['reason'].startswith('stopped by SIGINT after ')
    counts = assert_prefix_of_reference(out, short_reference)
    assert min(counts.values()) == summary['samples'] > 500
    assert summary['extra']['cpu_placement'] == {n: cpu for n, cpu in placement.items() if n != 'recorder'}  # none ran
    assert set(summary['extra']['cpu_s']) == set(NODES)
    assert not processes_of(out)


def test_a_domain_another_run_holds_is_refused(tmp_path):
    env = {**os.environ, 'RTHS_DOMAIN_LOCK_DIR': str(tmp_path / 'locks')}
    (tmp_path / 'locks').mkdir()
    with (tmp_path / 'locks' / '77.lock').open('w') as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running rths run holds its domain
        done = subprocess.run([*RTHS, 'run', '-s', 'npc', '-o', str(tmp_path / 'run'), '--domain-id', '77'],
                              check=False, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert '--domain-id 77: another rths run is using this ROS_DOMAIN_ID' in done.stderr
    assert not (tmp_path / 'run' / 'logs' / 'num_node.log').exists()  # nothing was started


def test_loop_neighbours_share_a_cpu_only_where_cpus_are_scarce():
    two = cpu_placement(True, [2, 5])
    assert two == {'num_node': 2, 'npc_node': 2, 'transfer_node': 5, 'exp_node': 5, 'recorder': 5}
    assert cpu_placement(True, [0, 1, 2, 3]) == {**dict.fromkeys(('num_node', 'npc_node'), 0),
                                                 **dict.fromkeys(('transfer_node', 'exp_node', 'recorder'), 1)}
    assert cpu_placement(True, list(range(5))) == {}  # a CPU for every process: the scheduler places them
    assert cpu_placement(True, [0]) == {}
    assert cpu_placement(False, [0, 1]) == {}


def test_a_viewer_sees_the_record_only_topics_live_and_the_bag_holds_every_sample(tmp_path, clean_machine):
    """The nodes journal their record-only topics for the bag and publish every ros.live_every-th sample live."""
    domain = str(free_domain(*DOMAINS))  # the viewers are there before the run
    topics = ('/rths/exp/state', '/rths/npc/damping')
    viewers = {topic: subprocess.Popen([sys.executable, str(SUPPORT / 'replay_listener.py'),
                                        str(tmp_path / f'{i}.json'), '20', topic],
                                       env={**os.environ, 'ROS_DOMAIN_ID': domain}, stdout=subprocess.PIPE, text=True)
               for i, topic in enumerate(topics)}
    try:
        for viewer in viewers.values():
            assert viewer.stdout is not None and viewer.stdout.readline().strip() == 'ready'
        done = finish([*RTHS, 'run', '-s', 'npc', '-o', str(tmp_path / 'run'), '--domain-id', domain,
                       '--set', 'run.t_stop=3.0', '--set', 'ros.live_every=50'])  # long enough for discovery
        assert done.returncode == 0, done.stderr[-2000:]
        for viewer in viewers.values():
            viewer.wait(timeout=60)
    finally:
        for viewer in viewers.values():
            viewer.kill()
            viewer.wait()
    for i, topic in enumerate(topics):  # each viewer's twenty samples or more: every 50th exchange, in order
        stamps = [cdr.stamp_of(bytes.fromhex(r)) for r in json.loads((tmp_path / f'{i}.json').read_text())[topic]]
        assert len(stamps) >= 20 and all(s % (50 * 100_000) == 0 for s in stamps), topic
        assert stamps == sorted(set(stamps)), topic
    counts = {topic: len(raws) for topic, raws in messages(tmp_path / 'run' / 'bag').items()}
    assert set(counts.values()) == {30001}  # the bag: every sample of every topic


def test_a_stray_publisher_on_a_loop_topic_changes_nothing_and_is_reported(tmp_path, clean_machine):
    """Only the loop's own publishers: a second ip/command publisher's samples reach neither a model nor the bag."""
    out, engine = tmp_path / 'stray', tmp_path / 'sim'
    longer = ('--set', 'run.t_stop=3.0')  # the stray's samples come while it runs
    assert finish([*RTHS, 'sim', '-s', 'npc', '-o', str(engine), *longer]).returncode == 0
    proc = subprocess.Popen([*RTHS, 'run', '--scenario', 'npc', '--out', str(out), *longer],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=RUN_ENV)
    wait_until_running(out, proc)
    domain = domain_of(out)
    stray = subprocess.run([sys.executable, str(SUPPORT / 'stray_publisher.py'), '400'], cwd=ROOT, check=False,
                           env={**os.environ, 'ROS_DOMAIN_ID': domain}, capture_output=True, text=True, timeout=60)
    assert stray.returncode == 0 and stray.stdout.startswith('matched'), stray.stderr
    code, stderr = ended(proc)
    assert code == 0, stderr[-2000:]
    summary = summary_of(out)
    assert summary['status'] == 'finished'
    result = compare_bags(out, engine)
    assert result.identical, result.differences  # the made-up poses were used nowhere
    foreign = summary['extra']['foreign_publishers']
    for node in ('transfer_node', 'npc_node'):
        seen = foreign[node]['/rths/ip/command']
        assert 0 < seen['samples'] <= 400  # dropped, every one the node got (a reader drops those of a writer it
        # has not yet discovered: some of the first may never reach it)
        assert len(seen['publishers']) == 2 and '/rths/num_node' in seen['publishers']  # the stray's: maybe unnamed
    assert 'recorder' not in foreign  # none ran: each node journals what it publishes, no stray sample among them
    assert not processes_of(out)


def test_a_stray_publisher_there_at_the_start_is_refused_and_recorded_in_the_summary(tmp_path, clean_machine):
    """The refusal names the second publisher, and so does the summary's foreign_publishers (issue 25.7)."""
    out, domain = tmp_path / 'refused', str(free_domain(*DOMAINS))  # the stray is there before the run
    stray = subprocess.Popen([sys.executable, str(SUPPORT / 'stray_publisher.py'), '--hold'], cwd=ROOT,
                             env={**os.environ, 'ROS_DOMAIN_ID': domain}, stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True)
    try:
        assert stray.stdout is not None and stray.stdout.readline().strip() == 'up'
        done = finish([*RTHS, 'run', '-s', 'npc', '-o', str(out), '--domain-id', domain, *SHORT])
    finally:
        stray.communicate(timeout=60)  # its stdin closed: it ends by itself
    assert done.returncode != 0
    assert 'publishers of /rths/ip/command' in done.stderr
    foreign = summary_of(out)['extra']['foreign_publishers']
    assert foreign, 'the refusal is not in the summary'
    for seen in foreign.values():
        entry = seen['/rths/ip/command']
        assert entry['refused_at_start'] and len(entry['publishers']) == 2 and '/rths/num_node' in entry['publishers']
    assert not processes_of(out)


def test_a_driver_on_another_topic_is_named_with_the_topic_the_loop_waits_for(tmp_path, clean_machine):
    """A swapped-in driver publishing ip/actual_v2: the missing /rths/ip/actual, its node and the stray topic named."""
    out = tmp_path / 'v2'
    driver = f'{sys.executable} tests/support/plain_driver.py --actual-topic ip/actual_v2'
    done = finish(rths_run(out, 'npc', *SHORT, '--set', 'ros.startup_timeout=8', '--node', f'transfer_node={driver}'),
                  timeout=180)
    assert done.returncode != 0
    reason = summary_of(out)['reason']
    assert 'no publisher of /rths/ip/actual (the loop waits for it from transfer_node) appeared' in reason, reason
    assert 'a publisher of /rths/ip/actual_v2 (/rths/stewart_driver), which the loop does not use' in reason, reason
    assert 'did not connect to the loop' not in reason
    assert not processes_of(out)
