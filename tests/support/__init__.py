"""What the tests share besides fixtures: the workspace's paths, the study's scenarios, parameters of a scenario."""

from __future__ import annotations

import itertools
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from rosbags.rosbag2 import Reader

from rths_common import config
from rths_common.params import Parameters

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / 'config'
SUPPORT = Path(__file__).resolve().parent
"""The folder of the tests' own executables (faulty nodes, a plain driver, a replay listener)."""
STUDY = ('reference', 'no_npc', 'npc', 'high_damping', 'high_damping_reference')


def scenario(name: str | None, *overrides: str) -> Parameters:
    """Parameters of paper.yaml, a scenario overlay and overrides."""
    params, _ = config.resolve(CONFIG, name, [], list(overrides))
    return params


def messages(path: Path) -> dict[str, list[bytes]]:
    """Every serialised message of a bag (a run folder or its bag/ folder), per topic, in time order (as rosbags'
    Reader gives them).

    Read by the bench's own reader (`rths_analysis.bag.read_raw`, a fifth of rosbags' CPU; held to the
    record-by-record walk by tests/rths_analysis/test_bag_read.py), which gives them in the file's order: the
    same where each topic's stamps never go back, as in a run's bag. A bag with a message out of time order
    (a node that sent one) or a message without a stamp is read by rosbags' Reader.
    """
    from rths_analysis.bag import read_raw
    from rths_common.cdr import stamp_of

    bag = path / 'bag' if (path / 'bag').is_dir() else path
    raws, _, _ = read_raw(bag, [], None)
    out = {topic: [bytes(raw) for raw in found] for topic, found in raws.items()}
    try:
        in_order = all(all(a <= b for a, b in itertools.pairwise(map(stamp_of, found))) for found in out.values())
    except Exception:  # noqa: BLE001 - not a stamped message: rosbags knows its type
        in_order = False
    if in_order:
        return out
    with Reader(bag) as reader:
        out = {c.topic: [] for c in reader.connections}
        for conn, _, raw in reader.messages():
            out[conn.topic].append(bytes(raw))
    return out


@contextmanager
def rig_emulator(name: str = 'npc', *options: str, once: bool = True) -> Iterator[tuple[subprocess.Popen[str], str]]:
    """A rig_emulator process (``--once`` unless ``once`` is false) on paper.yaml and a scenario's overlay with
    ``options`` (``--set K=V``, ``--mode paced``, ``--realtime``); the process and its ``udp://HOST:PORT``. Killed on
    leaving."""
    args = [sys.executable, '-m', 'rths_stewart.rig_emulator', '--params-file', str(CONFIG / 'paper.yaml'),
            '--params-file', str(CONFIG / 'scenarios' / f'{name}.yaml'), *(('--once',) if once else ()), *options]
    process = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert process.stdout is not None
        line = process.stdout.readline()
        if not line.startswith('rig_emulator listening on udp://'):
            process.kill()
            raise AssertionError(line + process.communicate()[1])
        yield process, line.split()[3]
    finally:
        process.kill()
        process.wait(timeout=10)
        for stream in (process.stdout, process.stderr):
            if stream:
                stream.close()
