"""Subscribes raw to the given topics and writes every received message (hex) per topic as JSON on exit."""

from __future__ import annotations

import json
import sys
import time

import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from rths_common.ros import LOOP_QOS, msg_class, prepare_environment
from rths_common.topics import ALL_TOPICS

out, expected = sys.argv[1], int(sys.argv[2])
prepare_environment()
rclpy.init()
node = Node('replay_listener')
types = {t.resolve(): t.msgtype for t in ALL_TOPICS}
subs = {name: node.create_subscription(msg_class(types[name]), name, lambda _m: None, LOOP_QOS, raw=True)
        for name in sys.argv[3:]}
got: dict[str, list[str]] = {name: [] for name in subs}
ws = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, node.context.handle)
deadline = time.monotonic() + 120
print('ready', flush=True)
while sum(len(v) for v in got.values()) < expected and time.monotonic() < deadline:
    ws.clear_entities()
    for sub in subs.values():
        ws.add_subscription(sub.handle)
    ws.wait(100_000_000)
    for name, sub in subs.items():
        while (taken := sub.handle.take_message(msg_class(types[name]), True)) is not None:
            got[name].append(taken[0].hex())
with open(out, 'w') as stream:
    json.dump(got, stream)
node.destroy_node()
rclpy.shutdown()
