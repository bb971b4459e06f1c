"""Distributed loop speed against rclpy's raw hop latency, measured in one run on this machine.

1. The raw one-way hop: two processes ping-pong a PoseStamped, serialised (struct-packed CDR,
   raw subscriptions, a hand-built wait set: the fastest rclpy path, the one the loop uses),
   with the loop's QoS; one-way = round trip / 2, median over --round-trips. Measured three
   ways, because on this virtual machine a wake-up across CPUs costs about twice one on the
   same CPU: placed by the scheduler (the headline figure), both processes on one CPU, and one
   on each CPU. For comparison also the plain rclpy hop: PoseStamped messages, a subscription
   callback and `rclpy.spin_once`, as a ROS user would write it.
2. The npc scenario through the four node processes with its recording (`rths run`: each node
   journals its outputs; a checkout before that had a recorder take the loop topics): wall time
   per simulated step over the loop's window in the summary (the nodes' first sample to their
   last, or a recorder's first message to its last; start-up and teardown excluded; they are
   printed too), and the CPU seconds of the run's whole process tree (start-up, bag and teardown
   included: getrusage of the reaped children).
3. The same loop started without the launcher's watching (the four nodes placed and scheduled as
   `rths run` does, `ros.wait_for_recorder` false), timed by num_node: what the launcher and any
   recording cost per step.
4. During both loops, how busy the CPUs were (/proc/stat, sampled every 20 ms): the CPU time the
   processes need per step, and the bound it puts on the step however they are scheduled, CPU time
   per step / number of CPUs. Where that bound is above 2 raw hops, no placement meets the target.

Targets: real-time factor >= 0.25, a step costing at most 2 raw hops (3 plain rclpy hops); goal:
real time. With ``--baseline DIR`` (another checkout, e.g. ``git worktree add /tmp/before REV``)
that checkout's recorded loop is measured right after this one's in the same run (right before it in every
second run), and the CPU per step of each process of both (/proc/PID/stat, bench/node_cpu.py).
The step is set against both hops: the raw-CDR wait-set hop (the loop's own path: the stricter
measure) and the plain rclpy hop; the real-time factor is printed for the loop and for the whole
run (start-up, writing the bag from the recorder's journal and teardown included).

    .venv/bin/python bench/loop.py [--round-trips 3000] [--scenario npc] [--runs 5] [--baseline DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from node_cpu import ProcessCpu  # bench/node_cpu.py, beside this script

ROOT = Path(__file__).resolve().parents[1]
PAIR_DOMAIN = 231
LOOP_DOMAIN = 230
END = 999_999_999
"""The stamp (ns) that ends a ping-pong."""
RESEND_S = 1.0
PEER_ACK_S = 10.0
"""How long a peer waits for the other to acknowledge its last samples."""
CPU_SAMPLE_S = 0.02


class CpuSampler:
    """Busy CPU time of the CPUs this process may use, sampled from /proc/stat in a thread."""

    def __init__(self, cpus: list[int]) -> None:
        self.names = {f'cpu{cpu}' for cpu in cpus}
        self.samples: list[tuple[float, float]] = []
        """(seconds since the epoch, busy CPU-seconds since boot summed over the CPUs)."""
        self._stop = threading.Event()
        self._tick = os.sysconf('SC_CLK_TCK')

    def _busy(self) -> float:
        busy = 0
        with open('/proc/stat', encoding='ascii') as stat:
            for line in stat:
                name, *fields = line.split()
                if name in self.names:  # user nice system idle iowait irq softirq (steal: the host's)
                    user, nice, system, _idle, _iowait, irq, softirq = (int(v) for v in fields[:7])
                    busy += user + nice + system + irq + softirq
        return busy / self._tick

    def _run(self) -> None:
        while not self._stop.is_set():
            self.samples.append((time.time(), self._busy()))
            self._stop.wait(CPU_SAMPLE_S)

    @contextlib.contextmanager
    def running(self) -> Iterator[CpuSampler]:
        """Sample while the block runs."""
        thread = threading.Thread(target=self._run, daemon=True)
        thread.start()
        try:
            yield self
        finally:
            self._stop.set()
            thread.join()

    def busy_between(self, start: float, end: float) -> float:
        """Busy CPU-seconds from ``start`` to ``end`` (seconds since the epoch), to the nearest samples."""
        def at(when: float) -> float:
            return min(self.samples, key=lambda sample: abs(sample[0] - when))[1]

        return at(end) - at(start)


def peer(role: str, round_trips: int, plain: bool) -> None:
    """One side of the ping-pong (run in its own process); ``plain``: messages and spin_once instead of raw CDR."""
    import rclpy  # noqa: PLC0415 - only in the peer processes
    from geometry_msgs.msg import PoseStamped  # noqa: PLC0415
    from rclpy.duration import Duration  # noqa: PLC0415
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy  # noqa: PLC0415
    from rclpy.node import Node  # noqa: PLC0415
    from rclpy.signals import SignalHandlerOptions  # noqa: PLC0415

    from rths_common import cdr  # noqa: PLC0415
    from rths_common.ros import LOOP_QOS, prepare_environment, shut_down  # noqa: PLC0415

    prepare_environment()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node(f'bench_{role}')
    out_topic, in_topic = ('ping', 'pong') if role == 'ping' else ('pong', 'ping')
    pub = node.create_publisher(PoseStamped, out_topic, LOOP_QOS)
    arrived: list[int] = []

    def on_message(message: PoseStamped) -> None:  # only with plain: raw samples are taken from the wait set
        arrived.append(message.header.stamp.nanosec)

    sub = node.create_subscription(PoseStamped, in_topic, on_message, LOOP_QOS, raw=not plain)
    ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
    layout = cdr.StampedLayout('world', 7)
    while pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1:
        time.sleep(0.01)
    time.sleep(0.5)

    def receive(timeout_s: float) -> int | None:
        """The stamp of the next message, or None if none came within ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if plain:
                rclpy.spin_once(node, timeout_sec=max(deadline - time.monotonic(), 0.0))
                if arrived:
                    return arrived.pop(0)
                continue
            taken = sub.handle.take_message(PoseStamped, True)
            if taken is not None:
                return cdr.stamp_of(taken[0])
            ws.clear_entities()
            ws.add_subscription(sub.handle)
            ws.wait(max(int((deadline - time.monotonic()) * 1e9), 0))
        return None

    def send(k: int) -> None:
        if plain:
            message = PoseStamped()
            message.header.stamp.nanosec, message.header.frame_id = k, 'world'
            pub.publish(message)
        else:
            pub.handle.publish_raw(layout.encode(k, (0.0,) * 7))

    if role == 'pong':
        while (k := receive(600.0)) not in (END, None):
            send(k)
    else:
        warm, times = 200, []
        for i in range(warm + round_trips):
            start = time.perf_counter_ns()
            send(i)
            lost = False
            while (k := receive(RESEND_S)) != i:
                if k is None:  # Fast DDS lost a sample at start-up here at times: ask again, do not time it
                    send(i)
                    lost = True
            if i >= warm and not lost:
                times.append(time.perf_counter_ns() - start)
        send(END)
        print(json.dumps({'hop_us': [t / 2e3 for t in times]}), flush=True)
    pub.wait_for_all_acked(Duration(seconds=PEER_ACK_S))
    shut_down(node, 0)  # the figures are out: a teardown that hangs in Fast DDS must not hold the benchmark


def raw_hop(round_trips: int, cpus: tuple[int, int] | None = None, plain: bool = False) -> list[float]:
    """One-way hop latencies (µs) of the ping-pong; ``cpus``: the CPU of the ping and of the pong."""
    env = {**os.environ, 'ROS_DOMAIN_ID': str(PAIR_DOMAIN), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}

    def command(role: str) -> list[str]:
        taskset = ['taskset', '-c', str(cpus[role == 'pong'])] if cpus else []
        return [*taskset, sys.executable, __file__, '--peer', role, '--round-trips', str(round_trips),
                *(['--plain'] if plain else [])]

    pong = subprocess.Popen(command('pong'), env=env)
    try:
        ping = subprocess.run(command('ping'), env=env, capture_output=True, text=True, timeout=600, check=True)
        with contextlib.suppress(subprocess.TimeoutExpired):  # the ping has its figures; a stuck pong is killed
            pong.wait(timeout=60)
    finally:
        if pong.poll() is None:
            pong.kill()
            pong.wait()
    return list(json.loads(ping.stdout.strip().splitlines()[-1])['hop_us'])


PACKAGES = ('rths_common', 'rths_num', 'rths_safety', 'rths_transfer', 'rths_exp', 'rths_npc', 'rths_comp',
            'rths_stewart', 'rths_engine', 'rths_analysis', 'rths_bringup')


def loop(scenario: str, root: Path = ROOT) -> dict[str, float]:
    """The distributed run's figures from its summary; ``root``, another checkout, runs that one's loop."""
    env = dict(os.environ)
    if root != ROOT:  # its packages ahead of this checkout's, in every process of the run
        env['PYTHONPATH'] = os.pathsep.join(str(root / 'src' / p) for p in PACKAGES)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / scenario
        run = subprocess.Popen([sys.executable, '-m', 'rths_bringup', 'run', '-s', scenario, '-o', str(out),
                                '--domain-id', str(LOOP_DOMAIN)], cwd=root, env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True)
        processes = ProcessCpu(run.pid)
        processes.start()
        reaped = resource.getrusage(resource.RUSAGE_CHILDREN)
        try:
            _, stderr = run.communicate(timeout=1800)
        finally:
            processes.stop()
        tree = resource.getrusage(resource.RUSAGE_CHILDREN)  # rths and every process it started and reaped
        tree_cpu_s = tree.ru_utime + tree.ru_stime - reaped.ru_utime - reaped.ru_stime
        if run.returncode:
            raise RuntimeError(f'rths run -s {scenario} failed ({run.returncode}): {stderr[-2000:]}')
        summary = json.loads((out / 'summary.json').read_text())
    assert summary['finished'], summary['reason']
    steps = summary['samples'] - 1
    first, last = summary['extra']['loop_window_epoch_s']
    per_process = processes.between(first, last)
    return {'steps': steps, 'loop_s': summary['extra']['loop_wall_time_s'], 'run_s': summary['wall_time_s'],
            'simulated_s': steps * 1e-4, 'cpu_s': sum(v for v in summary['extra']['cpu_s'].values() if v),
            'loop_from': first, 'loop_to': last, 'tree_cpu_s': tree_cpu_s,
            **{f'cpu {name}': cpu / steps * 1e6 for name, cpu in per_process.items()},
            **{f'timeline {phase}': at for phase, at in summary['extra']['timeline_s'].items()}}


def unrecorded_loop(scenario: str) -> tuple[float, float]:
    """Seconds of num_node's loop (first sample to last acknowledged) with no recorder in the graph, and its end.

    The end is in seconds since the epoch.
    """
    from rths_bringup.domains import domain  # noqa: PLC0415
    from rths_bringup.launcher import graph_for  # noqa: PLC0415
    from rths_bringup.placement import NODES  # noqa: PLC0415
    from rths_bringup.processes import node_command  # noqa: PLC0415
    from rths_bringup.shm import clean_shared_memory  # noqa: PLC0415
    from rths_common import config  # noqa: PLC0415 - not needed by the peers
    from rths_common.paramfiles import to_yaml  # noqa: PLC0415

    params, _ = config.resolve(ROOT / 'config', scenario, [], ['ros.wait_for_recorder=false'])
    with tempfile.TemporaryDirectory() as tmp, domain(None) as domain_id:
        out = Path(tmp)
        graph = graph_for(out, domain_id, '/rths', params.ros.pin_cpus, time.perf_counter())
        (out / 'params.yaml').write_text(to_yaml(params), encoding='utf-8')
        try:
            for name, module in NODES.items():
                graph.start(name, node_command(name, module, out / 'params.yaml', '/rths', {}), policy='batch')
            for child in graph.children.values():
                child.proc.wait(timeout=1800)
        finally:
            graph.stop(list(NODES))
            clean_shared_memory(graph.env)
        status = graph.status('num_node')
    if status is None or status['status'] != 'finished':
        raise RuntimeError(f'the unrecorded loop did not finish: {status}')
    return float(status['loop_s']), float(status['loop_ended_at'])


def measure(round_trips: int, scenario: str, baseline: Path | None = None,
            baseline_first: bool = False) -> dict[str, float]:
    """One run of every figure, in this order: the hops, the recorded loop, the loop without a recorder.

    With a ``baseline`` checkout, its recorded loop too, right after this checkout's (``baseline_first``: right
    before it: alternated over the runs, so that neither checkout always has the machine as the other left it).
    """
    hops = raw_hop(round_trips)
    cpus = sorted(os.sched_getaffinity(0))
    placed = {'one CPU': (cpus[0], cpus[0]), 'two CPUs': (cpus[0], cpus[-1])} if len(cpus) > 1 else {}
    figures = {'hop_us': statistics.median(hops), 'hop_mean_us': statistics.mean(hops),
               'hop_p90_us': sorted(hops)[int(0.9 * len(hops))], 'round_trips': len(hops)}
    figures |= {f'hop {name}': statistics.median(raw_hop(round_trips, pair)) for name, pair in placed.items()}
    figures['plain_hop_us'] = statistics.median(raw_hop(round_trips, plain=True))
    before = loop(scenario, baseline) if baseline is not None and baseline_first else None
    with CpuSampler(cpus).running() as sampler:
        recorded = loop(scenario)
        unrecorded_s, unrecorded_end = unrecorded_loop(scenario)
    figures |= recorded
    steps = recorded['steps']
    figures['step_us'] = recorded['loop_s'] / steps * 1e6
    figures['unrecorded_us'] = unrecorded_s / steps * 1e6
    figures['cpus'] = len(cpus)
    figures['cpu_step_us'] = sampler.busy_between(recorded['loop_from'], recorded['loop_to']) / steps * 1e6
    unrecorded_busy = sampler.busy_between(unrecorded_end - unrecorded_s, unrecorded_end)
    figures['unrecorded_cpu_step_us'] = unrecorded_busy / steps * 1e6
    figures['rtf_loop'] = recorded['simulated_s'] / recorded['loop_s']
    figures['rtf_run'] = recorded['simulated_s'] / recorded['run_s']
    if baseline is not None:
        before = before or loop(scenario, baseline)
        figures['baseline_first'] = float(baseline_first)
        figures['baseline_step_us'] = before['loop_s'] / before['steps'] * 1e6
        figures |= {f'baseline {key}': value for key, value in before.items() if key.startswith('cpu ')}
        figures['baseline_tree_cpu_s'] = before['tree_cpu_s']
    return figures


def report(f: dict[str, float], scenario: str) -> None:
    """The figures of one run."""
    hop, step, plain = f['hop_us'], f['step_us'], f['plain_hop_us']
    pinned = {key.removeprefix('hop '): value for key, value in f.items() if key.startswith('hop ')}
    print(f'raw one-way hop (rclpy, raw CDR, wait set): median {hop:.1f} us, mean {f["hop_mean_us"]:.1f} us, '
          f'p90 {f["hop_p90_us"]:.1f} us over {f["round_trips"]:.0f} round trips')
    for name, median in pinned.items():
        print(f'raw one-way hop, both processes pinned to {name}: median {median:.1f} us')
    print(f'plain rclpy one-way hop (PoseStamped messages, callback, spin_once): median {plain:.1f} us')
    print(f'distributed {scenario} loop with recording: {f["steps"]:.0f} steps in {f["loop_s"]:.2f} s '
          f'= {step:.1f} us per step ({f["run_s"]:.2f} s with start-up and teardown); '
          f'CPU of the nodes (and any recorder) {f["cpu_s"]:.1f} s; of the whole process tree '
          f'{f["tree_cpu_s"]:.1f} s')
    phases = ', '.join(f'{key.removeprefix("timeline ")} {value:.2f} s' for key, value in f.items()
                       if key.startswith('timeline '))
    print(f'  the whole run, seconds from its start: {phases}')
    print(f'the same loop without a recorder: {f["unrecorded_us"]:.1f} us per step = {f["unrecorded_us"] / hop:.2f} '
          f'raw hops (recording costs {step - f["unrecorded_us"]:.1f} us per step)')
    for label, cpu_key, step_key in (('with recording', 'cpu_step_us', 'step_us'),
                                     ('without a recorder', 'unrecorded_cpu_step_us', 'unrecorded_us')):
        bound = f[cpu_key] / f['cpus']
        print(f'CPU busy {label}: {f[cpu_key]:.1f} us per step over {f["cpus"]:.0f} CPUs '
              f'({100 * bound / f[step_key]:.0f} % busy); bound on the step however scheduled: '
              f'{bound:.1f} us = {bound / hop:.2f} raw hops')
    print(f'step / raw hop = {step / hop:.2f} hops (target <= 2: {verdict(step <= 2 * hop)})'
          + ''.join(f'; {step / median:.2f} hops of the hop on {name}' for name, median in pinned.items()))
    print(f'step / plain rclpy hop = {step / plain:.2f} hops (target <= 3: {verdict(step <= 3 * plain)})')
    print('CPU per step of each process over the recorded loop (/proc/PID/stat): '
          + process_cpu(f, 'cpu '))
    if 'baseline_step_us' in f:
        before = f['baseline_step_us']
        when = 'right before' if f.get('baseline_first') else 'right after'
        print(f'the baseline checkout\'s loop with recording, {when}: {before:.1f} us per step = '
              f'{before / hop:.2f} raw hops; this one / baseline = {step / before:.3f}')
        print('  its CPU per step of each process: ' + process_cpu(f, 'baseline cpu '))
        mine, theirs = all_cpu(f, 'cpu '), all_cpu(f, 'baseline cpu ')
        print(f'CPU per step of every process over the loop: this one {mine:.1f} us = {mine / hop:.2f} raw hops, '
              f'baseline {theirs:.1f} us = {theirs / hop:.2f} raw hops; this one / baseline = {mine / theirs:.3f}')
        tree, tree_before = f['tree_cpu_s'], f['baseline_tree_cpu_s']
        print(f'CPU of the whole run\'s process tree: this one {tree:.1f} s, baseline {tree_before:.1f} s; '
              f'this one / baseline = {tree / tree_before:.3f}')
    print(f'real-time factor: loop {f["rtf_loop"]:.3f} (target >= 0.25: {verdict(f["rtf_loop"] >= 0.25)}), whole '
          f'run {f["rtf_run"]:.3f} with start-up, writing the bag and teardown ({verdict(f["rtf_run"] >= 0.25)}); '
          f'goal 1.0')


def all_cpu(f: dict[str, float], prefix: str) -> float:
    """The CPU per step of every process, of the figures whose keys start with ``prefix``."""
    return sum(value for key, value in f.items() if key.startswith(prefix))


def process_cpu(f: dict[str, float], prefix: str) -> str:
    """'num_node 40.1 us, ..., all five 190.2 us' of the figures whose keys start with ``prefix``."""
    cpu = {key.removeprefix(prefix): value for key, value in f.items() if key.startswith(prefix)}
    return ', '.join(f'{name} {value:.1f} us' for name, value in cpu.items()) + f'; all {sum(cpu.values()):.1f} us'


def summarise(runs: list[dict[str, float]]) -> None:
    """Medians over the runs, and in how many runs each target was met (this machine's speed drifts)."""
    def median(key: str) -> float:
        return statistics.median(run[key] for run in runs)

    def met(ok: list[bool]) -> str:
        return f'met in {sum(ok)} of {len(ok)} runs'

    raw_hops = [run['step_us'] / run['hop_us'] for run in runs]
    plain_hops = [run['step_us'] / run['plain_hop_us'] for run in runs]
    print(f'\nover {len(runs)} runs (medians): raw hop {median("hop_us"):.1f} us, plain rclpy hop '
          f'{median("plain_hop_us"):.1f} us, step {median("step_us"):.1f} us, without a recorder '
          f'{median("unrecorded_us"):.1f} us')
    print(f'step / raw hop: median {statistics.median(raw_hops):.2f} (<= 2 {met([h <= 2 for h in raw_hops])}); '
          f'step / plain rclpy hop: median {statistics.median(plain_hops):.2f} ({met([h <= 3 for h in plain_hops])})')
    bounds = [run['cpu_step_us'] / run['cpus'] / run['hop_us'] for run in runs]
    print(f'CPU bound on the step with recording: median {statistics.median(bounds):.2f} raw hops '
          f'(above 2 in {sum(b > 2 for b in bounds)} of {len(bounds)} runs), CPU per step median '
          f'{median("cpu_step_us"):.1f} us, without a recorder {median("unrecorded_cpu_step_us"):.1f} us')
    if all('baseline_step_us' in run for run in runs):
        ratios = [run['step_us'] / run['baseline_step_us'] for run in runs]
        print(f'this one / baseline (recorded loop, one right after the other): median {statistics.median(ratios):.3f} '
              f'(runs: {", ".join(f"{r:.3f}" for r in ratios)}); baseline step median '
              f'{median("baseline_step_us"):.1f} us = {median("baseline_step_us") / median("hop_us"):.2f} raw hops')
        for prefix, label in (('cpu ', 'this one'), ('baseline cpu ', 'baseline')):
            keys = [key for key in runs[0] if key.startswith(prefix)]
            print(f'CPU per step, {label} (medians): ' + process_cpu({key: median(key) for key in keys}, prefix))
    print(f'real-time factor: loop median {median("rtf_loop"):.3f} ({met([r["rtf_loop"] >= 0.25 for r in runs])}), '
          f'whole run median {median("rtf_run"):.3f} ({met([r["rtf_run"] >= 0.25 for r in runs])})')


def main() -> None:
    """Print the hop, the step, their ratio and the real-time factors, per run and over the runs."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--round-trips', type=int, default=3000)
    parser.add_argument('--scenario', default='npc')
    parser.add_argument('--runs', type=int, default=1, help='repeat every measurement; medians at the end')
    parser.add_argument('--baseline', type=Path, help='another checkout whose recorded loop is measured beside')
    parser.add_argument('--peer', choices=['ping', 'pong'], help=argparse.SUPPRESS)
    parser.add_argument('--plain', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.peer:
        peer(args.peer, args.round_trips, args.plain)
        return
    if args.runs < 1:
        parser.error(f'--runs {args.runs}: must be at least 1')
    runs = []
    for i in range(args.runs):
        if args.runs > 1:
            print(f'run {i + 1} of {args.runs}', flush=True)
        runs.append(measure(args.round_trips, args.scenario, args.baseline.resolve() if args.baseline else None,
                            baseline_first=bool(i % 2)))
        report(runs[-1], args.scenario)
    if len(runs) > 1:
        summarise(runs)


def verdict(met: bool) -> str:
    """How a figure stands against its target."""
    return 'met' if met else 'NOT met'


if __name__ == '__main__':
    main()
