"""The loop across hosts (issue 16): namespaced hosts, Fast DDS over UDP between configured peers, a bad network.

Hosts are network namespaces joined by veth links (`rths_bringup.testbed.netns`); every address is
on an interface inside a namespace the test made, and every namespace, link and process is removed
when the test ends, also on failure. The faults come from `rths_bringup.testbed.netfault` in a
third namespace between the two links. Each ROS test runs the loop on its own ROS_DOMAIN_ID (140..149).
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from rths_analysis.compare import compare_bags
from rths_bringup import hosts
from rths_bringup.testbed import loop as loop_on_hosts
from rths_bringup.testbed import netns
from rths_common import cdr
from rths_common.ros import PROFILE_FILE
from tests.support import CONFIG, ROOT, messages

DOMAINS = (140 + (os.getpid() + i) % 10 for i in itertools.count())
"""Each run's own ROS_DOMAIN_ID, in 140..149 (test_distributed uses 150..229, replay 120..139)."""
T_STOP = 0.2
ROS_ARGS = ['--params-file', str(CONFIG / 'paper.yaml'), '--params-file', str(CONFIG / 'scenarios' / 'npc.yaml'),
            '-p', f'run.t_stop:={T_STOP}']
SPLIT = {'num_node': 'a', 'npc_node': 'a', 'transfer_node': 'b', 'exp_node': 'b', 'recorder': 'b'}
"""Loop neighbours together: the numerical side on one host, the rig's side (and the recorder) on the other."""
SAMPLES = round(T_STOP / 1e-4) + 1
DOWN_AFTER = 6000
"""Frames over the link before it goes down: discovery and some hundreds of samples (a run carries some 20 000)."""
XMLNS = {'f': hosts.FASTDDS_XMLNS}
SO_RCVBUFFORCE = 33


def namespaces() -> set[str]:
    done = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True, check=True)
    return {line.split()[0] for line in done.stdout.splitlines() if line.strip()}


@pytest.fixture
def clean_machine() -> Iterator[None]:
    """After the test: none of its namespaces is left (with them go their links and processes)."""
    yield
    assert not {n for n in namespaces() if n.startswith(f'rths{os.getpid()}x')}


@pytest.fixture(scope='module')
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The engine's run of the same parameters: what every run across hosts must equal."""
    out = tmp_path_factory.mktemp('hosts') / 'sim'
    done = subprocess.run([sys.executable, '-m', 'rths_bringup', 'sim', '-s', 'npc', '-o', str(out), '--set',
                           f'run.t_stop={T_STOP}'], cwd=ROOT, capture_output=True, text=True, check=False, timeout=300)
    assert done.returncode == 0, done.stderr
    return out


def interface_bytes(host: netns.Host) -> int:
    """Bytes the host's interface has received (the traffic that crossed the link)."""
    shown = subprocess.run(['ip', '-n', host.netns, '-j', '-s', 'link', 'show', host.interface], capture_output=True,
                           text=True, check=True).stdout
    return int(json.loads(shown)[0]['stats64']['rx']['bytes'])


def loop(net: netns.Network, out: Path, placement: dict[str, str], *params: str, timeout: float = 5.0,
         profiles: dict[str, Path] | None = None) -> loop_on_hosts.LoopOutcome:
    """The loop placed on the hosts, to its end; no process of it ever maps shared memory (UDP or TCP only).

    So none can be left in /dev/shm, and no sample can pass between hosts but over the link.
    ``profiles``: each process' own (default: its host's UDP peers profile).
    """
    if profiles is None:
        by_host = loop_on_hosts.udp_profiles(net, out / 'profiles')
        profiles = {name: by_host[host] for name, host in placement.items()}
    run = loop_on_hosts.LoopOnHosts(net, placement, out, [*ROS_ARGS, *params], next(DOMAINS), profiles)
    mapped: set[str] = set()
    done = threading.Event()

    def watch() -> None:
        while not done.is_set():
            for started in list(run.started.values()):
                with contextlib.suppress(OSError):
                    maps = Path(f'/proc/{started.proc.pid}/maps').read_text()
                    mapped.update(line.rsplit('/dev/shm/', 1)[1] for line in maps.splitlines() if '/dev/shm/' in line)
            mapped.difference_update({name for name in mapped if name.startswith('lttng-ust')})  # tracing's, not DDS'
            done.wait(0.05)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        run.start()
        outcome = run.wait(startup_timeout=60, timeout=timeout)
    finally:
        done.set()
        watcher.join()
    assert not mapped, f'shared memory mapped by the run: {sorted(mapped)}'
    return outcome


# -- without ROS: the profile and the forwarder ------------------------------------------------------

def test_the_peers_profile_is_udp_only_without_multicast_and_keeps_the_bench_settings():
    text = hosts.udp_peers_profile('10.231.1.1', ['10.231.1.1', '10.231.1.2', '10.231.1.3'], peers_range=6)
    root = ET.fromstring(text)
    (transport,) = root.findall('f:transport_descriptors/f:transport_descriptor', XMLNS)
    assert transport.findtext('f:type', namespaces=XMLNS) == 'UDPv4'
    assert transport.findtext('f:maxInitialPeersRange', namespaces=XMLNS) == '6'
    assert [a.text for a in transport.findall('f:interfaceWhiteList/f:address', XMLNS)] == ['10.231.1.1']
    rtps = root.find('f:participant/f:rtps', XMLNS)
    assert rtps is not None and rtps.findtext('f:useBuiltinTransports', namespaces=XMLNS) == 'false'
    assert [t.text for t in rtps.findall('f:userTransports/f:transport_id', XMLNS)] == ['rths_udp']
    peers = [a.text for a in rtps.findall('f:builtin/f:initialPeersList/f:locator/f:udpv4/f:address', XMLNS)]
    assert peers == ['10.231.1.1', '10.231.1.2', '10.231.1.3']
    meta = rtps.findall('f:builtin/f:metatrafficUnicastLocatorList/f:locator/f:udpv4/f:address', XMLNS)
    assert [a.text for a in meta] == ['10.231.1.1']
    assert rtps.findtext('f:builtin/f:avoid_builtin_multicast', namespaces=XMLNS) == 'true'
    assert 'ulticastLocatorList' not in text and '239.255' not in text
    writer = root.find('f:data_writer', XMLNS)  # the bench's own, unchanged
    bench = ET.parse(PROFILE_FILE).getroot().find('f:data_writer', XMLNS)
    assert writer is not None and bench is not None and shape(writer) == shape(bench)
    # one default participant, the generated one, announcing itself as often as the bench's does
    assert len(root.findall('f:participant', XMLNS)) == 1
    announce = 'f:builtin/f:discovery_config/f:leaseAnnouncement'
    ours = rtps.find(announce, XMLNS)
    theirs = ET.parse(PROFILE_FILE).getroot().find(f'f:participant/f:rtps/{announce}', XMLNS)
    assert ours is not None and theirs is not None and shape(ours) == shape(theirs)


def shape(element: ET.Element) -> tuple:
    """An XML element as tag, attributes, text and children, whitespace aside."""
    return (element.tag, element.attrib, (element.text or '').strip(), [shape(child) for child in element])


def test_the_command_line_prints_the_profiles_of_real_machines(tmp_path):
    udp = subprocess.run([sys.executable, '-m', 'rths_bringup.hosts', 'udp', '192.168.10.2', '192.168.10.1',
                          '192.168.10.2'], capture_output=True, text=True, check=True).stdout
    assert udp == hosts.udp_peers_profile('192.168.10.2', ['192.168.10.1', '192.168.10.2'])
    files = [tmp_path / name for name in ('b.key', 'b.pem', 'ca.pem', 'dh.pem')]
    tls = subprocess.run([sys.executable, '-m', 'rths_bringup.hosts', 'tls', '192.168.10.2:5103', '--connect',
                          '192.168.10.1:5100', '192.168.10.2:5102', '--key', str(files[0]), '--cert', str(files[1]),
                          '--ca', str(files[2]), '--dh', str(files[3])], capture_output=True, text=True,
                         check=True).stdout
    assert tls == hosts.tls_peers_profile('192.168.10.2', 5103, [('192.168.10.1', 5100), ('192.168.10.2', 5102)],
                                          hosts.TlsFiles(*files))
    root = ET.fromstring(tls)
    peers = [(loc.findtext('f:address', namespaces=XMLNS), loc.findtext('f:physical_port', namespaces=XMLNS))
             for loc in root.findall('f:participant/f:rtps/f:builtin/f:initialPeersList/f:locator/f:tcpv4', XMLNS)]
    assert peers == [('192.168.10.1', '5100'), ('192.168.10.2', '5102')]
    assert root.findtext('f:transport_descriptors/f:transport_descriptor/f:tls/f:verify_file',
                         namespaces=XMLNS) == str(files[2])


def test_hosts_are_removed_with_their_links_and_processes():
    before = namespaces()
    with netns.network(['a', 'b', 'c']) as net:
        made = set(net.namespaces)
        assert len(made) == 4 and made.isdisjoint(before)  # three hosts and their switch
        sleeper = net.start('sleeper', net.hosts['c'].netns, ['sleep', '600'], os.environ)
        a, c = net.hosts['a'], net.hosts['c']
        with (netns.in_netns(c.netns, lambda: socket.socket(socket.AF_INET, socket.SOCK_DGRAM)) as rx,
              netns.in_netns(a.netns, lambda: socket.socket(socket.AF_INET, socket.SOCK_DGRAM)) as tx):
            rx.bind((c.address, 9000))
            rx.settimeout(5)
            tx.sendto(b'across the switch', (c.address, 9000))
            assert rx.recvfrom(100) == (b'across the switch', (a.address, tx.getsockname()[1]))
    assert sleeper.proc.poll() is not None
    assert not made & namespaces()


class Datagrams:
    """Numbered UDP datagrams from host a to host b through the forwarder, and what arrived when."""

    def __init__(self, net: netns.Network) -> None:
        a, b = net.hosts['a'], net.hosts['b']
        self.target = (b.address, 9000)
        self.rx = netns.in_netns(b.netns, lambda: socket.socket(socket.AF_INET, socket.SOCK_DGRAM))
        self.rx.setsockopt(socket.SOL_SOCKET, SO_RCVBUFFORCE, 16 * 2**20)  # read only after the last is sent
        self.rx.bind(self.target)
        self.rx.settimeout(0.5)
        self.tx = netns.in_netns(a.netns, lambda: socket.socket(socket.AF_INET, socket.SOCK_DGRAM))

    def send(self, count: int, every_s: float, during: dict[int, Callable[[], None]] | None = None) -> dict[int, float]:
        sent = {}
        for i in range(count):
            if during and i in during:
                during[i]()
            sent[i] = time.monotonic()
            self.tx.sendto(struct.pack('!I', i).ljust(200, b'x'), self.target)
            time.sleep(every_s)
        return sent

    def received(self) -> list[tuple[int, float]]:
        got = []
        with self.rx:
            while True:
                try:
                    data = self.rx.recv(2048)
                except TimeoutError:
                    break
                got.append((struct.unpack('!I', data[:4])[0], time.monotonic()))
        self.tx.close()
        return got


def forwarded(options: list[str], count: int, every_s: float, tmp_path: Path,
              down_at: int | None = None) -> tuple[dict[int, float], list[tuple[int, float]], dict]:
    with netns.network(['a', 'b'], forwarder=True) as net:
        forwarder = net.start_forwarder(options, tmp_path / 'forwarder.jsonl')
        pair = Datagrams(net)
        during = {down_at: lambda: os.kill(forwarder.proc.pid, signal.SIGUSR1)} if down_at is not None else None
        sent = pair.send(count, every_s, during)
        got = pair.received()
        net.stop([forwarder])
    report = netns.forwarder_report(tmp_path / 'forwarder.jsonl')
    return sent, got, report['p0->p1']


def test_the_forwarder_carries_every_frame_unchanged_when_told_nothing(tmp_path, clean_machine):
    sent, got, counts = forwarded([], 300, 0.0005, tmp_path)
    assert [i for i, _ in got] == list(sent)
    assert counts['received'] == counts['forwarded'] == 300
    assert counts['lost'] == counts['duplicated'] == counts['reordered'] == counts['stalled'] == 0


def test_the_forwarder_loses_five_percent(tmp_path, clean_machine):
    sent, got, counts = forwarded(['--loss', '0.05', '--seed', '3'], 2000, 0.0002, tmp_path)
    numbers = [i for i, _ in got]
    assert numbers == sorted(numbers) and len(set(numbers)) == len(numbers)
    assert counts['lost'] == len(sent) - len(numbers)
    assert 0.03 < counts['lost'] / len(sent) < 0.07


def test_the_forwarder_duplicates_and_reorders(tmp_path, clean_machine):
    sent, got, counts = forwarded(['--duplicate', '0.05', '--reorder', '0.05', '--reorder-ms', '2'], 2000, 0.0002,
                                  tmp_path)
    numbers = [i for i, _ in got]
    assert set(numbers) == set(sent)
    assert len(numbers) - len(sent) == counts['duplicated'] > 40
    overtaken = sum(1 for before, after in itertools.pairwise(numbers) if after < before)
    assert counts['reordered'] > 40 and overtaken > 40


def test_the_forwarder_stalls_in_delay_spikes_and_goes_down_when_told(tmp_path, clean_machine):
    sent, got, counts = forwarded(['--spike-every-ms', '100', '--spike-ms', '20'], 500, 0.001, tmp_path)
    delays = {i: at - sent[i] for i, at in got}
    assert [i for i, _ in got] == list(sent)  # a stall keeps the order
    assert counts['stalled'] > 50 and max(delays.values()) > 0.015
    sent, got, counts = forwarded(['--down-ms', '200'], 600, 0.001, tmp_path, down_at=100)
    numbers = [i for i, _ in got]
    missing = sorted(set(sent) - set(numbers))
    assert counts['down'] == len(missing)
    # some 200 ms of datagrams, however many the sender got out in them (fewer than one a millisecond when the
    # machine is loaded): at least half of it, for the forwarder's own scheduling at either end of the window
    assert sent[missing[-1]] - sent[missing[0]] > 0.1
    assert counts['after_down'] == len(numbers) - missing[0]  # every frame after the gap went on
    assert missing == list(range(missing[0], missing[-1] + 1)) and 100 <= missing[0] <= 105  # one gap, from then


# -- the loop across hosts ---------------------------------------------------------------------------

@pytest.mark.ros
def test_the_loop_on_two_hosts_equals_the_engine(tmp_path, reference, clean_machine):
    with netns.network(['a', 'b']) as net:
        outcome = loop(net, tmp_path / 'run', SPLIT)
        crossed = interface_bytes(net.hosts['a']), interface_bytes(net.hosts['b'])
    assert outcome.finished, (outcome.exit_codes, outcome.statuses)
    assert outcome.recorder is not None and outcome.recorder['reason'] == 'complete'
    result = compare_bags(tmp_path / 'run' / 'bag', reference / 'bag')
    assert result.identical, result.differences
    assert result.messages == SAMPLES * 11
    # every sample of the topics from host a reached host b over the link: some 1.5 MB of user data
    assert min(crossed) > 300_000


@pytest.mark.ros
def test_the_loop_on_three_hosts_equals_the_engine(tmp_path, reference, clean_machine):
    placement = {'num_node': 'a', 'npc_node': 'a', 'transfer_node': 'b', 'exp_node': 'c', 'recorder': 'c'}
    with netns.network(['a', 'b', 'c']) as net:
        outcome = loop(net, tmp_path / 'run', placement)
    assert outcome.finished, (outcome.exit_codes, outcome.statuses)
    result = compare_bags(tmp_path / 'run' / 'bag', reference / 'bag')
    assert result.identical, result.differences


RECOVERABLE = {
    'loss 5 %': (['--loss', '0.05'], 'lost'),
    'duplication 5 %': (['--duplicate', '0.05'], 'duplicated'),
    'reordering 5 %': (['--reorder', '0.05', '--reorder-ms', '2'], 'reordered'),
    '20 ms delay spikes': (['--spike-every-ms', '100', '--spike-ms', '20'], 'stalled'),
    'link down 1 s': (['--down-ms', '1000', '--down-after', str(DOWN_AFTER)], 'down'),
}


@pytest.mark.ros
@pytest.mark.parametrize('fault', list(RECOVERABLE))
def test_under_a_recoverable_fault_the_loop_carries_on_and_equals_the_engine(fault, tmp_path, reference,
                                                                              clean_machine):
    options, counted = RECOVERABLE[fault]
    with netns.network(['a', 'b'], forwarder=True) as net:
        forwarder = net.start_forwarder([*options, '--seed', '7'], tmp_path / 'forwarder.jsonl')
        outcome = loop(net, tmp_path / 'run', SPLIT)
        net.stop([forwarder])
    report = netns.forwarder_report(tmp_path / 'forwarder.jsonl')
    assert outcome.finished, (outcome.exit_codes, outcome.statuses)
    result = compare_bags(tmp_path / 'run' / 'bag', reference / 'bag')
    assert result.identical, result.differences
    # the fault acted on the loop's traffic in both directions
    assert report['p0->p1'][counted] > 0 and report['p1->p0'][counted] > 0, report
    if counted == 'down':
        assert report['downs'] == 1  # and the loop went on across the link once it came back:
        assert report['p0->p1']['after_down'] > 3000 and report['p1->p0']['after_down'] > 1000
        assert outcome.recorder is not None and outcome.recorder['last_at'] - outcome.recorder['first_at'] > 1.0


@pytest.mark.ros
def test_a_link_down_past_the_timeout_stops_cleanly_naming_the_silent_peers(tmp_path, reference, clean_machine):
    with netns.network(['a', 'b'], forwarder=True) as net:
        forwarder = net.start_forwarder(['--down-ms', 'inf', '--down-after', str(DOWN_AFTER)],
                                        tmp_path / 'forwarder.jsonl')
        started = time.monotonic()
        outcome = loop(net, tmp_path / 'run', SPLIT, '-p', 'ros.timeout:=2.0', timeout=2.0)
        assert time.monotonic() - started < 40  # start-up, the timeout, the last acknowledgements, the bag
        net.stop([forwarder])
    assert netns.forwarder_report(tmp_path / 'forwarder.jsonl')['downs'] == 1
    assert not outcome.finished
    statuses = outcome.statuses
    # each side names the node across the link it waited for, the input and the sample
    assert statuses['npc_node'] is not None and statuses['npc_node']['status'] == 'timeout'
    assert statuses['npc_node']['producer'] in ('transfer_node', 'exp_node')  # both on b: whichever it awaited
    assert statuses['transfer_node'] is not None and statuses['transfer_node']['status'] == 'timeout'
    assert statuses['transfer_node']['producer'] == 'num_node'
    silent = outcome.silent_peers()
    npc_input = {'transfer_node': '/rths/ip/actual', 'exp_node': '/rths/wrench/measured'}
    producer = statuses['npc_node']['producer']
    assert any(s.startswith(f'npc_node on a: no {npc_input[producer]} from {producer} on b for t_k = ') for s in silent)
    assert any(s.startswith('transfer_node on b: no /rths/ip/command from num_node on a for t_k = ') for s in silent)
    for name in ('npc_node', 'transfer_node'):
        status = statuses[name]
        assert status is not None and math.isclose(status['t_k'], status['sample'] * 1e-4, abs_tol=1e-12)
        assert 100 < status['sample'] < SAMPLES - 1
    # the bag is valid and holds, on every topic, the engine's samples without a gap up to where it stopped
    assert outcome.recorder is not None and outcome.recorder['reason'] == 'stopped by SIGINT'
    got, want = messages(tmp_path / 'run' / 'bag'), messages(reference / 'bag')
    assert set(got) == set(want)
    for topic, raws in got.items():
        assert raws == want[topic][:len(raws)], topic
        assert [cdr.stamp_of(r) for r in raws] == [k * 100_000 for k in range(len(raws))], topic
        assert 100 < len(raws) < SAMPLES, topic
    # what transfer_node on b got last of ip/command is what it had when the link went: the recorder beside it too
    assert len(got['/rths/ip/command']) <= statuses['transfer_node']['sample'] + 1


# -- TLS: Fast DDS' TCP transport with TLS, certificates made here ------------------------------------

class Sniffer:
    """What crosses a host's interface: TCP payload bytes, TLS records, UDP datagrams, any plain RTPS."""

    def __init__(self, host: netns.Host) -> None:
        self.sock = netns.in_netns(host.netns, lambda: socket.socket(socket.AF_PACKET, socket.SOCK_RAW,
                                                                      socket.htons(0x0003)))
        self.sock.bind((host.interface, 0))
        self.sock.settimeout(0.1)
        self.tcp_bytes = self.tls_records = self.udp = self.plain = 0
        self.seen: list[str] = []
        """The first plain RTPS segments and UDP datagrams: ports and their first bytes, for a failure's words."""
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> Sniffer:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._done.set()
        self._thread.join()
        self.sock.close()

    def _run(self) -> None:
        while not self._done.is_set():
            try:
                frame = self.sock.recv(65536)
            except TimeoutError:
                continue
            if frame[12:14] != b'\x08\x00':  # IPv4 only (there is nothing else on these links)
                continue
            header = (frame[14] & 0x0F) * 4
            protocol, body = frame[23], frame[14 + header:]
            if protocol == 17:
                self.udp += 1
                self._keep('UDP', body, body[8:])
            elif protocol == 6:
                payload = body[(body[12] >> 4) * 4:]
                self.tcp_bytes += len(payload)
                self.tls_records += payload.startswith(b'\x17\x03\x03')  # TLS 1.2/1.3 application data
                # a plain connection's every segment starts with Fast DDS's RTCP header (or RTPS): searching the
                # ciphertext for the four letters instead finds them by chance (5 MB: some 0.2 % of runs)
                if payload.startswith((b'RTCP', b'RTPS')):
                    self.plain += 1
                    self._keep('TCP', body, payload)

    def _keep(self, kind: str, body: bytes, payload: bytes) -> None:
        if len(self.seen) < 5:
            ports = int.from_bytes(body[0:2], 'big'), int.from_bytes(body[2:4], 'big')
            self.seen.append(f'{kind} {ports[0]} -> {ports[1]}: {payload[:24].hex()}')


@pytest.mark.ros
def test_the_loop_over_tls_between_two_hosts_equals_the_engine_and_nothing_crosses_in_clear(tmp_path, reference,
                                                                                            clean_machine):
    """Fast DDS 2.14's TCPv4 transport with TLS (the wheel's libfastrtps carries OpenSSL 1.1.1), both ends verified."""
    pki = loop_on_hosts.make_certificates(tmp_path / 'pki', ['a', 'b'])
    with netns.network(['a', 'b']) as net:
        profiles = loop_on_hosts.tls_profiles(net, SPLIT, pki, tmp_path / 'profiles')
        with Sniffer(net.hosts['b']) as wire:
            outcome = loop(net, tmp_path / 'run', SPLIT, profiles=profiles)
    assert outcome.finished, (outcome.exit_codes, outcome.statuses)
    result = compare_bags(tmp_path / 'run' / 'bag', reference / 'bag')
    assert result.identical, result.differences
    assert wire.tcp_bytes > 300_000 and wire.tls_records > 1000  # the samples went over TLS
    assert wire.plain == 0 and wire.udp == 0, wire.seen  # and nothing else: no RTPS in clear, no UDP at all


@pytest.mark.ros
@pytest.mark.slow
def test_a_host_whose_certificate_the_ca_did_not_sign_never_joins_the_loop(tmp_path, clean_machine):
    pki = loop_on_hosts.make_certificates(tmp_path / 'pki', ['a'])
    pki['b'] = loop_on_hosts.make_certificates(tmp_path / 'rogue', ['b'], authority='another CA')['b']
    with netns.network(['a', 'b']) as net:
        profiles = loop_on_hosts.tls_profiles(net, SPLIT, pki, tmp_path / 'profiles')
        with Sniffer(net.hosts['b']) as wire:
            outcome = loop(net, tmp_path / 'run', SPLIT, '-p', 'ros.startup_timeout:=6.0', profiles=profiles)
    assert not outcome.finished
    statuses = outcome.statuses
    # on each host the nodes found their neighbours there, never the ones across the link
    for name in ('num_node', 'npc_node', 'transfer_node', 'exp_node'):
        status = statuses[name]
        assert status is not None and status['status'] == 'timeout', (name, status)
        assert status['message'].endswith('appeared within 6.0 s'), status['message']
    assert not (tmp_path / 'run' / 'logs' / 'recorder.go').exists()  # the loop never connected
    assert wire.tcp_bytes > 0 and wire.tls_records == 0 and wire.plain == 0  # handshakes failed, nothing else
