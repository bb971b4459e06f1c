"""Replay a recorded run on ROS 2: every message of the bag, with /clock, at the recorded pace scaled by R.

For a plotting tool (PlotJuggler, Foxglove with use_sim_time), or to drive a rig open loop
with a recorded command (``--topics /rths/ip/command``). Messages go out serialised, exactly
the bytes of the bag, in order of their header stamps (simulated time); those of one sample
go out together. A bag without /clock gets one Clock per sample.

    replay_node RUN [--rate R] [--topics T ...] [--wait-subscribers N]   (ROS_DOMAIN_ID from the environment)
"""

from __future__ import annotations

import argparse
import heapq
import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType

from rths_bringup.bag import BagError, read_raw
from rths_common import cdr
from rths_common.topics import CLOCK, DEFAULT_NAMESPACE, TOPICS

Message = tuple[int, int, str, bytes]
"""(stamp in ns, order of the topic, topic, serialised message)."""


@dataclass
class ReplayResult:
    """What was sent."""

    messages: int
    topics: dict[str, int]
    simulated_s: float
    wall_s: float
    stopped: str | None


def timeline(run: Path, topics: Sequence[str] | None, namespace: str = DEFAULT_NAMESPACE) -> tuple[
        list[Message], dict[str, str]]:
    """Every message to send, in stamp order, and the type of each topic."""
    known = [t.resolve(namespace) for t in TOPICS]
    chosen = list(dict.fromkeys([*(topics or known), '/clock']))  # /clock always goes out
    raws, types, _ = read_raw(run, [], chosen)
    if '/clock' not in types:
        chosen.remove('/clock')
    unknown = [name for name in chosen if name not in types]
    if unknown:
        raise BagError(f'{run}: no topic {", ".join(unknown)} in the bag (it has {", ".join(sorted(types))})')
    rank = {name: i for i, name in enumerate(known)}
    streams = [[(cdr.stamp_of(raw), rank.get(name, len(rank)), name, bytes(raw)) for raw in raws[name]]
               for name in chosen]
    merged = list(heapq.merge(*(sorted(s, key=lambda m: m[0]) for s in streams)))
    if '/clock' not in types:  # one Clock per sample
        stamps = sorted({m[0] for m in merged})
        merged = list(heapq.merge(merged, [(s, -1, '/clock', cdr.encode_clock(s)) for s in stamps]))
        types['/clock'] = CLOCK
    return merged, {name: types[name] for name in {m[2] for m in merged}}


def replay(run: Path, *, rate: float, topics: Sequence[str] | None = None, wait_subscribers: int = 0,
           namespace: str = DEFAULT_NAMESPACE, timeout: float = 30.0,
           progress: Callable[[int, int], None] | None = None) -> ReplayResult:
    """Publish the run; ``rate`` 1 is the recorded pace, 2 twice as fast, 0 as fast as possible."""
    import rclpy  # noqa: PLC0415 - only a replay needs ROS
    from rclpy.node import Node  # noqa: PLC0415
    from rclpy.signals import SignalHandlerOptions  # noqa: PLC0415

    from rths_common.ros import LOOP_QOS, msg_class, prepare_environment  # noqa: PLC0415

    messages, types = timeline(run, topics, namespace)
    stopped: list[str] = []

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stopped.append(signal.Signals(signum).name)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    prepare_environment()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node('replay', namespace=namespace)
    publishers = {name: node.create_publisher(msg_class(msgtype), name, LOOP_QOS) for name, msgtype in types.items()}
    sent = dict.fromkeys(publishers, 0)
    start = time.monotonic()
    try:
        deadline = time.monotonic() + timeout
        while any(p.get_subscription_count() < wait_subscribers for p in publishers.values()) and not stopped:
            if time.monotonic() > deadline:
                raise BagError(f'replay: fewer than {wait_subscribers} subscribers on every topic within {timeout} s')
            time.sleep(0.01)
        handles = {name: p.handle for name, p in publishers.items()}
        t0 = messages[0][0] if messages else 0
        start = time.monotonic()
        for i, (stamp, _, name, data) in enumerate(messages):
            if stopped:
                break
            if rate > 0 and (i == 0 or stamp != messages[i - 1][0]):
                wait = start + (stamp - t0) * 1e-9 / rate - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
            handles[name].publish_raw(data)
            sent[name] += 1
            if progress and i % 5000 == 0:
                progress(i, len(messages))
        for p in publishers.values():
            p.wait_for_all_acked()
    finally:
        wall = time.monotonic() - start
        node.destroy_node()
        rclpy.shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    simulated = (messages[-1][0] - messages[0][0]) * 1e-9 if messages else 0.0
    return ReplayResult(sum(sent.values()), sent, simulated, wall, stopped[0] if stopped else None)


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``replay_node`` (ROS_DOMAIN_ID from the environment)."""
    parser = argparse.ArgumentParser(prog='replay_node', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('run', type=Path)
    parser.add_argument('--rate', type=float, default=1.0, help='1: recorded pace; 0: as fast as possible')
    parser.add_argument('--topics', nargs='*', help='absolute topic names (default: every topic of the loop)')
    parser.add_argument('--wait-subscribers', type=int, default=0)
    parser.add_argument('--namespace', default=DEFAULT_NAMESPACE)
    options = parser.parse_args(argv)
    result = replay(options.run, rate=options.rate, topics=options.topics,
                    wait_subscribers=options.wait_subscribers, namespace=options.namespace)
    print(f'replayed {result.messages} messages ({result.simulated_s:.3f} s simulated) in {result.wall_s:.2f} s',
          file=sys.stderr)


if __name__ == '__main__':
    main()
