"""Raw rclpy I/O for the loop: serialised CDR in and out, one subscription waited on at a time.

The one module of the bench that touches rclpy's private API (raw publish and take, a
hand-built wait set, the parameter overrides): no Python message conversion on the
loop's path (`rths_common.cdr` encodes and decodes), and a node wakes only for the input
it waits for.

QoS of every loop topic: reliable (a lost sample breaks the lock-step), keep-all (a slow
reader - the recorder - throttles the writer instead of losing samples), volatile
(nothing is published before every expected reader has matched, so no history is
needed for late joiners).
"""

from __future__ import annotations

import faulthandler
import os
import threading
from pathlib import Path
from typing import Any

import rclpy
from rclpy.callback_groups import CallbackGroup
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.topic_endpoint_info import TopicEndpointInfo

from rths_common import cdr
from rths_common.topics import POSE, VECTOR, WRENCH, Topic

LOOP_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
"""QoS of every topic of the loop, /clock included."""
PUBLISH_ERROR = _rclpy.RCLError
"""What a publish raises when it cannot hand a sample over: a keep-all reliable writer whose history a reader
that does not take its samples has filled, after max_blocking_time (fastdds_profile.xml)."""
PROFILE_FILE = Path(__file__).with_name('fastdds_profile.xml')
CLOSE_TIMEOUT_S = 5.0
"""How long destroying a node may take before the watchdog ends the process (`shut_down`)."""
NODE_NAME_UNKNOWN = '_NODE_NAME_UNKNOWN_'
"""rmw's node name of an endpoint whose participant's node list has not arrived yet."""


def qualified_name(endpoint: TopicEndpointInfo) -> str:
    """The fully qualified name of an endpoint's node, as discovery knows it (`NODE_NAME_UNKNOWN` until it does)."""
    return f'{endpoint.node_namespace.rstrip("/")}/{endpoint.node_name}'


def prepare_environment() -> None:
    """Defaults for every process of the bench that starts ROS, before rclpy.init.

    Localhost-only discovery (never multicast out of the machine), synchronous publication
    (the sample is handed to shared memory inside publish: one thread hop less per message)
    and the bench's Fast DDS profile. Values already set win.
    """
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('RMW_FASTRTPS_PUBLICATION_MODE', 'SYNCHRONOUS')
    os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', str(PROFILE_FILE))


def msg_class(msgtype: str) -> Any:  # noqa: ANN401 - a generated message class
    """The rclpy message class of a type name of `rths_common.topics`."""
    if msgtype == POSE:
        from geometry_msgs.msg import PoseStamped  # noqa: PLC0415 - message modules load slowly
        return PoseStamped
    if msgtype == WRENCH:
        from geometry_msgs.msg import WrenchStamped  # noqa: PLC0415
        return WrenchStamped
    if msgtype == VECTOR:
        from geometry_msgs.msg import Vector3Stamped  # noqa: PLC0415
        return Vector3Stamped
    from rosgraph_msgs.msg import Clock  # noqa: PLC0415
    return Clock


def parameter_overrides(node: Node) -> dict[str, Any]:
    """The values --params-file and -p gave the node, by dotted name (before any is declared)."""
    return {name: parameter.value for name, parameter in node._parameter_overrides.items()}


def _never_called(_msg: object) -> None:  # the wait set takes the messages itself
    raise AssertionError('raw subscriptions of the loop are read through their wait set')


class _TakenByTheLoop(CallbackGroup):
    """The loop's subscriptions: an executor never waits on them (the loop takes their messages itself)."""

    def can_execute(self, entity: object) -> bool:
        """Never: not the executor's to take."""
        return False

    def beginning_execution(self, entity: object) -> bool:
        """Never."""
        return False

    def ending_execution(self, entity: object) -> None:
        """Nothing to end."""


class ServiceThread:
    """The node's services (parameters: list, describe, get) answered by an executor in a thread of their own.

    The executor never touches the loop's subscriptions (`_TakenByTheLoop`); it sleeps in rcl's
    wait until a request comes, or a status timer is due (`rths_common.status`: once a second, the
    rig's legs ten times), so the loop pays next to nothing for it. A callback that raises answers
    nothing and is logged; the node's other services (an operator's stop among them) go on answering.
    """

    def __init__(self, node: Node) -> None:
        self._executor = SingleThreadedExecutor(context=node.context)
        self._executor.add_node(node)
        self._log = node.get_logger()
        self._stopping = False
        self._thread = threading.Thread(target=self._spin, name='services', daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stopping and self._executor.context.ok():  # as executor.spin(), which one fault ended
            try:
                self._executor.spin_once()
            except Exception as err:  # noqa: BLE001 - a callback's fault must not end every service of the node
                if self._stopping or not self._executor.context.ok():
                    return  # the context's shutdown or the executor's: the node is ending
                self._log.error(f'a service or timer callback failed, the others go on: {type(err).__name__}: {err}')

    def stop(self) -> None:
        """Stop answering (before the node is destroyed)."""
        self._stopping = True
        self._executor.shutdown(timeout_sec=1.0)
        self._thread.join(timeout=1.0)


class RawOutput:
    """A publisher of serialised messages."""

    __slots__ = ('topic', 'publisher', 'publish')

    def __init__(self, node: Node, topic: Topic) -> None:
        self.topic = topic
        self.publisher = node.create_publisher(msg_class(topic.msgtype), topic.name, LOOP_QOS)
        self.publish = self.publisher.handle.publish_raw
        """Publish CDR bytes (bound once: the loop calls it several times per sample)."""

    def readers(self) -> int:
        """Subscriptions matched so far."""
        return int(self.publisher.get_subscription_count())

    def wait_for_all_acked(self, timeout_s: float) -> bool:
        """Every reader has acknowledged every message, within ``timeout_s``."""
        return bool(self.publisher.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9))))


def taken_subscription(node: Node, cls: Any, topic: str, qos: QoSProfile) -> Any:  # noqa: ANN401 - rclpy's
    """A subscription whose messages the caller takes with `take` (no executor ever takes them)."""
    return node.create_subscription(cls, topic, _never_called, qos, callback_group=_TakenByTheLoop())


def take(subscription: Any, cls: Any) -> Any:  # noqa: ANN401 - a generated message class
    """The next message of a `taken_subscription`, deserialised, or None."""
    taken = subscription.handle.take_message(cls, False)
    return None if taken is None else taken[0]


class RawInput:
    """A subscription of serialised stamped messages, taken one at a time through its own wait set."""

    __slots__ = ('topic', 'subscription', 'take_serialized', 'msg_class', '_handle', '_cls', '_reader', '_wait_set')

    def __init__(self, node: Node, topic: Topic) -> None:
        self.topic = topic
        self._cls = msg_class(topic.msgtype)
        self.subscription = node.create_subscription(self._cls, topic.name, _never_called, LOOP_QOS, raw=True,
                                                     callback_group=_TakenByTheLoop())
        self._handle = self.subscription.handle
        self._reader = cdr.StampedReader(cdr.DOUBLES[topic.msgtype])  # inputs are Header + doubles, never Clock
        self.take_serialized = self._handle.take_message
        """``take_serialized(msg_class, True)``: (CDR bytes, message info) of the next message, or None (bound once)."""
        self.msg_class = self._cls
        self._wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)

    def writers(self) -> int:
        """Publishers matched so far."""
        return int(self.subscription.get_publisher_count())

    def publishers(self, node: Node) -> list[str]:
        """The nodes that publish this topic, as discovery knows them (fully qualified names)."""
        return [qualified_name(info) for info in node.get_publishers_info_by_topic(self.subscription.topic_name)]

    def take(self) -> tuple[int, tuple[float, ...], int] | None:
        """The stamp (ns), doubles and publication sequence number of the next message, or None.

        One message at a time: the lock-step never needs more, and asking the reader once more
        only to hear that it is empty would cost a call per sample. The sequence number counts
        the messages of the writer that sent it: a sample of another writer does not continue it.
        """
        taken = self._handle.take_message(self._cls, True)
        return None if taken is None else self.decode(taken[0], taken[1])

    def decode(self, data: bytes, info: dict[str, Any]) -> tuple[int, tuple[float, ...], int]:
        """`take`'s (stamp, doubles, publication sequence number) of a message taken with `take_serialized`."""
        stamp, values = self._reader.decode(data)
        return stamp, values, info['publication_sequence_number']

    def wait(self, timeout_ns: int) -> None:
        """Sleep until a message may have arrived, or ``timeout_ns`` passed."""
        ws = self._wait_set
        ws.clear_entities()
        ws.add_subscription(self._handle)
        ws.wait(timeout_ns)


def shut_down(node: Node, exit_code: int) -> None:
    """Destroy ``node`` and shut rclpy down; if that hangs, end the process with ``exit_code``.

    Fast DDS 2.14 can deadlock destroying a participant while peers vanish at the same
    moment (seen in some one run in ten, spinning in DomainParticipant::set_listener), so a
    watchdog ends the process after `CLOSE_TIMEOUT_S`: call it once nothing is left to say.
    """
    watchdog = threading.Timer(CLOSE_TIMEOUT_S, os._exit, (exit_code,))
    watchdog.daemon = True
    watchdog.start()
    # rcl can also hang holding the GIL (destroy_when_not_in_use spinning on a handle still in use), where
    # no Python thread runs: faulthandler's own C thread ends the process then (exit status 1)
    faulthandler.dump_traceback_later(CLOSE_TIMEOUT_S + 2.0, exit=True)
    node.destroy_node()
    rclpy.shutdown()
    watchdog.cancel()
    faulthandler.cancel_dump_traceback_later()
