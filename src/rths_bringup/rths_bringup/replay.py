"""Replay a recorded run on ROS 2: every message of the bag, with /clock, at the recorded pace scaled by R.

For a plotting tool (PlotJuggler, Foxglove with use_sim_time), or to drive a rig open loop
with a recorded command (``--topics /rths/ip/command``). By default every topic of the loop
the bag holds: the study's, and a compensated run's ip/compensated or a rig's diagnostics.
Messages go out serialised, exactly the bytes of the bag, in order of their header stamps
(simulated time); those of one sample go out together. A bag without /clock gets one Clock per sample.

    replay_node RUN [--rate R] [--topics T ...] [--wait-subscribers N]   (ROS_DOMAIN_ID from the environment)

QoS (`--qos`): by default the loop's own, reliable, keep-all, volatile: a subscriber matches
with volatile durability, reliable or best effort (a transient-local one does not). A reliable
keep-all subscriber slows the replay rather than lose a sample; a reliable keep-last one (most
viewers) holds only its last samples, and drops what it could not take in time: the replay
counts what it published, not what each reader kept. ``best-effort`` (keep last 100) never
waits for a viewer; ``transient-local`` (reliable, keep last 1) matches every subscriber.
``to_namespace`` publishes the bag's topics under another namespace (/rths/ip/command as
/rig2/ip/command), e.g. for a second viewer setup; /clock stays global.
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
from typing import Any, Literal

from rths_analysis.bag import read_raw
from rths_analysis.errors import BagError
from rths_common import cdr
from rths_common.topics import ALL_TOPICS, CLOCK, DEFAULT_NAMESPACE, TOPICS

Message = tuple[int, int, str, bytes]
"""(stamp in ns, order of the topic, topic, serialised message)."""
Qos = Literal['reliable', 'best-effort', 'transient-local']
WAIT_REPORT_S = 5.0
"""While waiting for subscribers, say again what is missing at least this often (and whenever it changes)."""
WAIT_QUIET_S = 1.0
"""The first word about waiting comes after this long: discovery alone takes some tenths of a second."""


@dataclass
class ReplayResult:
    """What was sent."""

    messages: int
    topics: dict[str, int]
    simulated_s: float
    wall_s: float
    stopped: str | None
    waited_out: str | None = None
    """Why nothing was sent: the subscribers did not come within the timeout."""
    truncated: str | None = None
    """Where the bag ends early, as the reader says it (a cut-off MCAP file is read up to its end)."""
    bag_s: float = 0.0
    """The span of the bag's messages (what a complete replay covers)."""


def summary_lines(result: ReplayResult) -> list[str]:
    """What the replay says when it ends: what it published, over which span, and why it stopped if it did."""
    lines = []
    if result.waited_out:
        return [result.waited_out, 'replay: published nothing']
    topics = len([name for name, count in result.topics.items() if count])
    line = (f'replay: published {result.messages} messages on {topics} topic(s), {result.simulated_s:.4f} s of '
            f'simulated time, in {result.wall_s:.2f} s')
    if result.stopped:
        line += f'; stopped by {result.stopped} after {result.simulated_s:.4f} s of the bag\'s {result.bag_s:.4f} s'
    lines.append(line)
    if result.truncated:
        lines.append(f'replay: warning: the bag ends early ({result.truncated}); its {result.bag_s:.4f} s were '
                     'replayed, what the run wrote after is not in the file')
    return lines


def timeline(run: Path, topics: Sequence[str] | None, namespace: str = DEFAULT_NAMESPACE) -> tuple[
        list[Message], dict[str, str], str | None]:
    """Every message to send, in stamp order, the type of each topic, and where the bag ends early (or None).

    By default the study's topics, and those a bag holds beyond them (a compensated run's
    ip/compensated, a rig's diagnostics): what a viewer of the live run sees.
    """
    known = [t.resolve(namespace) for t in ALL_TOPICS]
    chosen = list(dict.fromkeys([*(topics or known), '/clock']))  # /clock always goes out
    raws, types, truncated = read_raw(run, [], chosen)
    if '/clock' not in types:
        chosen.remove('/clock')
    if not topics:  # the study's topics must be there, the others only where the run had them
        required = {t.resolve(namespace) for t in TOPICS}
        chosen = [name for name in chosen if name in types or name in required]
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
    return merged, {name: types[name] for name in {m[2] for m in merged}}, truncated


def renamed(topic: str, namespace: str, to_namespace: str | None) -> str:
    """The name a topic of the bag is published under: its namespace replaced by ``to_namespace`` (if given)."""
    prefix = namespace.rstrip('/') + '/'
    if to_namespace is None or not topic.startswith(prefix):
        return topic
    return '/' + '/'.join(p for p in (*to_namespace.split('/'), topic[len(prefix):]) if p)


def qos_profile(qos: Qos) -> Any:  # noqa: ANN401 - an rclpy QoSProfile
    """The publishers' QoS: the loop's, best effort, or transient local (see the module's docstring)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: PLC0415

    from rths_common.ros import LOOP_QOS  # noqa: PLC0415

    if qos == 'best-effort':
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)
    if qos == 'transient-local':
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return LOOP_QOS


def waited_for(selected: Sequence[str], topics: Sequence[str] | None) -> list[str]:
    """The topics --wait-subscribers counts on: those chosen (/clock only if chosen), else every one but /clock."""
    if topics:
        return [name for name in selected if name in topics]
    return [name for name in selected if name != '/clock']


def waiting_text(missing: dict[str, int], wanted: int) -> str:
    """What the replay waits for, topic by topic with the subscribers it has."""
    shown = ', '.join(f'{name} ({count})' for name, count in missing.items())
    return (f'replay: waiting for {wanted} subscriber(s) on each of {len(missing)} topic(s): {shown}; '
            'Ctrl-C to stop, --topics to choose fewer')


def replay(run: Path, *, rate: float, topics: Sequence[str] | None = None, wait_subscribers: int = 0,
           namespace: str = DEFAULT_NAMESPACE, timeout: float | None = 60.0, qos: Qos = 'reliable',
           progress: Callable[[int, int], None] | None = None,
           say: Callable[[str], None] | None = None, to_namespace: str | None = None) -> ReplayResult:
    """Publish the run; ``rate`` 1 is the recorded pace, 2 twice as fast, 0 as fast as possible.

    With ``wait_subscribers`` N it first waits until every topic of `waited_for` has N subscribers,
    telling ``say`` which topics lack them whenever that changes; past ``timeout`` s (None: never)
    it gives up and sends nothing.
    """
    import rclpy  # noqa: PLC0415 - only a replay needs ROS
    from rclpy.node import Node  # noqa: PLC0415
    from rclpy.signals import SignalHandlerOptions  # noqa: PLC0415

    from rths_common.ros import msg_class, prepare_environment  # noqa: PLC0415

    messages, types, truncated = timeline(run, topics, namespace)
    bag_s = (messages[-1][0] - messages[0][0]) * 1e-9 if messages else 0.0
    if truncated and say is not None:
        say(f'replay: warning: the bag ends early ({truncated}); replaying the {bag_s:.4f} s it holds')
    profile = qos_profile(qos)
    stopped: list[str] = []

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stopped.append(signal.Signals(signum).name)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    prepare_environment()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node('replay', namespace=to_namespace or namespace)
    publishers = {name: node.create_publisher(msg_class(msgtype), renamed(name, namespace, to_namespace), profile)
                  for name, msgtype in types.items()}
    sent = dict.fromkeys(publishers, 0)
    start = time.monotonic()
    counted = waited_for(sorted(publishers), topics)
    waited_out: str | None = None
    try:
        deadline = None if timeout is None else time.monotonic() + timeout
        told: tuple[tuple[str, int], ...] | None = None
        next_tell = time.monotonic() + WAIT_QUIET_S  # discovery takes a moment: no word if that is all
        while wait_subscribers > 0 and not stopped:
            missing = {name: publishers[name].get_subscription_count() for name in counted}
            missing = {name: count for name, count in missing.items() if count < wait_subscribers}
            if not missing:
                break
            now, state = time.monotonic(), tuple(missing.items())
            if say is not None and (now >= next_tell or (told is not None and state != told)):
                say(waiting_text(missing, wait_subscribers))
                told, next_tell = state, now + WAIT_REPORT_S
            if deadline is not None and time.monotonic() > deadline:
                waited_out = (f'replay: gave up after {timeout:g} s (--wait-timeout): '
                              + waiting_text(missing, wait_subscribers).removeprefix('replay: ').split(';')[0])
                break
            time.sleep(0.01)
        if waited_out is not None:
            messages = []
        handles = {name: p.handle for name, p in publishers.items()}
        t0 = last = messages[0][0] if messages else 0
        start = time.monotonic()
        for i, (stamp, _, name, data) in enumerate(messages):
            if stopped:
                break
            last = stamp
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
    simulated = (last - t0) * 1e-9 if messages and any(sent.values()) else 0.0
    return ReplayResult(sum(sent.values()), sent, simulated, wall, stopped[0] if stopped else None, waited_out,
                        truncated, bag_s)


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``replay_node`` (ROS_DOMAIN_ID from the environment)."""
    parser = argparse.ArgumentParser(prog='replay_node', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('run', type=Path)
    parser.add_argument('--rate', type=float, default=1.0, help='1: recorded pace; 0: as fast as possible')
    parser.add_argument('--topics', nargs='*',
                        help='absolute topic names (default: every topic of the loop the bag holds)')
    parser.add_argument('--wait-subscribers', type=int, default=0,
                        help='wait until each selected topic (all but /clock by default) has this many subscribers')
    parser.add_argument('--wait-timeout', type=float, default=60.0, help='seconds; 0: wait forever')
    parser.add_argument('--qos', choices=['reliable', 'best-effort', 'transient-local'], default='reliable')
    parser.add_argument('--namespace', default=DEFAULT_NAMESPACE, help="the bag's namespace (what to read)")
    parser.add_argument('--to-namespace', help='publish under this namespace instead of the bag\'s')
    options = parser.parse_args(argv)
    result = replay(options.run, rate=options.rate, topics=options.topics,
                    wait_subscribers=options.wait_subscribers, namespace=options.namespace,
                    timeout=options.wait_timeout or None, qos=options.qos,
                    say=lambda text: print(text, file=sys.stderr, flush=True), to_namespace=options.to_namespace)
    for line in summary_lines(result):
        print(line, file=sys.stderr)
    if result.waited_out:
        sys.exit(1)


if __name__ == '__main__':
    main()
