"""The ROS graph as a loop node asks it: who publishes what, by node name, beside the loop's own topics."""

from __future__ import annotations

import time
from collections.abc import Mapping

from rclpy.node import Node

from rths_common.handshake import TOPIC as HANDSHAKE
from rths_common.ros import NODE_NAME_UNKNOWN, RawInput, qualified_name
from rths_common.stops import TOPIC as STOP
from rths_common.topics import STATUS_TOPICS, TOPICS

__all__ = ['NAMED_WITHIN_S', 'named_publishers', 'unused_topics']

NAMED_WITHIN_S = 2.0
"""How long to wait for discovery to name the nodes of endpoints it already knows."""


def named_publishers(node: Node, raw: RawInput) -> list[str]:
    """The input's publishers once discovery names each one's node (or as named after `NAMED_WITHIN_S`).

    rmw knows an endpoint before its participant's node list arrives, and names it unknown meanwhile.
    """
    named_by = time.monotonic() + NAMED_WITHIN_S
    publishers = raw.publishers(node)
    while any(NODE_NAME_UNKNOWN in name for name in publishers) and time.monotonic() < named_by:
        time.sleep(0.05)
        publishers = raw.publishers(node)
    return publishers


def unused_topics(node: Node, loop: Mapping[str, str]) -> dict[str, list[str]]:
    """Topics with a publisher in the node's namespace that no contract names, each with its publishers.

    A driver swapped in that publishes ``ip/actual_v2`` for ``ip/actual``: named beside the topic the loop waits for.
    A managed node's own transition_event (rclpy.lifecycle) is not one.
    """
    namespace = node.get_namespace().rstrip('/')
    known = {t.resolve(namespace or '/') for t in TOPICS} | {node.resolve_topic_name(n) for n in loop}
    known |= {f'{namespace}/{n}' for n in (HANDSHAKE, STOP, 'rosout', 'parameter_events', *STATUS_TOPICS)}
    found = {}
    for name, _types in node.get_topic_names_and_types():
        if name.startswith(f'{namespace}/') and name not in known and not name.endswith('/transition_event'):
            publishers = node.get_publishers_info_by_topic(name)
            if publishers:
                found[name] = [qualified_name(i) for i in publishers]
    return found
