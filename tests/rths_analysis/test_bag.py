"""Run bags: every sample on the loop's topics, readable by rosbags and by the mcap reader (docs/ARCHITECTURE.md)."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from rths_analysis.bag import DEFAULT_COMPRESSION, fields_of, read_raw
from rths_bringup.runs import create_run_dir, simulate
from rths_common.planar import pose_to_fields, through_pose_codec, wrench_to_fields
from rths_common.topics import POSE, TOPICS, WRENCH
from rths_engine.engine import Simulation
from tests.support import ROOT, STUDY, scenario

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
TOPIC_NAMES = {topic.resolve() for topic in TOPICS}


def short_run(tmp_path: Path, storage: str) -> Path:
    out = tmp_path / storage
    create_run_dir(out, overwrite=False)
    summary = simulate(scenario('npc', 'run.t_stop=0.25'), out, scenario='npc', storage=storage,  # type: ignore[arg-type]
                       parameter_files=[], overrides=[])
    assert summary.finished and summary.samples == 2501
    return out


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_bag_round_trips_through_rosbags(tmp_path, storage):
    out = short_run(tmp_path, storage)
    rows = Simulation(scenario('npc', 'run.t_stop=0.25')).run()
    seen: dict[str, list] = {name: [] for name in TOPIC_NAMES}
    with Reader(out / 'bag') as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {t.resolve(): t.msgtype for t in TOPICS}
        assert reader.message_count == 2501 * len(TOPICS)
        for conn, timestamp, raw in reader.messages():
            msg = TYPESTORE.deserialize_cdr(raw, conn.msgtype)
            stamp = msg.clock if conn.topic == '/clock' else msg.header.stamp
            assert timestamp == stamp.sec * 10**9 + stamp.nanosec  # bag time is simulated time
            if conn.topic != '/clock':
                assert msg.header.frame_id == 'world'
            seen[conn.topic].append((timestamp, msg))
    for name, messages in seen.items():
        assert [ts for ts, _ in messages] == [k * 100_000 for k in range(2501)], name
    for k in (0, 1, 1234, 2500):
        q_ip, q_actual, f_m, f_npc, disc, beam, heel, toe, damping, ratio = rows[k]
        command = seen['/rths/ip/command'][k][1].pose
        assert (command.position.x, command.position.y, command.position.z) == (q_ip[0], q_ip[1], 0.0)
        assert (command.orientation.z, command.orientation.w) == (math.sin(q_ip[2] / 2), math.cos(q_ip[2] / 2))
        assert 2 * math.atan2(command.orientation.z, command.orientation.w) == through_pose_codec(q_ip)[2]
        actual = seen['/rths/ip/actual'][k][1].pose
        assert (actual.position.x, actual.position.y) == q_actual[:2]
        measured = seen['/rths/wrench/measured'][k][1].wrench
        assert (measured.force.x, measured.force.y, measured.torque.z) == f_m
        assert (measured.force.z, measured.torque.x, measured.torque.y) == (0.0, 0.0, 0.0)
        feedback = seen['/rths/wrench/feedback'][k][1].wrench
        assert (feedback.force.x, feedback.force.y, feedback.torque.z) == f_npc
        assert seen['/rths/num/state'][k][1].pose.position.y == disc[1]
        assert seen['/rths/exp/state'][k][1].pose.position.x == beam[0]
        assert seen['/rths/exp/contact/heel'][k][1].wrench.force.y == heel[1]
        assert seen['/rths/exp/contact/toe'][k][1].wrench.force.x == toe[0]
        assert seen['/rths/npc/damping'][k][1].wrench.torque.z == damping[2]
        vector = seen['/rths/npc/power_ratio'][k][1].vector
        assert (vector.x, vector.y, vector.z) == ratio


def test_mcap_reader_reads_the_bag(tmp_path):
    out = short_run(tmp_path, 'mcap')
    counts: dict[str, int] = {}
    with (out / 'bag' / 'bag.mcap').open('rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == 2501 * len(TOPICS)
        schemas = {s.name for s in summary.schemas.values()}
        assert schemas == {t.msgtype for t in TOPICS}
        for schema, channel, message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            assert channel.message_encoding == 'cdr' and schema.encoding == 'ros2msg'
            msg = TYPESTORE.deserialize_cdr(message.data, schema.name)
            if channel.topic == '/rths/ip/command':
                assert message.log_time == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    assert counts == dict.fromkeys(TOPIC_NAMES, 2501)


def test_study_bags_hold_every_sample_on_every_topic(study_dir):
    for name in STUDY:
        with Reader(study_dir / name / 'bag') as reader:
            assert {c.topic: c.msgcount for c in reader.connections} == dict.fromkeys(TOPIC_NAMES, 40001)
            assert reader.duration == 4 * 10**9 + 1  # rosbags counts the end inclusively


def chunk_compressions(mcap: Path) -> set[str]:
    with mcap.open('rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    return {chunk.compression for chunk in summary.chunk_indexes}


def test_chunk_compression_is_chosen_and_every_reader_reads_it(tmp_path):
    """`rths sim --compression`: each choice in the file, its messages the same for rosbags, mcap and the bench."""
    messages: dict[str, list[bytes]] = {}
    sizes: dict[str, int] = {}
    for compression in ('none', 'lz4', 'zstd', None):
        out = tmp_path / str(compression)
        args = ['sim', '-s', 'npc', '-o', str(out), '--set', 'run.t_stop=0.3']
        done = subprocess.run([sys.executable, '-m', 'rths_bringup', *args,
                               *(['--compression', compression] if compression else [])], cwd=ROOT,
                              capture_output=True, text=True, timeout=300, check=False)
        assert done.returncode == 0, done.stderr
        mcap = out / 'bag' / 'bag.mcap'
        expected = {'none': '', None: DEFAULT_COMPRESSION}.get(compression, compression)
        assert chunk_compressions(mcap) == {expected}
        with Reader(out / 'bag') as reader:
            by_rosbags = [bytes(raw) for _, _, raw in reader.messages()]
        with mcap.open('rb') as stream:
            by_mcap = [message.data for _, _, message in make_reader(stream).iter_messages()]
        raws, _, truncated = read_raw(out, [], None)
        assert truncated is None
        by_bench = sorted(bytes(r) for rs in raws.values() for r in rs)
        assert sorted(by_rosbags) == sorted(by_mcap) == by_bench and len(by_bench) == 3001 * len(TOPICS)
        messages[str(compression)] = by_rosbags
        sizes[str(compression)] = mcap.stat().st_size
    assert messages['none'] == messages['lz4'] == messages['zstd'] == messages['None']
    assert sizes['zstd'] < sizes['lz4'] < sizes['none']


def test_a_bag_s_message_doubles_are_the_codec_s_row_for_row_bit_for_bit():
    """`fields_of` by columns is `pose_to_fields` and `wrench_to_fields` of each row (signed zeros, big angles)."""
    rng = np.random.default_rng(5)
    rows = np.column_stack([rng.normal(0, 0.1, 5000), rng.normal(0, 0.1, 5000), rng.uniform(-40, 40, 5000)])
    rows[:3] = [[-0.0, 0.0, -0.0], [0.0, -0.0, 1e-300], [1e3, -1e3, -math.pi]]
    poses = np.array([pose_to_fields((float(r[0]), float(r[1]), float(r[2]))) for r in rows])
    assert np.array_equal(fields_of(POSE, rows).view(np.uint64), poses.view(np.uint64))
    for columns in (2, 3):
        planar = rows[:, :columns]
        wrenches = np.array([wrench_to_fields((float(r[0]), float(r[1]), float(r[2]) if columns == 3 else 0.0))
                             for r in planar])
        got = fields_of(WRENCH, planar)
        assert np.array_equal(got.view(np.uint64), wrenches.view(np.uint64)), columns
