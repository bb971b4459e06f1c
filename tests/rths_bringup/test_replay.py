"""rths replay republishes a run on ROS 2: a subscriber receives every message, in order, identical to the bag."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest

from rths_analysis.bag import read_raw
from tests.support import ROOT, SUPPORT
from tests.support.domains import held_domain

pytestmark = pytest.mark.ros
TOPICS = ['/clock', '/rths/ip/command', '/rths/wrench/feedback', '/rths/exp/contact/toe']


@pytest.fixture
def domain() -> Iterator[str]:
    """The test's ROS_DOMAIN_ID, in 120..139, held while it runs (other test sessions share the machine)."""
    with held_domain(120, 139) as held:
        yield str(held)


@pytest.fixture(scope='module')
def short_run(tmp_path_factory) -> object:
    out = tmp_path_factory.mktemp('replay') / 'run'
    done = subprocess.run([sys.executable, '-m', 'rths_bringup', 'sim', '-s', 'npc', '-o', str(out), '--set',
                           'run.t_stop=0.2'], cwd=ROOT, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    return out


@pytest.mark.parametrize('rate', ['0', '2', 'bare'])
def test_replay_delivers_the_bag(short_run, tmp_path, rate, domain):
    """At full speed, at twice the pace, and from a bare .mcap file (no metadata.yaml)."""
    source = short_run
    if rate == 'bare':
        source = tmp_path / 'npc.mcap'
        shutil.copy(short_run / 'bag' / 'bag.mcap', source)
        rate = '0'
    env = {**os.environ, 'ROS_DOMAIN_ID': domain}
    received = tmp_path / 'received.json'
    listener = subprocess.Popen([sys.executable, str(SUPPORT / 'replay_listener.py'), str(received),
                                 str(2001 * len(TOPICS)), *TOPICS], env=env, stdout=subprocess.PIPE, text=True)
    try:
        assert listener.stdout is not None and listener.stdout.readline().strip() == 'ready'
        start = time.monotonic()
        done = subprocess.run([sys.executable, '-m', 'rths_bringup', 'replay', str(source), '--rate', rate,
                               '--wait-subscribers', '1', *[f'--topics={t}' for t in TOPICS[1:]]], env=env, cwd=ROOT,
                              capture_output=True, text=True, timeout=120, check=False)
        elapsed = time.monotonic() - start
        assert done.returncode == 0, done.stderr
        assert 'replay: published 8004 messages on 4 topic(s), 0.2000 s of simulated time' in done.stderr
        assert 'warning' not in done.stderr
        listener.wait(timeout=60)
    finally:
        listener.kill()
    got = json.loads(received.read_text())
    raws, _, _ = read_raw(short_run, TOPICS)
    for topic in TOPICS:
        assert got[topic] == [bytes(r).hex() for r in raws[topic]], topic  # every message, in order, identical
    if rate == '2':
        assert elapsed >= 0.1  # 0.2 s of simulated time at twice the pace


def test_waiting_for_subscribers_says_what_it_waits_for(short_run, tmp_path, domain):
    """All topics selected, one subscribed: it names the others, gives up after --wait-timeout; SIGTERM ends it 143."""
    env = {**os.environ, 'ROS_DOMAIN_ID': domain}
    listener = subprocess.Popen([sys.executable, str(SUPPORT / 'replay_listener.py'), str(tmp_path / 'got.json'),
                                 '2001', '/rths/ip/command'], env=env, stdout=subprocess.PIPE, text=True)
    try:
        assert listener.stdout is not None and listener.stdout.readline().strip() == 'ready'
        done = subprocess.run([sys.executable, '-m', 'rths_bringup', 'replay', str(short_run), '--wait-subscribers',
                               '1', '--wait-timeout', '4'], env=env, cwd=ROOT, capture_output=True, text=True,
                              timeout=120, check=False)
        assert done.returncode == 1, done.stderr
        waiting = [line for line in done.stderr.splitlines() if line.startswith('replay: waiting for 1 subscriber')]
        assert waiting, done.stderr
        # 11 topics: /clock is not counted, /rths/ip/command has its subscriber, the other nine have none
        assert 'on each of 9 topic(s): /rths/exp/contact/heel (0), /rths/exp/contact/toe (0), ' in waiting[-1]
        assert '/rths/ip/command' not in waiting[-1] and '/clock' not in waiting[-1]
        lines = done.stderr.splitlines()
        gave_up = next(i for i, line in enumerate(lines)
                       if line.startswith('replay: gave up after 4 s (--wait-timeout)'))
        assert lines[gave_up + 1:] == ['replay: published nothing']  # the reason first, then what was sent

        proc = subprocess.Popen([sys.executable, '-m', 'rths_bringup', 'replay', str(short_run),
                                 '--wait-subscribers', '1', '--wait-timeout', '0'], env=env, cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert proc.stderr is not None
        line = proc.stderr.readline()
        while line and not line.startswith('replay: waiting'):
            line = proc.stderr.readline()
        proc.send_signal(signal.SIGTERM)
        _, rest = proc.communicate(timeout=60)
        assert proc.returncode == 143, rest
        assert "stopped by SIGTERM after 0.0000 s of the bag's 0.2000 s" in rest
        # the one subscribed topic alone: no wait, and the listener gets its samples and ends by itself
        done = subprocess.run([sys.executable, '-m', 'rths_bringup', 'replay', str(short_run), '--rate', '0',
                               '--topics', '/rths/ip/command', '--wait-subscribers', '1'], env=env, cwd=ROOT,
                              capture_output=True, text=True, timeout=120, check=False)
        assert done.returncode == 0, done.stderr
        assert listener.wait(timeout=60) == 0
    finally:
        listener.kill()
        listener.wait(timeout=30)


def test_a_truncated_bag_replays_what_it_holds_and_says_so(short_run, tmp_path, domain):
    cut = tmp_path / 'cut.mcap'
    data = (short_run / 'bag' / 'bag.mcap').read_bytes()
    cut.write_bytes(data[:len(data) // 2])
    env = {**os.environ, 'ROS_DOMAIN_ID': domain}
    done = subprocess.run([sys.executable, '-m', 'rths_bringup', 'replay', str(cut), '--rate', '0',
                           '--topics', '/rths/ip/command'], env=env, cwd=ROOT, capture_output=True, text=True,
                          timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    raws, _, truncated = read_raw(cut, ['/rths/ip/command', '/clock'])
    held = len(raws['/rths/ip/command'])
    assert truncated and 0 < held < 2001
    clocks = len(raws['/clock'])  # the recorder's /clock: the cut may fall between a sample's clock and its command
    assert held <= clocks <= held + 1
    assert f'replay: published {held + clocks} messages on 2 topic(s)' in done.stderr
    assert 'replay: warning: the bag ends early' in done.stderr


def test_a_compensated_bag_replays_what_a_viewer_sees_live(tmp_path, domain):
    """Without --topics: ip/compensated goes out under its live name and type beside the study's, byte for byte."""
    run = tmp_path / 'lead'
    done = subprocess.run([sys.executable, '-m', 'rths_bringup', 'sim', '-s', 'npc', '-o', str(run), '--set',
                           'run.t_stop=0.05', '--set', 'compensation.method=lead'], cwd=ROOT, capture_output=True,
                          text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    raws, types, _ = read_raw(run, [], None)
    assert '/rths/ip/compensated' in types
    topics = sorted(types)  # what a viewer of the live run subscribes to: every topic, by name
    env = {**os.environ, 'ROS_DOMAIN_ID': domain}
    received = tmp_path / 'received.json'
    listener = subprocess.Popen([sys.executable, str(SUPPORT / 'replay_listener.py'), str(received),
                                 str(sum(len(raws[t]) for t in topics)), *topics], env=env, stdout=subprocess.PIPE,
                                text=True)
    try:
        assert listener.stdout is not None and listener.stdout.readline().strip() == 'ready'
        done = subprocess.run([sys.executable, '-m', 'rths_bringup', 'replay', str(run), '--rate', '0',
                               '--wait-subscribers', '1'], env=env, cwd=ROOT, capture_output=True, text=True,
                              timeout=120, check=False)
        assert done.returncode == 0, done.stderr
        assert f'on {len(topics)} topic(s)' in done.stderr
        assert listener.wait(timeout=60) == 0
    finally:
        listener.kill()
        listener.wait(timeout=30)
    got = json.loads(received.read_text())
    for topic in topics:
        assert got[topic] == [bytes(r).hex() for r in raws[topic]], topic
