"""The Stewart driver's computation per exchange: IK, FK and the transforms, against the 100 µs target (30 µs goal).

The rig (the sim backend) runs the npc scenario's commands for --exchanges exchanges and records
what the driver receives; the driver's two per-exchange calls are then timed alone on those
measurements, each --repeat times, best run kept:

- setpoints: planar command → mount → IK → stroke check (`Driver.setpoints`);
- FK: Newton–Raphson of the measured legs from the last solution (`Kinematics.forward`);
- transforms: planar pose, tared wrench chain S → IP → W, leg forces (the rest of `Driver.interpret`);

and the same two calls of the compiled driver (`rths_stewart.driver_compiled.CompiledDriver`, what
stewart_driver runs).

It also says what the rig's twin costs per sample (it is the rig's physics, not the driver's).

Then, unless --no-loop, the lock-step loop with the driver (num_node, stewart_driver, npc_node: three
processes, `rths run --set run.rig=stewart`) against the four-node loop (num, transfer, exp, npc),
each over --loop-seconds of the scenario, in µs per exchange and in raw hops per exchange (the
raw one-way hop of bench/loop.py, measured in the same run). The rig's loop does more work per
exchange (its twin integrates the platform and the specimen, the driver IK and FK) and one hop
less per exchange (no transfer → exp hop).

With --baseline PATH (a checkout without a venv: `git worktree add --detach PATH REV`) it runs, in
turn, whole runs as a user types them, `rths run -s SCENARIO --rig stewart` and `rths run -s
SCENARIO` (sim backend, the whole t_stop), of the baseline and of this checkout, --runs rounds,
and prints each one's wall time, its loop's and the nodes' CPU, and the platform's run against
the Cartesian twin's (the issue's ratio), for both checkouts in the same minutes.

    .venv/bin/python bench/driver.py [--exchanges 4000] [--repeat 5] [--scenario npc] [--no-loop]
                                     [--loop-seconds 1.0] [--round-trips 2000] [--baseline PATH [--runs 1]]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import cast

from baseline import PACKAGES

from rths_common import config
from rths_common.params import Parameters
from rths_common.planar import Pose2
from rths_common.topics import IP_COMMAND
from rths_engine.engine import Simulation
from rths_stewart.backends.base import Measurement
from rths_stewart.backends.sim import SimBackend
from rths_stewart.rig import CompiledDriver, Driver, StewartRig

TARGET_US, GOAL_US = 100.0, 30.0
ROOT = Path(__file__).resolve().parents[1]
LOOP_DOMAIN = 232
"""bench/loop.py uses 230 and 231."""


def record(scenario: str, exchanges: int) -> tuple[Parameters, list[Measurement], list[tuple[float, float, float]],
                                                     float]:
    """The rig under the engine's commands: its measurements, the commands, the twin's time per sample (µs)."""
    params, _ = config.resolve(config.config_dir(), scenario, [], [])
    commands = [cast(Pose2, row[0]) for row in Simulation(params).run()][:exchanges]  # q_IP: a row's first entry
    rig = StewartRig(params, {IP_COMMAND.name: commands[0]}, SimBackend(params))
    measurements = [rig.measurement]
    twin_s = 0.0
    for j, q in enumerate(commands[:-1]):
        rig.outputs(j, {})
        setpoints = rig.driver.setpoints(q)
        start = time.perf_counter()
        rig.backend.write(j, 0, setpoints)
        twin_s += time.perf_counter() - start
        rig.measurement = rig.backend.read()
        measurements.append(rig.measurement)
    return params, measurements, commands, twin_s / ((len(commands) - 1) * params.run.exchange_every) * 1e6


def time_driver(params: Parameters, measurements: list[Measurement],
                commands: list[tuple[float, float, float]]) -> dict[str, list[float]]:
    """Per exchange µs of each part, for one pass over the recording with a fresh driver."""
    driver = Driver(params, commands[0])
    driver.take_tare(measurements[0])
    clock = time.perf_counter
    parts: dict[str, list[float]] = {'setpoints': [], 'FK': [], 'transforms': [], 'total': []}
    for m, q in zip(measurements, commands, strict=True):
        a = clock()
        driver.setpoints(q)
        b = clock()
        solution = driver.resolve(m)
        c = clock()
        driver.transform(m, solution)
        d = clock()
        parts['setpoints'].append((b - a) * 1e6)
        parts['FK'].append((c - b) * 1e6)
        parts['transforms'].append((d - c) * 1e6)
        parts['total'].append((d - a) * 1e6)
    return parts


def time_compiled(params: Parameters, measurements: list[Measurement],
                  commands: list[tuple[float, float, float]]) -> list[float]:
    """Per exchange µs of the compiled driver (`CompiledDriver`: setpoints, then FK and transforms), one pass."""
    driver = CompiledDriver(params, commands[0])
    driver.take_tare(measurements[0])
    clock = time.perf_counter
    total = []
    for m, q in zip(measurements, commands, strict=True):
        a = clock()
        driver.setpoints(q)
        driver.interpret(m)
        total.append((clock() - a) * 1e6)
    return total


def loop_us(scenario: str, seconds: float, rig: bool) -> tuple[float, int]:
    """µs per exchange of a distributed run's loop (its first sample to its last at the recorder), and exchanges."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'run'
        options = ['--set', f'run.t_stop={seconds}', *(['--set', 'run.rig=stewart'] if rig else [])]
        subprocess.run([sys.executable, '-m', 'rths_bringup', 'run', '-s', scenario, '-o', str(out), '--domain-id',
                        str(LOOP_DOMAIN), *options], cwd=ROOT, check=True, capture_output=True, timeout=1800)
        summary = json.loads((out / 'summary.json').read_text())
    assert summary['finished'], summary['reason']
    exchanges = int(summary['exchanges'])
    return float(summary['extra']['loop_wall_time_s']) / (exchanges - 1) * 1e6, exchanges


def raw_hop_us(round_trips: int) -> list[float]:
    """One-way hops (µs) of bench/loop.py's ping-pong (raw CDR, wait set: the loop's own path), placed freely."""
    spec = importlib.util.spec_from_file_location('bench_loop', ROOT / 'bench' / 'loop.py')
    assert spec is not None
    assert spec.loader is not None
    loop = importlib.util.module_from_spec(spec)  # bench/loop.py, a script beside this one
    spec.loader.exec_module(loop)
    return list(loop.raw_hop(round_trips))


def loops(scenario: str, seconds: float, round_trips: int) -> None:
    """The raw hop, then both loops, in this run."""
    hop = statistics.median(raw_hop_us(round_trips))
    four, n_four = loop_us(scenario, seconds, rig=False)
    three, n_three = loop_us(scenario, seconds, rig=True)
    print(f'raw one-way hop (bench/loop.py, median of {round_trips}): {hop:.1f} µs')
    print(f'{"loop":<44}{"exchanges":>10}{"µs/exchange":>13}{"hops/exchange":>15}')
    print(f'{"four nodes (num, transfer, exp, npc)":<44}{n_four:>10}{four:13.1f}{four / hop:15.2f}')
    print(f'{"three nodes (num, stewart_driver, npc)":<44}{n_three:>10}{three:13.1f}{three / hop:15.2f}')
    print(f'the driver\'s loop costs {three / four:.2f} of the four-node loop per exchange')


def whole_run(root: Path, scenario: str, rig: bool) -> dict[str, float]:
    """One `rths run` of the checkout ``root`` (its src/ first on the path of every process): times and CPU (s)."""
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(str(root / 'src' / p) for p in PACKAGES)}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'run'
        start = time.perf_counter()
        subprocess.run([sys.executable, '-m', 'rths_bringup', 'run', '-s', scenario, '-o', str(out),
                        *(['--rig', 'stewart'] if rig else [])], cwd=root, env=env, check=True, capture_output=True,
                       timeout=3600)
        wall = time.perf_counter() - start
        summary = json.loads((out / 'summary.json').read_text())
    assert summary['finished'], summary['reason']
    cpu = {node: seconds for node, seconds in summary['extra']['cpu_s'].items() if seconds is not None}
    rig_cpu = cpu['stewart_driver'] if rig else cpu['transfer_node'] + cpu['exp_node']
    timeline = summary['extra']['timeline_s']
    return {'wall': wall, 'connected': timeline['connected'], 'loop': float(summary['extra']['loop_wall_time_s']),
            'bag': timeline['bag_written'] - timeline['run_ended'], 'cpu': sum(cpu.values()), 'rig_cpu': rig_cpu,
            'rig_us': rig_cpu / int(summary['exchanges']) * 1e6}


def whole_runs(baseline: Path, scenario: str, rounds: int) -> None:
    """The platform's and the Cartesian run of the baseline and this checkout, alternately; medians and ratios."""
    runs: dict[tuple[str, bool], list[dict[str, float]]] = {}
    print(f'load average at the start: {" ".join(Path("/proc/loadavg").read_text().split()[:3])}')
    for _ in range(rounds):
        for label, root in (('baseline', baseline), ('this', ROOT)):
            for rig in (True, False):
                runs.setdefault((label, rig), []).append(whole_run(root, scenario, rig))
    print(f'whole runs of {scenario} (sim backend), median of {rounds}; s:')
    print(f'{"checkout":<10}{"run":<12}{"wall":>8}{"connected":>10}{"loop":>8}{"bag":>8}{"CPU":>8}{"rig CPU":>9}'
          f'{"µs/exch.":>10}')
    medians: dict[tuple[str, bool], dict[str, float]] = {}
    for (label, rig), values in runs.items():
        medians[label, rig] = m = {key: statistics.median(v[key] for v in values) for key in values[0]}
        print(f'{label:<10}{"platform" if rig else "Cartesian":<12}{m["wall"]:8.1f}{m["connected"]:10.2f}'
              f'{m["loop"]:8.1f}{m["bag"]:8.1f}{m["cpu"]:8.1f}{m["rig_cpu"]:9.1f}{m["rig_us"]:10.1f}')
    print('  (connected: the nodes up and connected, from the start; loop: first sample to last; bag: written after')
    print('   the nodes ended; CPU: the nodes\' and the recorder\'s where measured; rig CPU: stewart_driver, for the')
    print('   Cartesian run transfer_node + exp_node, the two it stands for; µs/exch.: rig CPU per exchange)')
    print(f'load average at the end: {" ".join(Path("/proc/loadavg").read_text().split()[:3])}')
    for label in ('baseline', 'this'):
        platform, cartesian = medians[label, True], medians[label, False]
        print(f'{label}: the platform\'s run {platform["wall"] / cartesian["wall"]:.2f}x the Cartesian run\'s wall '
              f'time (loop {platform["loop"] / cartesian["loop"]:.2f}x)')
    for label in ('baseline', 'this'):  # the least disturbed of each: other work on the machine only adds time
        best_platform = min(v['wall'] for v in runs[label, True])
        best_cartesian = min(v['wall'] for v in runs[label, False])
        print(f'{label}, fastest of {rounds}: the platform\'s run {best_platform:.1f} s against {best_cartesian:.1f} s '
              f'({best_platform / best_cartesian:.2f}x)')
    this, base = medians['this', True], medians['baseline', True]
    print(f'this against the baseline, the platform\'s run: wall {this["wall"] / base["wall"]:.2f}x, '
          f'stewart_driver CPU {this["rig_cpu"] / base["rig_cpu"]:.2f}x, connected {this["connected"]:.2f} s against '
          f'{base["connected"]:.2f} s')


def main() -> None:
    """Record, time, print."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--exchanges', type=int, default=4000)
    parser.add_argument('--repeat', type=int, default=5)
    parser.add_argument('--scenario', default='npc')
    parser.add_argument('--no-loop', action='store_true', help='only the driver\'s computation')
    parser.add_argument('--loop-seconds', type=float, default=1.0, help='simulated seconds of each loop')
    parser.add_argument('--round-trips', type=int, default=2000, help='of the raw hop\'s ping-pong')
    parser.add_argument('--baseline', type=Path, help='another checkout: whole runs of both, alternately')
    parser.add_argument('--runs', type=int, default=1, help='rounds of the whole runs (with --baseline)')
    args = parser.parse_args()
    if args.baseline is not None:
        whole_runs(args.baseline.resolve(), args.scenario, args.runs)
        return
    params, measurements, commands, twin_us = record(args.scenario, args.exchanges)
    best: dict[str, list[float]] | None = None
    for _ in range(args.repeat):
        parts = time_driver(params, measurements, commands)
        if best is None or statistics.median(parts['total']) < statistics.median(best['total']):
            best = parts
    assert best is not None
    print(f'driver per exchange over {len(commands)} exchanges of {args.scenario} (best of {args.repeat}), µs:')
    print(f'{"part":<12}{"median":>9}{"mean":>9}{"p99":>9}{"max":>9}')
    for name, values in best.items():
        ordered = sorted(values)
        print(f'{name:<12}{statistics.median(values):9.1f}{statistics.fmean(values):9.1f}'
              f'{ordered[int(0.99 * (len(ordered) - 1))]:9.1f}{ordered[-1]:9.1f}')
    total = statistics.median(best['total'])
    print(f'total median {total:.1f} µs: {total / TARGET_US:.2f} of the {TARGET_US:g} µs target, '
          f'{total / GOAL_US:.2f} of the {GOAL_US:g} µs goal')
    compiled = min((time_compiled(params, measurements, commands) for _ in range(args.repeat)), key=statistics.median)
    print(f'the compiled driver (what stewart_driver runs), total median {statistics.median(compiled):.1f} µs, '
          f'{total / statistics.median(compiled):.1f}x faster than the objects in this run')
    print(f"the rig's twin (sim backend, compiled; not the driver): {twin_us:.1f} µs per sample of ΔT")
    if not args.no_loop:
        loops(args.scenario, args.loop_seconds, args.round_trips)


if __name__ == '__main__':
    main()
