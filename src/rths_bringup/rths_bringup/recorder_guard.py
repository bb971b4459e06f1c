"""What a recorder records: one run's samples, from the publishers it found at start (issue 22.4).

A recorder started by hand can outlive its run (a peer that never connected, a crash) and the
next run on the same domain then finds it subscribed. It hears the nodes' latched handshakes
(`rths_common.handshake`): a producer of another run (another ``ros.run_id``, or other
parameters) is refused before anything of it is taken. The publishers it has seen are its run's,
from the first it discovers: when every one of a topic's has gone and another publishes it, that
is the next run (its own run failed, with the same parameters and no run id), and the recorder
stops with what it has. A node that publishes no handshake (a lab's
driver) is taken as it is; a second publisher beside the loop's is left out sample by sample
(`rths_bringup.recorder.Recorder.spin`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence

from rclpy.node import Node
from std_msgs.msg import String

from rths_bringup.errors import RecorderError
from rths_common.handshake import READER_QOS, compared, disagreement, handshakes_taken
from rths_common.handshake import TOPIC as HANDSHAKE
from rths_common.params import Parameters
from rths_common.ros import NODE_NAME_UNKNOWN as UNKNOWN
from rths_common.ros import qualified_name, taken_subscription
from rths_common.topics import Topic

NAME = 'recorder_node'
"""The recorder's node name: its executable's."""
SILENT_GRACE_S = 2.0
"""How long a producer may be seen without a handshake before it is taken for a node that publishes none: a
bench node's handshake endpoint may be discovered after its loop topics'."""


class RunGuard:
    """The handshakes of the producers of the recorded topics, and the publishers the recording began with."""

    def __init__(self, node: Node, params: Parameters, topics: Sequence[Topic]) -> None:
        self.node = node
        self.mine = compared(params)
        self.run_id = params.ros.run_id
        self.topics = [node.resolve_topic_name(t.name) for t in topics]
        self._subscription = taken_subscription(node, String, HANDSHAKE, READER_QOS)
        self.heard: dict[str, Mapping[str, object]] = {}
        """Per node, the handshake it published (the newest)."""
        self._silent_since: dict[str, float] = {}
        """Per producer seen without a handshake, since when (time.monotonic)."""
        self.publishers: dict[str, set[tuple[int, ...]]] = {topic: set() for topic in self.topics}
        """Per recorded topic, the endpoints seen publishing it: the run's."""

    def _take(self) -> None:
        for message in handshakes_taken(self._subscription):
            self.heard[str(message.get('node'))] = message

    def _shaking(self) -> set[str]:
        """The nodes that publish a handshake, as discovery knows them."""
        return {info.node_name for info in self.node.get_publishers_info_by_topic(self._subscription.topic_name)}

    def verdict(self) -> tuple[list[str], list[str]]:
        """Per producer of a recorded topic: those of another run (why), and those whose handshake is awaited."""
        replaced = self.replaced()
        if replaced:
            return [replaced], []
        self._take()
        shaking = self._shaking()
        refused: list[str] = []
        pending: list[str] = []
        now = time.monotonic()
        for topic in self.topics:
            for info in self.node.get_publishers_info_by_topic(topic):
                name = info.node_name
                if name == UNKNOWN or (name not in shaking and now - self._silent_since.setdefault(name, now)
                                       < SILENT_GRACE_S):
                    pending.append(f'{name} ({topic})')  # not yet known: its node, or whether it shakes hands
                    continue
                if name not in shaking:  # a lab's node: it publishes no handshake
                    continue
                theirs = self.heard.get(name)
                if theirs is None:
                    pending.append(f'{name} ({topic})')
                    continue
                why = disagreement(NAME, self.mine, theirs, self.run_id)
                if why and why not in refused:
                    refused.append(why)
        return refused, pending

    def missing(self) -> list[str]:
        """The recorded topics that no publisher gives yet, as discovery knows them."""
        return [topic for topic in self.topics if not self.node.count_publishers(topic)]

    def replaced(self) -> str | None:
        """Why the recording stops, if every publisher it saw of a topic has gone and another publishes it.

        Otherwise the publishers now are added to the run's (a second one beside the loop's too: its
        samples are left out one by one).
        """
        for topic, ours in self.publishers.items():
            infos = self.node.get_publishers_info_by_topic(topic)
            others = [info for info in infos if tuple(info.endpoint_gid) not in ours]
            if ours and others and len(others) == len(infos):
                named = sorted({qualified_name(i) for i in others
                                if i.node_name != UNKNOWN})  # discovery may know the endpoint before its node
                who = ', '.join(named) or 'a new one (its node not yet known)'
                return (f'the publisher of {topic} it saw has gone and {who} publishes it now: another run, '
                        'which this recorder does not record')
            ours.update(tuple(info.endpoint_gid) for info in others)
        return None


def wait_for_run(guard: RunGuard, timeout: float, stop: list[str]) -> None:
    """Until every topic has a publisher in the graph, each of this run (`RunGuard.verdict`).

    The recorder subscribes only then: a reader of another run would count as that run's
    recorder, and hold its writers up. A producer of another run is refused.
    """
    def ready() -> bool:
        replaced = guard.replaced()  # each poll: a publisher seen that goes is the run's, failed
        if replaced:
            raise RecorderError(f'recorder: refused the samples of another run: {replaced}')
        if guard.missing():
            return False
        refused, pending = guard.verdict()
        if refused:
            raise RecorderError(f'recorder: refused the samples of another run: {"; ".join(refused)}')
        return not pending

    def failure() -> str:
        absent = guard.missing()
        if absent:
            return f'recorder: no publisher of {", ".join(absent)} within {timeout} s'
        return f'recorder: no handshake from {", ".join(guard.verdict()[1])} within {timeout} s'

    poll(ready, timeout, stop, failure)


def poll(ready: Callable[[], bool], timeout: float, stop: list[str], failure: Callable[[], str]) -> None:
    """Until ``ready()`` or a stop request; past ``timeout`` seconds raise with ``failure()``."""
    deadline = time.monotonic() + timeout
    while not ready() and not stop:
        if time.monotonic() > deadline:
            raise RecorderError(failure())
        time.sleep(0.005)
