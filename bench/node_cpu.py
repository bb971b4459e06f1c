"""The Python work of each lock-step node per exchange, on canned inputs, against a baseline checkout.

On a machine where the four nodes and the recorder share two CPUs, the CPU per step decides the
loop's step (bench/loop.py); where CPUs are slower the per-sample Python work decides it. This
measures that work alone, free of the transport and of the machine's other load: each node's
own `LockstepNode` (its block, its encoders, journal and stamp checks, the exchange loop) runs
every exchange of a scenario on the inputs of the in-process engine's bag (which a distributed
run equals bit for bit), rclpy's take and publish replaced by a list at the handle. It prints
the main thread's CPU per exchange of each node, and checks every published and journaled
message against the bag, byte for byte. With ``--baseline DIR`` the other checkout's nodes
run on the same inputs, alternating with this one's, ``--rounds`` times (the minimum is
printed: the least disturbed).

Also `ProcessCpu`: the CPU of each process of a run, from /proc/PID/stat (bench/loop.py).

    .venv/bin/python bench/node_cpu.py [--scenario npc] [--rounds 3] [--baseline DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('rths_common', 'rths_num', 'rths_safety', 'rths_transfer', 'rths_exp', 'rths_npc', 'rths_comp',
            'rths_stewart', 'rths_engine', 'rths_analysis', 'rths_bringup')
NODES = {'num_node': ('num', 'rths_num.block', 'NumBlock'),
         'transfer_node': ('transfer', 'rths_transfer.block', 'TransferBlock'),
         'exp_node': ('exp', 'rths_exp.block', 'ExpBlock'), 'npc_node': ('npc', 'rths_npc.block', 'NpcBlock')}
"""Each node of the Cartesian loop: its block and the block's model."""
CANNED_DOMAIN = 232
"""The nodes never connect to anyone; their participants still need a domain of their own."""
PROCESSES = ('num_node', 'transfer_node', 'exp_node', 'npc_node', 'recorder')
"""The processes of a run, as their command lines name them (the module of each node, the recorder's)."""
CPU_SAMPLE_S = 0.02


class ProcessCpu:
    """CPU time of each process of a run (/proc/PID/stat: user + system, every thread), sampled in a thread.

    Unlike /proc/stat's busy time it counts only the run's processes, so it holds on a machine
    other work shares.
    """

    def __init__(self, root_pid: int) -> None:
        self.root_pid = root_pid
        self.samples: list[tuple[float, dict[str, float]]] = []
        self._stop = threading.Event()
        self._tick = os.sysconf('SC_CLK_TCK')
        self._names: dict[int, str] = {}
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _descendants(self) -> list[int]:
        children: dict[int, list[int]] = {}
        for entry in os.scandir('/proc'):
            if entry.name.isdigit():
                with contextlib.suppress(OSError, IndexError, ValueError):
                    stat = Path(entry.path, 'stat').read_text().rsplit(')', 1)[1].split()
                    children.setdefault(int(stat[1]), []).append(int(entry.name))
        found, todo = [], [self.root_pid]
        while todo:
            pid = todo.pop()
            found.append(pid)
            todo.extend(children.get(pid, []))
        return found

    def _name(self, pid: int) -> str | None:
        if pid not in self._names:
            with contextlib.suppress(OSError):
                line = Path(f'/proc/{pid}/cmdline').read_bytes().replace(b'\0', b' ').decode(errors='replace')
                self._names[pid] = next((name for name in PROCESSES if name in line), '')
        return self._names.get(pid) or None

    def _run(self) -> None:
        pids: list[int] = []
        last_scan = 0.0
        while not self._stop.is_set():
            now = time.time()
            if now - last_scan > 0.5:  # the processes start and end now and then: look for them twice a second
                pids, last_scan = self._descendants(), now
                # a child caught between fork and exec still has its parent's command line: ask again
                self._names = {pid: name for pid, name in self._names.items() if name}
            cpu: dict[str, float] = {}
            for pid in pids:
                name = self._name(pid)
                if name is None:
                    continue
                with contextlib.suppress(OSError, IndexError, ValueError):
                    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
                    cpu[name] = cpu.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / self._tick
            self.samples.append((now, cpu))
            self._stop.wait(CPU_SAMPLE_S)

    def start(self) -> None:
        """Sample until `stop`."""
        self._thread.start()

    def stop(self) -> None:
        """The last sample taken."""
        self._stop.set()
        self._thread.join()

    def between(self, start: float, end: float) -> dict[str, float]:
        """CPU seconds of each process from ``start`` to ``end`` (seconds since the epoch), to the nearest samples."""
        def at(when: float) -> dict[str, float]:
            return min(self.samples, key=lambda sample: abs(sample[0] - when))[1]

        first, last = at(start), at(end)
        return {name: last[name] - first.get(name, 0.0) for name in PROCESSES if name in last}


class _Canned:
    """A subscription's handle that gives the bag's messages of its topic in order, then nothing."""

    def __init__(self, messages: list[bytes]) -> None:
        self.messages, self.taken = messages, 0

    def take_message(self, _cls: object, _raw: bool) -> tuple[bytes, dict[str, int]] | None:
        i = self.taken
        if i >= len(self.messages):
            return None
        self.taken = i + 1
        return self.messages[i], {'publication_sequence_number': i + 1}


def canned(run: Path, name: str) -> dict[str, Any]:
    """One node's loop on the bag's inputs, in this process: CPU per exchange, and whether its bytes are the bag's."""
    from rths_analysis.bag import read_raw  # noqa: PLC0415 - the checkout's own, from the child's path
    from rths_analysis.journal import read_journal  # noqa: PLC0415
    from rths_common.lockstep import LockstepNode  # noqa: PLC0415
    from rths_common.session import JOURNAL_DIR_ENV  # noqa: PLC0415

    block, module, cls = NODES[name]
    factory = getattr(importlib.import_module(module), cls)
    raws, _, _ = read_raw(run / 'bag', [], None)
    journals = Path(tempfile.mkdtemp(prefix='rths-node-cpu-'))
    os.environ[JOURNAL_DIR_ENV] = str(journals)  # as under the launcher: record-only topics into the journal
    built = [0.0]

    def timed(params: Any, start: Any) -> Any:  # noqa: ANN401 - the block's model
        before = time.thread_time()
        model = factory(params, start)
        built[0] += time.thread_time() - before  # building the model (exp_node imports scipy) is not the loop
        return model

    node = LockstepNode(name, block, timed, [name, '--ros-args', '--params-file', str(run / 'params.yaml'),
                                             '-r', '__ns:=/rths'])
    for topic, entry in node._inputs.items():
        handle = _Canned([bytes(m) for m in raws[node.node.resolve_topic_name(topic)]])
        entry.raw._handle = handle
        if hasattr(entry.raw, 'take_serialized'):  # a checkout whose inputs take through it
            entry.raw.take_serialized = handle.take_message
    published: dict[str, list[bytes]] = {topic: [] for topic in node._outputs}
    for topic, output in node._outputs.items():
        output.publish = published[topic].append
    node.loop_started = time.monotonic()
    before = time.thread_time()
    node._loop()
    node.flush()
    cpu = time.thread_time() - before - built[0]
    same = all(messages == [bytes(m) for m in raws[node.node.resolve_topic_name(topic)]]
               for topic, messages in published.items() if topic not in node._batched)
    if node._journal is not None:
        node._journal.close()
        journaled: dict[str, list[bytes]] = {}
        for topic, _, data in read_journal(journals / f'{name}.journal')[1]:
            journaled.setdefault(topic, []).append(bytes(data))
        same = same and all(messages == [bytes(m) for m in raws[node.node.resolve_topic_name(topic)]]
                            for topic, messages in journaled.items())
    return {'us_per_exchange': cpu / node.exchanges * 1e6, 'same_bytes': same}


def child(root: Path, run: Path, name: str) -> dict[str, Any]:
    """`canned` in a process of its own that imports the checkout ``root``'s packages."""
    env = {**os.environ, 'ROS_DOMAIN_ID': str(CANNED_DOMAIN), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
           'PYTHONPATH': os.pathsep.join(str(root / 'src' / p) for p in PACKAGES)}
    done = subprocess.run([sys.executable, __file__, '--child', name, str(run)], env=env, capture_output=True,
                          text=True, timeout=900, check=True)
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


def main() -> None:
    """Per node, the CPU of its Python path per exchange (this checkout's, and the baseline's), bytes checked."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--scenario', default='npc')
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--baseline', type=Path, help='another checkout whose nodes run on the same inputs')
    parser.add_argument('--child', nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        result = canned(Path(args.child[1]), args.child[0])
        print(json.dumps(result), flush=True)
        os._exit(0)  # the node's participant need not be torn down
    roots = {'this': ROOT, **({'baseline': args.baseline.resolve()} if args.baseline else {})}
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / args.scenario
        subprocess.run([sys.executable, '-m', 'rths_bringup', 'sim', '-s', args.scenario, '-o', str(run)], cwd=ROOT,
                       check=True, capture_output=True, timeout=900)
        best: dict[tuple[str, str], float] = {}
        for _ in range(args.rounds):
            for name in NODES:
                for label, root in roots.items():
                    result = child(root, run, name)
                    if not result['same_bytes']:
                        raise SystemExit(f'{label} {name}: its messages differ from the bag')
                    key = (label, name)
                    best[key] = min(best.get(key, float('inf')), result['us_per_exchange'])
    print(f'Python work per exchange of each node on canned inputs (main thread CPU, the least of {args.rounds} '
          f'rounds); every message equal to the bag\'s')
    for label in roots:
        line = ', '.join(f'{name} {best[(label, name)]:.2f} us' for name in NODES)
        print(f'  {label}: {line}; all four {sum(best[(label, n)] for n in NODES):.2f} us')
    if 'baseline' in roots:
        ratio = sum(best[('this', n)] for n in NODES) / sum(best[('baseline', n)] for n in NODES)
        print(f'  this / baseline = {ratio:.3f}')


if __name__ == '__main__':
    main()
