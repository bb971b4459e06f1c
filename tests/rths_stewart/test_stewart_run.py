"""`rths run --set run.rig=stewart` (num_node, stewart_driver, npc_node) equals `rths sim` with the rig, bit for bit.

With the sim backend, and with the udp backend against a stepped rig_emulator subprocess: the
driver and the emulator talk only through the datagram protocol. Each run has its own
ROS_DOMAIN_ID (100..119); every process started is ended, nothing is left in /dev/shm.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from rths_analysis.compare import compare_bags
from tests.support import CONFIG, ROOT
from tests.support.domains import run_env

pytestmark = pytest.mark.ros
RTHS = [sys.executable, '-m', 'rths_bringup']
RUN_ENV = run_env(100, 119)
"""Each run's own ROS_DOMAIN_ID, in 100..119, taken by its launcher (test_distributed uses 150..229, replay
120..139, hosts 140..149)."""
RIG = ('--set', 'run.rig=stewart', '--set', 'run.t_stop=0.3')
SAMPLES = 3001


def finish(command: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300, check=False, env=RUN_ENV)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return int(sock.getsockname()[1])


def test_the_rig_s_distributed_runs_equal_the_in_process_run(tmp_path: Path, clean_machine: None):
    engine = finish([*RTHS, 'sim', '-s', 'npc', '-o', str(tmp_path / 'sim'), *RIG])
    assert engine.returncode == 0, engine.stderr[-2000:]
    summary = json.loads((tmp_path / 'sim' / 'summary.json').read_text())
    assert (summary['status'], summary['samples']) == ('finished', SAMPLES)
    assert summary['initial_state']['rig']['backend'] == 'SimBackend'

    distributed = finish([*RTHS, 'run', '-s', 'npc', '-o', str(tmp_path / 'run'), *RIG])
    assert distributed.returncode == 0, distributed.stderr[-2000:]
    assert sorted(p.name for p in (tmp_path / 'run' / 'logs').glob('*.log')) == [
        'lifecycle_manager.log', 'npc_node.log', 'num_node.log', 'stewart_driver.log']
    result = compare_bags(tmp_path / 'run', tmp_path / 'sim')
    assert result.identical, result.differences
    assert result.messages == SAMPLES * 21  # the loop's eleven topics and the rig's ten

    port = free_udp_port()
    emulator = subprocess.Popen([sys.executable, '-m', 'rths_stewart.rig_emulator', '--params-file',
                                 str(CONFIG / 'paper.yaml'), '--params-file', str(CONFIG / 'scenarios' / 'npc.yaml'),
                                 '--port', str(port), '--once'], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
    try:
        assert emulator.stdout is not None
        assert emulator.stdout.readline().startswith(f'rig_emulator listening on udp://127.0.0.1:{port}')
        udp = finish([*RTHS, 'run', '-s', 'npc', '-o', str(tmp_path / 'udp'), *RIG, '--set',
                      f'stewart.backend=udp://127.0.0.1:{port}'])
        assert udp.returncode == 0, udp.stderr[-2000:]
        emulator.wait(timeout=30)  # --once: it ends after the driver's deactivate
        assert emulator.returncode == 0
    finally:
        if emulator.poll() is None:
            emulator.terminate()
            emulator.wait(timeout=10)
        for stream in (emulator.stdout, emulator.stderr):
            if stream:
                stream.close()
    result = compare_bags(tmp_path / 'udp', tmp_path / 'sim')
    assert result.identical, result.differences
    driver = json.loads((tmp_path / 'udp' / 'logs' / 'stewart_driver.status.json').read_text())
    assert (driver['status'], driver['rig']['backend'], driver['rig']['state']) == (
        'finished', 'UdpBackend', 'inactive')
