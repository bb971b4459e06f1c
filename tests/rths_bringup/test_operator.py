"""A run as an operator meets it through ROS: /diagnostics from every node, the rig's legs as JointState,
the master's hold and stop services (std_srvs/Trigger) called from an rclpy client while `rths run` runs.

Each run has its own ROS_DOMAIN_ID (150..229, test_distributed's range, taken before the run so that the
client is there first); every process started is ended, nothing is left in /dev/shm.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from rths_common.lockstep import EXIT_ABORTED, EXIT_HELD
from tests.support import ROOT, messages
from tests.support.domains import free_domain

pytestmark = pytest.mark.ros
RTHS = [sys.executable, '-m', 'rths_bringup']
DOMAINS = (150, 229)
WATCH_S = 240.0
"""Longest a test waits for what it watches (the nodes start, discover, the rig ramps in: slow beside two
CPU-bound processes)."""


class Operator:
    """An rclpy client on the run's domain: what /diagnostics and rig/joint_states said last, the master's services."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState

        from rths_common.ros import prepare_environment
        from rths_common.status import STATUS_QOS

        prepare_environment()
        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('operator', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.statuses: dict[str, Any] = {}
        self.legs: list[Any] = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._diagnostics, STATUS_QOS)
        self.node.create_subscription(JointState, '/rths/rig/joint_states', self.legs.append, STATUS_QOS)

    def _diagnostics(self, array: Any) -> None:
        for status in array.status:
            self.statuses[status.name] = status

    def until(self, done: Callable[[], bool], run: subprocess.Popen[str], what: str) -> None:
        deadline = time.monotonic() + WATCH_S
        while not done():
            assert run.poll() is None, f'the run ended before {what}: {run.communicate()}'
            assert time.monotonic() < deadline, f'no {what} within {WATCH_S} s: {sorted(self.statuses)}'
            self.executor.spin_once(timeout_sec=0.1)

    def values(self, name: str) -> dict[str, str]:
        from rths_common.status import key_values

        return key_values(self.statuses[name])

    def trigger(self, service: str) -> Any:
        from std_srvs.srv import Trigger

        client = self.node.create_client(Trigger, service)
        assert client.wait_for_service(timeout_sec=30), service
        future = client.call_async(Trigger.Request())
        self.executor.spin_until_future_complete(future, timeout_sec=30)
        assert future.done()
        return future.result()

    def close(self) -> None:
        """Leave the domain (destroying its only node ends this process' participant there at once), before the
        run ends: the last participant to close a port removes it, and the launcher's cleanup at the end of a
        run removes only what no live process maps; an operator outliving the run would be left with both."""
        if self.context.ok():
            self.node.destroy_node()
            self.rclpy.shutdown(context=self.context)


@contextmanager
def running(tmp_path: Path, *settings: str) -> Iterator[tuple[Operator, subprocess.Popen[str], Path]]:
    """`rths run -s npc` with ``settings`` in the background on a domain taken for it, an operator on it."""
    domain = free_domain(*DOMAINS)
    operator = Operator(domain)
    out = tmp_path / 'run'
    run = subprocess.Popen([*RTHS, 'run', '-s', 'npc', '-o', str(out), '--domain-id', str(domain),
                            *(a for s in settings for a in ('--set', s))], cwd=ROOT, text=True,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           env={**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'})
    try:
        yield operator, run, out
    finally:
        operator.close()
        if run.poll() is None:
            run.send_signal(2)
        run.communicate(timeout=120)


def test_an_operator_sees_every_node_s_status_and_the_legs_and_holds_the_rig(tmp_path, clean_machine):
    nodes = ('num_node', 'stewart_driver', 'npc_node')
    with running(tmp_path, 'run.rig=stewart', 'run.t_stop=2.0') as (operator, run, out):
        operator.until(lambda: all(n in operator.statuses and operator.values(n)['phase'] == 'running'
                                   for n in nodes) and 'stewart_driver: supervisor' in operator.statuses
                       and bool(operator.legs), run, "every node's diagnostics while running and the legs")
        driver = operator.values('stewart_driver')
        assert driver['lifecycle state'] == 'active' and int(driver['samples done']) > 0
        assert float(driver['busy, last exchange (s)']) >= 0.0
        supervisor = operator.values('stewart_driver: supervisor')
        assert (supervisor['backend'], supervisor['backend state'], supervisor['level']) == (
            'SimBackend', 'active', 'ok')
        assert 0.0 < float(supervisor['worst margin']) <= 1.0 and supervisor['nearest limit'] != 'none'
        legs = operator.legs[-1]
        assert list(legs.name) == [f'leg_{i}' for i in range(1, 7)]
        assert len(legs.position) == len(legs.velocity) == len(legs.effort) == 6
        assert all(0.3 < length < 0.6 for length in legs.position)  # metres, about the home length
        answer = operator.trigger('/rths/num_node/hold')
        assert answer.success and 'stops with a hold at its next exchange' in answer.message
        operator.close()
        _, stderr = run.communicate(timeout=120)
    assert run.returncode == EXIT_HELD, stderr[-2000:]
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['status'] == 'held'
    assert 'hold by the operator (asked through /rths/num_node/hold)' in summary['reason']
    assert summary['extra']['safety_stop']['limit'] == 'operator'
    assert 0 < summary['samples'] < 20001
    bag = messages(out)
    assert len(bag['/rths/ip/actual']) >= summary['exchanges']  # every sample up to the hold, in its bag
    assert '/rths/rig/joint_states' not in bag and '/diagnostics' not in bag  # status, not the run's data
    engine = subprocess.run([*RTHS, 'sim', '-s', 'npc', '-o', str(tmp_path / 'sim'), '--set', 'run.rig=stewart',
                             '--set', 'run.t_stop=2.0'], cwd=ROOT, capture_output=True, text=True, check=False)
    assert engine.returncode == 0, engine.stderr[-2000:]
    want = messages(tmp_path / 'sim')
    assert set(bag) == set(want)
    for topic, raws in bag.items():  # watched, held: not one sample differs from the engine's
        assert raws == want[topic][:len(raws)], topic
    driver_end = json.loads((out / 'logs' / 'stewart_driver.status.json').read_text())
    assert driver_end['ramps']['out']['driven'] is not None  # the rig came to rest and went home


def test_an_operator_stops_the_cartesian_chain_and_each_of_its_nodes_reports(tmp_path, clean_machine):
    nodes = ('num_node', 'transfer_node', 'exp_node', 'npc_node')
    with running(tmp_path, 'run.t_stop=3.0') as (operator, run, out):
        operator.until(lambda: all(n in operator.statuses and operator.values(n)['phase'] == 'running'
                                   for n in nodes), run, "the four nodes' diagnostics while running")
        assert 'transfer_node: supervisor' not in operator.statuses  # the chain is not supervised by default
        answer = operator.trigger('/rths/num_node/stop')
        assert answer.success and 'stops with an abort' in answer.message
        operator.close()
        _, stderr = run.communicate(timeout=120)
    assert run.returncode == EXIT_ABORTED, stderr[-2000:]
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['status'] == 'aborted' and 'abort by the operator' in summary['reason']
    assert len(messages(out)['/rths/ip/command']) >= summary['exchanges']  # every sample up to the stop


def test_deactivating_the_driver_during_its_loop_holds_the_run(tmp_path, clean_machine):
    """`ros2 lifecycle set /rths/stewart_driver deactivate` while the rig runs: the loop stops with a hold."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    with running(tmp_path, 'run.rig=stewart', 'run.t_stop=2.0') as (operator, run, out):
        operator.until(lambda: 'stewart_driver' in operator.statuses
                       and operator.values('stewart_driver')['phase'] == 'running', run, 'the driver running')
        client = operator.node.create_client(ChangeState, '/rths/stewart_driver/change_state')
        assert client.wait_for_service(timeout_sec=30)
        future = client.call_async(ChangeState.Request(transition=Transition(label='deactivate')))
        operator.executor.spin_until_future_complete(future, timeout_sec=30)
        assert future.done() and future.result().success
        operator.close()
        _, stderr = run.communicate(timeout=120)
    assert run.returncode == EXIT_HELD, stderr[-2000:]
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['status'] == 'held'
    assert 'stewart_driver: hold by the operator (deactivated through its lifecycle)' in summary['reason']
    assert summary['extra']['safety_stop']['limit'] == 'operator'
    driver = json.loads((out / 'logs' / 'stewart_driver.status.json').read_text())
    assert driver['status'] == 'held' and driver['ramps']['out']['driven'] is not None  # held, then home
