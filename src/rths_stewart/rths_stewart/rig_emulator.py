"""`rig_emulator`: the virtual rig (`RigTwin`) behind the rig protocol over UDP, in place of a real controller.

    rig_emulator [--params-file FILE]... [--set KEY=VALUE]... [--host 127.0.0.1] [--port 0]
                 [--mode stepped|paced] [--realtime] [--once] [--gone-after 30]

A move (a ramp's setpoint outside the loop) advances the legs alone one exchange in either
mode: the driver paces its ramps. `stepped`: each setpoint datagram advances the twin one
exchange (N samples of ΔT) and the reply is the rig at the next exchange, so a run against it
equals the in-process `sim` backend.
`paced`: from the first setpoint on (the loop's t_0; until then the rig rests where it was
activated) the twin advances one sample per ΔT of the wall clock, as a controller's servo
loop does (absolute deadlines: samples owed after a stall are caught up, one between two
looks at the socket), with the newest setpoint, and each request is answered at once with the
newest sample's measurement. `--realtime` schedules it as the parameters' realtime.* say
(SCHED_FIFO by default, memory locked, no collection pauses), as a controller's servo loop
is: without it the loop's real-time nodes may starve it. It prints ``rig_emulator listening
on udp://HOST:PORT`` when ready; with ``--once`` it ends after the first deactivate.
A driver that drives the rig (a setpoint or a move, one per exchange) and then sends nothing
for ``--gone-after`` s after the reply is gone: the rig holds, and with ``--once`` the emulator
ends. After a configure, an activate, a hold or a deactivate the rig rests and waits however
long: the driver, or an operator (``ros2 lifecycle set``), takes those steps in its own time.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import select
import signal
import socket
import struct
import sys
import time
import zlib
from collections.abc import Sequence
from types import FrameType

from rths_common.paramfiles import load
from rths_common.realtime import collector_paused, prepare
from rths_exp.equilibrium import load_solver
from rths_stewart.backends.base import NAN6, Measurement, Status
from rths_stewart.emulated_controller import BREAKS, FAULT_VERSION, Emulator
from rths_stewart.errors import ProtocolError
from rths_stewart.protocol import VERSION, Kind, decode_request, encode_reply, request_header
from rths_stewart.rig_twin import load_compiled

DRIVER_GONE_S = 30.0
"""No request for this long while the driver drives the rig: it is gone (the rig holds; ``--once`` ends)."""
KINDS = frozenset(int(kind) for kind in Kind)
DRIVING = (Kind.SETPOINT, Kind.MOVE)
"""Requests a driver sends one per exchange: after the reply to one, the next is due (the driver-gone clock runs)."""


def serve(emulator: Emulator, sock: socket.socket, once: bool, gone_after: float = DRIVER_GONE_S,
          reply_delay: float = 0.0) -> None:
    """Answer datagrams until a deactivate (with ``once``) or a signal, each ``reply_delay`` s after it came.

    A driver that drives the rig (setpoints in the loop, moves in a ramp: one per exchange) and
    then sends nothing for ``gone_after`` s after the reply is gone: the rig holds (its paced
    twin stops), and with ``once`` the emulator ends. After a configure, an activate, a hold or
    a deactivate the rig is at rest and waits for the driver however long: those are steps of a
    lifecycle that the driver, or its operator, takes in their own time. A delayed reply is
    composed when its request comes and sent when it is due; a paced twin runs on meanwhile.
    """
    period = emulator.params.run.dt
    released = 0
    answered: float | None = None  # when the reply to the last setpoint or move went out (None: none is due)
    pending: tuple[float, bytes, tuple[str, int], Kind] | None = None  # a delayed reply: due, datagram, peer, kind
    if emulator.paced:
        emulator.clock_ns = emulator.paced_clock_ns
    while True:
        if pending is not None and time.monotonic() >= pending[0]:
            sock.sendto(pending[1], pending[2])
            answered = time.monotonic() if pending[3] in DRIVING else None
            if once and pending[3] == Kind.DEACTIVATE:
                return
            pending = None
        timeout: float | None = None if answered is None else max(0.0, answered + gone_after - time.monotonic())
        start = emulator.started
        if emulator.paced and emulator.state == 'active' and start is not None:
            if int((time.monotonic() - start) / period) > released:  # absolute deadlines: samples owed are
                released += 1  # caught up one at a time, a look at the socket between two: requests are
                emulator.advance(1)  # answered at once, within a sample, also while the twin is behind
            timeout = min(timeout or math.inf, max(0.0, start + (released + 1) * period - time.monotonic()))
        if pending is not None:
            timeout = min(math.inf if timeout is None else timeout, max(0.0, pending[0] - time.monotonic()))
        # a request already there is never a silence; none is taken while a reply is due
        ready, _, _ = select.select([sock] if pending is None else [], [], [], timeout)
        if pending is not None:
            continue
        if not ready:
            if answered is not None and time.monotonic() - answered >= gone_after:
                print(f'rig_emulator: no request for {gone_after} s: the driver is gone, the rig holds',
                      file=sys.stderr, flush=True)
                emulator.state = 'holding' if emulator.state == 'active' else emulator.state
                if once:
                    return
                answered = None
            continue
        came = time.monotonic()
        data, peer = sock.recvfrom(65536)
        reply = answer(emulator, data, peer)
        if reply is None:
            continue
        kind, datagram = reply
        if kind == Kind.ACTIVATE:
            released = 0
        if reply_delay > 0.0:
            pending = (came + reply_delay, datagram, peer, kind)
            continue
        sock.sendto(datagram, peer)
        answered = time.monotonic() if kind in DRIVING else None
        if once and kind == Kind.DEACTIVATE:
            return


def answer(emulator: Emulator, data: bytes, peer: tuple[str, int]) -> tuple[Kind, bytes] | None:
    """The reply to one datagram, and the kind it answers; None for one dropped (not a request of the protocol).

    A request of another protocol version is answered with a fault (`FAULT_VERSION`) in this one's, which names
    both. An emulator told to break a rule (`BREAKS`, test-only) breaks it here or in its `Emulator`.
    """
    breaks = emulator.breaks
    try:
        request = decode_request(data)
    except ProtocolError as err:
        header = request_header(data)
        if 'crc' in breaks and 'checksum' in str(err):
            return answer(emulator, data[:-4] + struct.pack('<I', zlib.crc32(data[:-4])), peer)
        if header is not None and header[0] != VERSION and header[1] in KINDS and 'version' not in breaks:
            print(f'rig_emulator: refused a request of protocol version {header[0]} from {peer}',
                  file=sys.stderr, flush=True)
            kind = Kind(header[1])
            refusal = Measurement(header[2], emulator.t_ns, Status.FAULT, FAULT_VERSION, NAN6, NAN6)
            return kind, encode_reply(kind, refusal, emulator.stated_terms)
        emulator.malformed += 1
        print(f'rig_emulator: dropped a datagram from {peer}: {err}', file=sys.stderr, flush=True)
        return None
    if request.kind == Kind.SETPOINT and emulator.started is None and emulator.state == 'active':
        emulator.started = time.monotonic()
    if request.kind == Kind.ACTIVATE:
        emulator.started = None
    m = emulator.handle(request)
    emulator.replies += 1
    if 'sequence' in breaks:
        m = dataclasses.replace(m, sequence=emulator.replies)
    if 'stamp' in breaks:
        m = dataclasses.replace(m, t_reply_ns=m.t_ns - 1)
    return request.kind, encode_reply(request.kind, m, emulator.stated_terms)


def _stop(_signum: int, _frame: FrameType | None) -> None:
    raise SystemExit(0)


def main(argv: Sequence[str] | None = None) -> None:
    """The executable."""
    parser = argparse.ArgumentParser(prog='rig_emulator', description=__doc__.split('\n\n')[0])
    parser.add_argument('--params-file', action='append', default=[], help='ROS 2 parameter file (repeatable)')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE', help='parameter override')
    parser.add_argument('--host', default='127.0.0.1')
    parser.add_argument('--port', type=int, default=0, help='0: any free port (printed)')
    parser.add_argument('--mode', choices=('stepped', 'paced'), default='stepped',
                        help='stepped: one exchange per setpoint (default); paced: by the wall clock')
    parser.add_argument('--realtime', action='store_true',
                        help="schedule as realtime.* says (policy, priority, memory lock, collector)")
    parser.add_argument('--once', action='store_true', help='end after the first deactivate (or --gone-after)')
    parser.add_argument('--reply-delay', type=float, default=0.0, metavar='S',
                        help='answer each request S seconds after it came (a slow controller; default 0)')
    parser.add_argument('--break', dest='breaks', action='append', default=[], choices=sorted(BREAKS),
                        metavar='RULE', help='test-only: break one rule of the protocol (repeatable): '
                        + '; '.join(f'{k}: {v}' for k, v in BREAKS.items()))
    parser.add_argument('--gone-after', type=float, default=DRIVER_GONE_S, metavar='S',
                        help='no request for S seconds after the reply to a setpoint or a move: the driver is gone '
                             '(hold; --once: end); after a configure, activate, hold or deactivate the rig waits '
                             'however long')
    args = parser.parse_args(argv)
    signal.signal(signal.SIGTERM, _stop)
    params = load(args.params_file, args.set)
    emulator = Emulator(params, args.mode == 'paced', frozenset(args.breaks))
    load_solver()  # a configure starts the specimen at its equilibrium and must be answered within reply_timeout
    load_compiled()  # and the first setpoint within it too
    if args.realtime:
        setup = prepare(params.realtime).as_dict()
        print(f'rig_emulator: real-time scheduling {setup}', file=sys.stderr, flush=True)
    # bound only once ready to answer: until then the host refuses a driver's requests, and the driver sends
    # them again (stewart.connect_timeout) instead of waiting out a reply timeout on a queued request
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((args.host, args.port))
    host, port = sock.getsockname()[:2]
    print(f'rig_emulator listening on udp://{host}:{port} ({args.mode})', flush=True)
    try:
        with collector_paused(args.realtime and params.realtime.freeze_gc):
            serve(emulator, sock, args.once, 1e9 if 'silence' in args.breaks else args.gone_after,
                  args.reply_delay)
    except KeyboardInterrupt:
        pass
    finally:
        sock.close()


if __name__ == '__main__':
    main()
