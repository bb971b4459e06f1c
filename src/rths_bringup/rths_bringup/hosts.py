"""The Fast DDS profile of a host on real machines: UDPv4 to a peers list, or TCPv4 with TLS, from the command line.

`udp_peers_profile` is Fast DDS over UDPv4 only, no multicast, discovery limited to the listed
peers, with the bench's own writer settings (rths_common/fastdds_profile.xml);
`tls_peers_profile` the same over TCPv4 with TLS, one profile per process. ``python -m
rths_bringup.hosts udp|tls …`` prints them (docs/GUIDE.md, "Across hosts"). The hosts the tests make
of network namespaces are in `rths_bringup.testbed`.
"""

from __future__ import annotations

import argparse
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from rths_common.ros import PROFILE_FILE

FASTDDS_XMLNS = 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'
PROFILES_ENV = 'FASTRTPS_DEFAULT_PROFILES_FILE'
DISCOVERY_RANGE = 'SYSTEM_DEFAULT'
"""ROS_AUTOMATIC_DISCOVERY_RANGE under which rmw_fastrtps leaves discovery to the XML profile."""
DEFAULT_PEERS_RANGE = 4
"""Participants (processes) per host that an initial peer reaches: Fast DDS' maxInitialPeersRange."""


def _q(tag: str) -> str:
    return f'{{{FASTDDS_XMLNS}}}{tag}'


def _sub(parent: ET.Element, tag: str, text: str | None = None) -> ET.Element:
    element = ET.SubElement(parent, _q(tag))
    if text is not None:
        element.text = text
    return element


def _locator(parent: ET.Element, kind: str, address: str, physical_port: int | None = None) -> None:
    inner = _sub(_sub(parent, 'locator'), kind)
    _sub(inner, 'address', address)
    if physical_port is not None:
        _sub(inner, 'physical_port', str(physical_port))


def _bench_profiles() -> list[ET.Element]:
    """The bench's own profiles (rths_common/fastdds_profile.xml), to carry into a generated profile."""
    return list(ET.parse(PROFILE_FILE).getroot())  # noqa: S314 - the package's own file


def _bench_writers() -> list[ET.Element]:
    """The bench's writer settings: its participant's become the generated participant's (`_participant`)."""
    return [e for e in _bench_profiles() if e.tag != _q('participant')]


def _bench_discovery() -> list[ET.Element]:
    """The bench participant's discovery settings (its announcement period)."""
    path = f'{_q("rtps")}/{_q("builtin")}/{_q("discovery_config")}'
    return [found for profile in _bench_profiles() if profile.tag == _q('participant')
            for found in profile.iterfind(path)]


def _document(transport: ET.Element, participant: ET.Element) -> str:
    ET.register_namespace('', FASTDDS_XMLNS)
    root = ET.Element(_q('profiles'))
    root.append(transport)
    root.append(participant)
    root.extend(_bench_writers())
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8" ?>\n' + ET.tostring(root, encoding='unicode') + '\n'


def _participant(transport_id: str) -> tuple[ET.Element, ET.Element, ET.Element]:
    """The generated participant, its rtps and its builtin element (with the bench's discovery settings)."""
    participant = ET.Element(_q('participant'), profile_name='rths_hosts', is_default_profile='true')
    rtps = _sub(participant, 'rtps')
    builtin = _sub(rtps, 'builtin')
    builtin.extend(_bench_discovery())
    _sub(_sub(rtps, 'userTransports'), 'transport_id', transport_id)
    _sub(rtps, 'useBuiltinTransports', 'false')
    return participant, rtps, builtin


def udp_peers_profile(own: str, peers: Sequence[str], peers_range: int = DEFAULT_PEERS_RANGE) -> str:
    """A Fast DDS profile for a host at ``own``: UDPv4 only on that address, discovery by unicast to ``peers``.

    ``peers`` are the addresses of every host of the run (this one included, for the other
    processes on it); each reaches ``peers_range`` participants per host. No multicast, no
    shared memory, and the bench's writer settings (heartbeat period, blocking time, NACK
    suppression). Used with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT, which leaves discovery
    to the profile.
    """
    descriptors = ET.Element(_q('transport_descriptors'))
    udp = _sub(descriptors, 'transport_descriptor')
    _sub(udp, 'transport_id', 'rths_udp')
    _sub(udp, 'type', 'UDPv4')
    _sub(udp, 'maxInitialPeersRange', str(peers_range))
    _sub(_sub(udp, 'interfaceWhiteList'), 'address', own)
    participant, rtps, builtin = _participant('rths_udp')
    _sub(builtin, 'avoid_builtin_multicast', 'true')
    _locator(_sub(builtin, 'metatrafficUnicastLocatorList'), 'udpv4', own)
    initial = _sub(builtin, 'initialPeersList')
    for peer in dict.fromkeys([own, *peers]):
        _locator(initial, 'udpv4', peer)
    default = ET.Element(_q('defaultUnicastLocatorList'))
    _locator(default, 'udpv4', own)
    rtps.insert(list(rtps).index(builtin) + 1, default)
    return _document(descriptors, participant)


@dataclass(frozen=True)
class TlsFiles:
    """One host's TLS material (PEM): its key and certificate, the CA that signed every host's, DH parameters."""

    private_key: Path
    certificate: Path
    ca: Path
    dh_params: Path


def tls_peers_profile(own: str, port: int, connect_to: Sequence[tuple[str, int]], tls: TlsFiles) -> str:
    """A Fast DDS profile for one process: TCPv4 with TLS, listening on ``own``:``port``.

    TCP needs a listening port per process, so each process has its own profile. Of each pair
    of processes exactly one connects to the other (``connect_to``: the ``(address, port)`` of
    the processes started before this one, see `tls_profiles`): where both connected to each
    other, Fast DDS 2.14 closed both connections at once and discovery never finished. Both
    ends verify the other's certificate against the CA, so a participant whose certificate the
    CA did not sign is refused in the handshake.
    """
    descriptors = ET.Element(_q('transport_descriptors'))
    tcp = _sub(descriptors, 'transport_descriptor')
    _sub(tcp, 'transport_id', 'rths_tls')
    _sub(tcp, 'type', 'TCPv4')
    _sub(_sub(tcp, 'interfaceWhiteList'), 'address', own)
    _sub(_sub(tcp, 'listening_ports'), 'port', str(port))
    _sub(tcp, 'enable_tcp_nodelay', 'true')  # Nagle's algorithm held each small sample for an ACK: 14 ms a step
    settings = _sub(tcp, 'tls')
    _sub(settings, 'private_key_file', str(tls.private_key))
    _sub(settings, 'cert_chain_file', str(tls.certificate))
    _sub(settings, 'tmp_dh_file', str(tls.dh_params))
    _sub(settings, 'verify_file', str(tls.ca))
    mode = _sub(settings, 'verify_mode')
    for flag in ('VERIFY_PEER', 'VERIFY_FAIL_IF_NO_PEER_CERT'):
        _sub(mode, 'verify', flag)
    options = _sub(settings, 'options')
    for flag in ('DEFAULT_WORKAROUNDS', 'SINGLE_DH_USE', 'NO_SSLV2', 'NO_SSLV3', 'NO_TLSV1', 'NO_TLSV1_1'):
        _sub(options, 'option', flag)
    participant, _, builtin = _participant('rths_tls')
    if connect_to:
        initial = _sub(builtin, 'initialPeersList')
        for address, peer_port in connect_to:
            _locator(initial, 'tcpv4', address, peer_port)
    return _document(descriptors, participant)


def _endpoint(text: str) -> tuple[str, int]:
    address, _, port = text.rpartition(':')
    return address, int(port)


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m rths_bringup.hosts udp|tls …``: a host's (or a process') Fast DDS profile for real machines."""
    parser = argparse.ArgumentParser(prog='python -m rths_bringup.hosts', description=main.__doc__)
    kinds = parser.add_subparsers(dest='kind', required=True)
    udp = kinds.add_parser('udp', help='UDPv4 to a peers list, no multicast: one profile per host')
    udp.add_argument('own', help="this host's address")
    udp.add_argument('peers', nargs='+', help="every host's address")
    udp.add_argument('--peers-range', type=int, default=DEFAULT_PEERS_RANGE, help='processes per host')
    tls = kinds.add_parser('tls', help='TCPv4 with TLS: one profile per process, each with its own port')
    tls.add_argument('own', type=_endpoint, help="this process' ADDRESS:PORT")
    tls.add_argument('--connect', type=_endpoint, nargs='*', default=[], help='ADDRESS:PORT of the processes '
                     'this one connects to (of each pair of processes exactly one lists the other)')
    for name in ('key', 'cert', 'ca', 'dh'):
        tls.add_argument(f'--{name}', type=Path, required=True)
    args = parser.parse_args(argv)
    if args.kind == 'udp':
        print(udp_peers_profile(args.own, args.peers, args.peers_range), end='')
    else:
        files = TlsFiles(args.key.resolve(), args.cert.resolve(), args.ca.resolve(), args.dh.resolve())
        print(tls_peers_profile(args.own[0], args.own[1], args.connect, files), end='')


if __name__ == '__main__':
    main()
