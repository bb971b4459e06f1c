"""The peers' agreement before the first sample: the same parameters, the same contract (issue 25.4).

Every bench node publishes, latched, on ``handshake`` in the run's namespace a JSON line
{node, digest, contract, params, run} and, before its first sample, compares it with every peer
that publishes one: the loop's samples are only comparable if each block ran on the same
plant, step and t_stop. Hosts started by hand with different files are refused at start,
naming the keys that differ. A node swapped in by a lab publishes none and is not required to.
The ``ros`` section (timeouts, waiting for the recorder, frame) is each host's own and is not
compared, except ``ros.run_id`` (``run``): two runs on one domain with the same parameters are
told apart by it, by the nodes and by the recorder (`rths_bringup.recorder_guard`).
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Iterator, Mapping

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from std_msgs.msg import String

from rths_common.params import Parameters
from rths_common.ros import take, taken_subscription
from rths_common.step import CONTRACT_VERSION

TOPIC = 'handshake'
"""Relative to the node's namespace: /rths/handshake in a default run."""
LOCAL_SECTIONS = ('ros.',)
"""Parameters a host sets for itself; not compared."""
LOCAL_KEYS = frozenset({'stewart.backend', 'stewart.reply_timeout', 'stewart.move_timeout', 'stewart.lifecycle_timeout',
                        'stewart.connect_timeout', 'stewart.move_period'})
"""The rig driver's own: which controller it talks to and how (its ramps are off the loop); not compared, so that
only the driver started by hand is given them (docs/STEWART.md)."""
PUBLISHER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
READER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=64, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Keyless topic: every writer's latched message shares one history, so it keeps room for them all."""


def compared(params: Parameters) -> dict[str, object]:
    """The parameters that define the run, flat (``run.t_stop`` ...): what peers must share."""
    return {k: v for k, v in params.flat().items() if not k.startswith(LOCAL_SECTIONS) and k not in LOCAL_KEYS}


def digest(values: Mapping[str, object]) -> str:
    """SHA-256 of the compared parameters in a canonical form: equal digests, equal parameters."""
    return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()


def announcement(node: str, params: Parameters) -> str:
    """The handshake this node publishes."""
    values = compared(params)
    return json.dumps({'node': node, 'digest': digest(values), 'contract': CONTRACT_VERSION, 'params': values,
                       'run': params.ros.run_id})


def disagreement(me: str, mine: Mapping[str, object], theirs: Mapping[str, object], run_id: str = '') -> str | None:
    """How a peer's handshake differs from this node's, each differing key with both values; None if they agree.

    ``run_id`` is this node's ros.run_id: a peer of another run (its ``run``) is refused before its parameters
    are compared.
    """
    peer = str(theirs.get('node', 'a peer'))
    their_run = str(theirs.get('run', ''))
    if their_run != run_id:
        return (f"{peer} is of run {their_run!r} where this node ({me}) is of run {run_id!r} (ros.run_id): "
                'another run on this domain')
    if theirs.get('contract') != CONTRACT_VERSION:
        return (f'{peer} runs step contract version {theirs.get("contract")} where this node ({me}) runs '
                f'{CONTRACT_VERSION}')
    if theirs.get('digest') == digest(mine):
        return None
    their_params = theirs.get('params')
    if not isinstance(their_params, Mapping):
        return f'{peer} has other parameters than this node ({me}) (digest {str(theirs.get("digest"))[:12]})'
    keys = sorted(set(mine) | set(their_params))
    said = [f'{peer} has {k} = {their_params.get(k, "(none)")} where this node ({me}) has {mine.get(k, "(none)")}'
            for k in keys if their_params.get(k) != mine.get(k)]
    return '; '.join(said) or f'{peer} has other parameters than this node ({me})'


def handshakes_taken(subscription: Subscription) -> Iterator[dict[str, object]]:
    """The handshakes waiting on ``subscription``, each a node's JSON object (anything else is not one)."""
    while (taken := take(subscription, String)) is not None:
        try:
            message = json.loads(taken.data)
        except ValueError:
            continue
        if isinstance(message, dict):
            yield message


class Handshake:
    """The node's latched handshake and what its peers published."""

    def __init__(self, node: Node, name: str, params: Parameters) -> None:
        self.node, self.name = node, name
        self.mine = compared(params)
        self.run_id = params.ros.run_id
        self._publisher = node.create_publisher(String, TOPIC, PUBLISHER_QOS)
        self._publisher.publish(String(data=announcement(name, params)))
        self._subscription = taken_subscription(node, String, TOPIC, READER_QOS)
        self.heard: dict[str, dict[str, object]] = {}
        """Per peer, the handshake it published."""

    def _take(self) -> None:
        for message in handshakes_taken(self._subscription):
            if message.get('node') != self.name:
                self.heard[str(message.get('node'))] = message

    def _publishers(self) -> int:
        """The other nodes that publish a handshake, as discovery knows them."""
        return sum(1 for info in self.node.get_publishers_info_by_topic(self._subscription.topic_name)
                   if info.node_name != self.name)

    def disagreements(self, deadline_ns: int, check_signal: Callable[[], None]) -> list[str]:
        """Each peer's difference, once every discovered handshake has arrived (or at ``deadline_ns``)."""
        self._take()
        while len(self.heard) < self._publishers() and time.monotonic_ns() < deadline_ns:
            check_signal()
            time.sleep(0.01)
            self._take()
        found = (disagreement(self.name, self.mine, theirs, self.run_id) for _, theirs in sorted(self.heard.items()))
        return [text for text in found if text]
