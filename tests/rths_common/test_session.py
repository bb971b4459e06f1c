"""A node's session as ROS users meet it: parameters a describe call explains, logging, help, signals."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from collections.abc import Iterator

import pytest

from tests.support import CONFIG, scenario
from tests.support.domains import held_domain

pytestmark = pytest.mark.ros
NUM_NODE = [sys.executable, '-m', 'rths_num.num_node']
ALONE = ['--ros-args', '--params-file', str(CONFIG / 'paper.yaml'), '-p', 'ros.wait_for_recorder:=false',
         '-p', 'ros.startup_timeout:=30.0']


@pytest.fixture(scope='module')
def domain() -> Iterator[str]:
    """This module's ROS_DOMAIN_ID, in 100..119, held while its tests run (test_distributed uses 150..229, replay
    120..139)."""
    with held_domain(100, 119) as held:
        yield str(held)


def started(domain: str, *extra: str) -> subprocess.Popen[str]:
    env = {**os.environ, 'ROS_DOMAIN_ID': domain, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    env.pop('RTHS_STATUS_DIR', None)
    return subprocess.Popen([*NUM_NODE, *ALONE, *extra], env=env, stderr=subprocess.PIPE, text=True)


def stopped(node: subprocess.Popen[str]) -> tuple[int, str]:
    node.send_signal(signal.SIGINT)
    _, stderr = node.communicate(timeout=30)
    return node.returncode, stderr


def test_a_running_node_describes_its_parameters_through_the_ros_services(domain):
    import rclpy
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.srv import DescribeParameters, GetParameters

    node = started(domain)
    os.environ['ROS_DOMAIN_ID'] = domain
    rclpy.init()
    probe = rclpy.create_node('probe')
    try:
        describe = probe.create_client(DescribeParameters, '/rths/num_node/describe_parameters')
        get = probe.create_client(GetParameters, '/rths/num_node/get_parameters')
        assert describe.wait_for_service(timeout_sec=30) and get.wait_for_service(timeout_sec=5)
        names = ['run.dt', 'run.exchange_every', 'num.k_p', 'transfer.mode']
        answer = describe.call_async(DescribeParameters.Request(names=names))
        rclpy.spin_until_future_complete(probe, answer, timeout_sec=10)
        d = {x.name: x for x in answer.result().descriptors}
        assert all(x.read_only for x in d.values())
        assert d['run.dt'].description.startswith('step ΔT of the forward-Euler integration [s] (positive)')
        assert d['run.dt'].floating_point_range[0].from_value == math.ulp(0.0)  # > 0: the least double above it
        assert d['run.dt'].additional_constraints == '> 0 (0 excluded)'
        assert d['run.exchange_every'].integer_range[0].from_value == 1
        assert 'per DoF [x, y, phi]' in d['num.k_p'].description and '[N/m' in d['num.k_p'].description
        assert 'one of lag, ideal' in d['transfer.mode'].description
        values = get.call_async(GetParameters.Request(names=['run.dt', 'num.k_p']))
        rclpy.spin_until_future_complete(probe, values, timeout_sec=10)
        dt, k_p = values.result().values
        assert (dt.type, dt.double_value) == (ParameterType.PARAMETER_DOUBLE, 1e-4)
        assert list(k_p.double_array_value) == list(scenario(None).num.k_p)
    finally:
        probe.destroy_node()
        rclpy.shutdown()
        code, stderr = stopped(node)
    assert code == 130  # SIGINT, as a shell reports it
    assert '[rths.num_node]: waiting for its peers' in stderr  # started by hand: it says what it does, at INFO


def answering(node: subprocess.Popen[str], domain: str) -> None:
    """Until the node answers on its parameter services: started, its signal handlers in place (they come first).

    A node that never gets there ends by itself after ros.startup_timeout, waiting for its peers.
    """
    import rclpy
    from rcl_interfaces.srv import DescribeParameters

    os.environ['ROS_DOMAIN_ID'] = domain
    rclpy.init()
    probe = rclpy.create_node('probe')
    try:
        describe = probe.create_client(DescribeParameters, '/rths/num_node/describe_parameters')
        while not describe.wait_for_service(timeout_sec=0.5):
            assert node.poll() is None, node.communicate()
    finally:
        probe.destroy_node()
        rclpy.shutdown()


def test_the_log_level_of_the_ros_arguments_is_obeyed(domain):
    node = started(domain, '--log-level', 'warn')
    answering(node, domain)  # quiet at warn: nothing else says it is up
    code, stderr = stopped(node)
    assert code == 130 and 'waiting for its peers' not in stderr and 'stopped by SIGINT' in stderr


def test_a_refused_parameter_names_key_value_and_rule(domain):
    env = {**os.environ, 'ROS_DOMAIN_ID': domain}
    done = subprocess.run([*NUM_NODE, *ALONE, '-p', 'run.exchange_every:=3'], env=env, capture_output=True,
                          text=True, timeout=60, check=False)
    assert done.returncode == 1
    assert 'run.exchange_every = 3: must divide the 40000 steps of t_stop/dt' in done.stderr


def ros_call(domain: str, service_type: type, name: str, request: object) -> object:
    """One call of a node's service from a probe of its own, once the service answers."""
    import rclpy

    os.environ['ROS_DOMAIN_ID'] = domain
    rclpy.init()
    probe = rclpy.create_node('probe')
    try:
        client = probe.create_client(service_type, name)
        assert client.wait_for_service(timeout_sec=30)
        for _ in range(3):  # a server just discovered may not have matched the reply's reader yet: asked again
            answer = client.call_async(request)
            rclpy.spin_until_future_complete(probe, answer, timeout_sec=10)
            if answer.result() is not None:
                return answer.result()
            client.remove_pending_request(answer)
        raise AssertionError(f'no answer from {name}')
    finally:
        probe.destroy_node()
        rclpy.shutdown()


def test_a_service_callback_that_raises_leaves_the_node_s_other_services_answering(domain, capfd):
    """A fault in one callback is logged and answers nothing; the rest (an operator's stop among them) go on.

    Before, the thread answering a node's services ended with the first callback that raised, silently: a
    set_parameters that met a half-built node left num_node deaf to every later request.
    """
    import threading

    import rclpy
    from rclpy.node import Node
    from std_srvs.srv import Trigger

    from rths_common.ros import ServiceThread

    reached = threading.Event()

    def faulty(_request: Trigger.Request, _response: Trigger.Response) -> Trigger.Response:
        reached.set()
        raise RuntimeError('a fault in a callback')

    def fine(_request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = True, 'still answering'
        return response

    os.environ['ROS_DOMAIN_ID'] = domain
    rclpy.init()
    server = Node('server', namespace='/services_test')
    server.create_service(Trigger, 'faulty', faulty)
    server.create_service(Trigger, 'fine', fine)
    services = ServiceThread(server)
    probe = rclpy.create_node('probe')
    try:
        to_faulty = probe.create_client(Trigger, '/services_test/faulty')
        to_fine = probe.create_client(Trigger, '/services_test/fine')
        assert to_faulty.wait_for_service(timeout_sec=30) and to_fine.wait_for_service(timeout_sec=30)
        to_faulty.call_async(Trigger.Request())
        assert reached.wait(timeout=60)  # the faulty callback ran (and raised) before the next request
        for _ in range(3):  # a server just discovered may not have matched the reply's reader yet: asked again
            answer = to_fine.call_async(Trigger.Request())
            rclpy.spin_until_future_complete(probe, answer, timeout_sec=10)
            if answer.result() is not None:
                break
            to_fine.remove_pending_request(answer)
        assert answer.result() is not None and answer.result().message == 'still answering'
    finally:
        services.stop()
        probe.destroy_node()
        server.destroy_node()
        rclpy.shutdown()
    assert 'a service or timer callback failed, the others go on: RuntimeError: a fault in a callback' in \
        capfd.readouterr().err


def test_a_node_declares_only_the_parameters_it_reads(domain):
    """num_node: the disc's, the excitation's, the loop's; none of the platform's or the supervisor's (22.7)."""
    from rcl_interfaces.srv import ListParameters

    node = started(domain)
    try:
        names = set(ros_call(domain, ListParameters, '/rths/num_node/list_parameters',
                             ListParameters.Request()).result.names)
    finally:
        stopped(node)
    assert {'run.dt', 'num.k_p', 'excitation.a_x', 'exp.y_0', 'ros.timeout', 'realtime.enabled',
            'transfer.mode'} <= names
    assert not {name for name in names if name.startswith(('stewart.', 'npc.', 'contact.'))}
    assert names & {'safety.warn_ratio', 'safety.force', 'exp.m'} == set()


def test_the_parameters_safe_between_exchanges_are_set_live_and_validated_as_at_start(domain):
    """ros.live_every on num_node, safety.warn_ratio on transfer_node: taken, a wrong value refused as at
    start, and any other parameter read-only (22.7)."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, SetParameters

    def set_one(node: str, name: str, value: ParameterValue) -> tuple[bool, str]:
        answer = ros_call(domain, SetParameters, f'/rths/{node}/set_parameters',
                          SetParameters.Request(parameters=[Parameter(name=name, value=value)]))
        (result,) = answer.results
        return result.successful, result.reason

    def integer(value: int) -> ParameterValue:
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)

    def double(value: float) -> ParameterValue:
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)

    num = started(domain)
    env = {**os.environ, 'ROS_DOMAIN_ID': domain, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    env.pop('RTHS_STATUS_DIR', None)
    transfer = subprocess.Popen([sys.executable, '-m', 'rths_transfer.transfer_node', *ALONE], env=env,
                                stderr=subprocess.PIPE, text=True)
    try:
        assert set_one('num_node', 'ros.live_every', integer(7)) == (True, '')
        got = ros_call(domain, GetParameters, '/rths/num_node/get_parameters', GetParameters.Request(
            names=['ros.live_every']))
        assert got.values[0].integer_value == 7
        taken, reason = set_one('num_node', 'ros.live_every', integer(0))  # its descriptor's range: >= 1
        assert not taken and 'ros.live_every' in reason, reason
        assert set_one('num_node', 'ros.live_every', double(2.5)) == (False, 'ros.live_every = 2.5: must be an integer')
        taken, reason = set_one('num_node', 'run.dt', double(2e-4))
        assert not taken and 'read-only' in reason.lower(), reason
        assert set_one('transfer_node', 'safety.warn_ratio', double(0.5)) == (True, '')
        taken, reason = set_one('transfer_node', 'safety.warn_ratio', double(1.0))  # below 1: its range says so
        assert not taken and 'safety.warn_ratio' in reason, reason
        assert set_one('transfer_node', 'safety.warn_ratio', integer(2)) == (
            False, 'safety.warn_ratio = 2.0: must be below 1 (a margin below the limit)')  # an int: not range-checked
    finally:
        code, _ = stopped(num)
        _, told = transfer.communicate(timeout=60)  # num_node told it that it stopped (rths_common.stops)
    assert (code, transfer.returncode) == (130, 1)
    assert 'transfer_node: stopped because num_node stopped (interrupted): num_node: stopped by SIGINT' in told
