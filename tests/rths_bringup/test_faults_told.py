"""Why a run stopped, told the ROS way and at once (issue 22.5): nodes started by hand, as docs/GUIDE.md does.

The ROS logger carries every stop (console, /rosout, the ROS_LOG_DIR files); a node that stops
tells its peers on /rths/stop, so that they stop with its reason long before their ros.timeout
(30 s here); a publish held up by a viewer that never takes its samples is a named stop.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from rths_bringup.domains import domain
from tests.support import ROOT, SUPPORT

pytestmark = pytest.mark.ros
BIN = Path(sys.executable).parent
CHAIN = ('num_node', 'transfer_node', 'exp_node', 'npc_node')
TIMEOUT = 30.0
"""The nodes' ros.timeout: a peer that learnt of a stop only from it would take this long."""
ARGS = ('--ros-args', '--params-file', 'config/paper.yaml', '--params-file', 'config/scenarios/npc.yaml',
        '-p', 'ros.wait_for_recorder:=false', '-p', f'ros.timeout:={TIMEOUT}', '-p', 'ros.idle_timeout:=40.0',
        '-p', 'ros.startup_timeout:=60.0')


@contextmanager
def on_a_domain(tmp_path: Path) -> Iterator[dict[str, str]]:
    """The environment of processes on a domain of their own, their ROS logs in tmp_path/log."""
    with domain(None) as chosen:
        yield {**os.environ, 'ROS_DOMAIN_ID': str(chosen), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
               'ROS_LOG_DIR': str(tmp_path / 'log')}


def helper(script: str, env: dict[str, str], *args: str) -> subprocess.Popen[str]:
    """A support process, once it said it is ready."""
    proc = subprocess.Popen([sys.executable, str(SUPPORT / script), *args], cwd=ROOT, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    assert line == 'ready\n', line + proc.communicate(timeout=30)[1]
    return proc


def run_chain(env: dict[str, str], replace: dict[str, list[str]] | None = None) -> tuple[dict[str, int],
                                                                                       dict[str, str]]:
    """The four nodes of the chain (or a replacement command for some), until each has ended."""
    replace = replace or {}
    procs = {name: subprocess.Popen([*replace.get(name, [str(BIN / name)]), *ARGS], cwd=ROOT, env=env, text=True,
                                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for name in CHAIN}
    stderr: dict[str, str] = {}
    try:
        for name, proc in procs.items():
            stderr[name] = proc.communicate(timeout=240)[1]
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return {name: proc.returncode for name, proc in procs.items()}, stderr


def ended(proc: subprocess.Popen[str]) -> str:
    """Stop a support process; what it printed."""
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    return out


def stamp_of(stderr: str, needle: str) -> float:
    """The ROS log stamp (s) of the first console line holding ``needle``: ``[LEVEL] [stamp] [name]: text``."""
    line = next(line for line in stderr.splitlines() if needle in line)
    return float(line.split('] [', 2)[1])


def test_a_stop_is_in_the_ros_log_and_its_peers_stop_at_once_with_its_reason(tmp_path, clean_machine):
    """npc_node refuses exp_node's NaN; the other three stop because it did, well before their 30 s timeout."""
    reason = 'npc_node: /rths/wrench/measured at t_k = 0.0300 s from exp_node carries a non-finite value'
    with on_a_domain(tmp_path) as env:
        rosout = helper('rosout_listener.py', env)
        try:
            codes, stderr = run_chain(env, {'exp_node': [sys.executable, str(SUPPORT / 'faulty_nodes.py'), 'exp-nan',
                                                         '300']})
        finally:
            records = [json.loads(line) for line in ended(rosout).splitlines()]
    assert codes == dict.fromkeys(CHAIN, 1), stderr
    assert 'Traceback' not in ''.join(stderr.values()), stderr
    refused_at = stamp_of(stderr['npc_node'], reason)
    for peer in ('num_node', 'transfer_node', 'exp_node'):
        told = f'{peer}: stopped because npc_node stopped (refused): {reason}'
        assert told in stderr[peer], stderr[peer]
        assert stamp_of(stderr[peer], told) - refused_at < TIMEOUT / 3  # told, not timed out
        heard = [f"{r['level']} {r['msg']}" for r in records if r['name'] == f'rths.{peer}']  # said on a miss
        assert any(r['name'] == f'rths.{peer}' and r['level'] == 40 and told in r['msg'] for r in records), heard
    assert any(r['name'] == 'rths.npc_node' and r['level'] == 40 and reason in r['msg'] for r in records), records
    files = '\n'.join(path.read_text(encoding='utf-8', errors='replace') for path in (tmp_path / 'log').glob('*.log'))
    assert reason in files
    assert all(f'{peer}: stopped because npc_node stopped' in files for peer in ('num_node', 'transfer_node'))


def test_a_viewer_that_blocks_the_master_is_named_in_its_stop_not_a_traceback(tmp_path, clean_machine):
    """A keep-all reliable reader of ip/command that never takes: num_node's publish fails, and it says so."""
    with on_a_domain(tmp_path) as env:
        viewer = helper('blocking_viewer.py', env, '/rths/ip/command')
        try:
            codes, stderr = run_chain(env)
        finally:
            ended(viewer)
    assert 'Traceback' not in ''.join(stderr.values()), stderr
    assert codes == dict.fromkeys(CHAIN, 1), stderr
    said = next(line for line in stderr['num_node'].splitlines() if 'cannot publish' in line)
    assert 'num_node: cannot publish /rths/ip/command at t_k = ' in said
    assert 'a reader that is not of the loop: /blocking_viewer' in said
    t_k = float(said.split('at t_k = ')[1].split(' s')[0])
    assert 0 < t_k < 4.0
    for peer in ('transfer_node', 'exp_node', 'npc_node'):
        assert f'{peer}: stopped because num_node stopped (blocked): num_node: cannot publish' in stderr[peer]
