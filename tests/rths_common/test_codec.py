"""Planar codecs (docs/MODEL.md §1) and the CDR bytes, against rclpy's and rosbags' serialisers."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped
from rclpy.serialization import serialize_message
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock

from rths_common import cdr, lockstep_wire
from rths_common.journal import RECORD, JournalWriter
from rths_common.planar import (
    pose_from_fields,
    pose_to_fields,
    through_pose_codec,
    wrench_from_fields,
    wrench_to_fields,
)
from rths_common.rates import BackwardDifference, wrap_angle
from rths_common.topics import CLOCK_TOPIC, CONTACT_HEEL, IP_COMMAND, NPC_RATIO, WRENCH_MEASURED

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def test_pose_codec_is_the_quaternion_about_z():
    fields = pose_to_fields((0.1, 0.2, math.pi / 8))
    assert fields == (0.1, 0.2, 0.0, 0.0, 0.0, math.sin(math.pi / 16), math.cos(math.pi / 16))
    assert pose_from_fields(fields) == pytest.approx((0.1, 0.2, math.pi / 8), abs=1e-16)
    assert through_pose_codec((0.1, 0.2, math.pi / 8)) == pose_from_fields(fields)
    rng = random.Random(1)
    for _ in range(1000):
        pose = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3))
        assert through_pose_codec(pose) == pose_from_fields(pose_to_fields(pose))  # bit for bit
        assert through_pose_codec(pose)[2] == pytest.approx(pose[2], abs=1e-15)


def test_wrench_codec_is_exact():
    assert wrench_to_fields((1.5, -2.5, 0.25)) == (1.5, -2.5, 0.0, 0.0, 0.0, 0.25)
    assert wrench_from_fields(wrench_to_fields((1.5, -2.5, 0.25))) == (1.5, -2.5, 0.25)


def test_backward_difference_and_wrapping():
    rate = BackwardDifference(0.5)
    assert rate((1.0, 2.0, 3.0)) == (0.0, 0.0, 0.0)
    assert rate((2.0, 1.0, 3.5)) == (2.0, -2.0, 1.0)
    assert wrap_angle(0.25) == 0.25 and wrap_angle(2 * math.pi + 0.25) == pytest.approx(0.25)


def same_but_padding(ours: bytes, theirs: bytes, layout: cdr.StampedLayout) -> bool:
    """Equal bytes outside the alignment padding before the doubles (rclpy leaves it uninitialised), ours zero."""
    pad = slice(4 + 12 + len(layout.frame_id) + 1, layout.values_offset)
    return (len(ours) == len(theirs) and ours[:pad.start] == theirs[:pad.start]
            and ours[pad.stop:] == theirs[pad.stop:] and not any(ours[pad]))


def rclpy_pose(stamp_ns: int, frame_id: str, values: tuple[float, ...]) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    msg.header.frame_id = frame_id
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z, o.x, o.y, o.z, o.w = values
    return msg


@pytest.mark.parametrize('frame_id', ['world', 'w', 'rths/interface_point', 'abcdefg'])
def test_pose_bytes_equal_rclpy_and_rosbags(frame_id):
    layout = cdr.StampedLayout(frame_id, 7)
    values = (0.1, -0.2, 0.0, 0.0, 0.0, 0.38, 0.92)
    stamp = 3 * 10**9 + 123_400_000
    ours = layout.encode(stamp, values)
    assert same_but_padding(ours, bytes(serialize_message(rclpy_pose(stamp, frame_id, values))), layout)
    msg = TYPESTORE.deserialize_cdr(ours, 'geometry_msgs/msg/PoseStamped')
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (3, 123_400_000, frame_id)
    assert TYPESTORE.serialize_cdr(msg, 'geometry_msgs/msg/PoseStamped') == ours
    assert cdr.decode_stamped(ours, 7) == (stamp, frame_id, values)
    many = layout.encode_many(np.array([stamp, stamp + 1]), np.array([values, values]))
    assert many == ours + layout.encode(stamp + 1, values)


def test_wrench_vector_and_clock_bytes_equal_rclpy():
    wrench = WrenchStamped()
    wrench.header.stamp = Time(sec=1, nanosec=5)
    wrench.header.frame_id = 'world'
    wrench.wrench.force.x, wrench.wrench.force.y, wrench.wrench.torque.z = 1.0, 2.0, 3.0
    layout = cdr.StampedLayout('world', 6)
    assert same_but_padding(layout.encode(10**9 + 5, (1.0, 2.0, 0.0, 0.0, 0.0, 3.0)),
                            bytes(serialize_message(wrench)), layout)
    vector = Vector3Stamped()
    vector.header.frame_id = 'world'
    vector.vector.x, vector.vector.z = 0.5, 0.25
    layout = cdr.StampedLayout('world', 3)
    assert same_but_padding(layout.encode(0, (0.5, 0.0, 0.25)), bytes(serialize_message(vector)), layout)
    clock = Clock()
    clock.clock = Time(sec=4, nanosec=0)
    assert cdr.encode_clock(4 * 10**9) == bytes(serialize_message(clock))
    assert cdr.encode_clocks(np.array([4 * 10**9])) == cdr.encode_clock(4 * 10**9)
    assert cdr.stamp_of(cdr.encode_clock(4 * 10**9 + 7)) == 4 * 10**9 + 7


def test_decoding_big_endian_and_other_frames():
    msg = TYPESTORE.deserialize_cdr(cdr.StampedLayout('world', 6).encode(5, (1, 2, 3, 4, 5, 6)),
                                    'geometry_msgs/msg/WrenchStamped')
    msg.header.frame_id = 'base_link'
    big = TYPESTORE.serialize_cdr(msg, 'geometry_msgs/msg/WrenchStamped', little_endian=False)
    assert cdr.decode_stamped(big, 6) == (5, 'base_link', (1, 2, 3, 4, 5, 6))
    stamps, values = cdr.decode_many([big, big], 6)
    assert stamps.tolist() == [5, 5] and values.tolist() == [[1, 2, 3, 4, 5, 6]] * 2
    with pytest.raises(cdr.CdrError, match='too short'):
        cdr.decode_stamped(b'\x00\x01\x00\x00', 6)
    with pytest.raises(cdr.CdrError, match='encapsulation'):
        cdr.decode_stamped(b'\x00\x07\x00\x00' + bytes(80), 6)


def test_a_node_input_reader_decodes_every_layout_like_decode_stamped():
    """The precompiled fast path after the first message must never change what is decoded."""
    reader = cdr.StampedReader(7)
    world = cdr.StampedLayout('world', 7)
    values = (0.1, -0.2, 0.0, 0.0, 0.0, math.sin(0.2), math.cos(0.2))
    for k in range(3):  # the first builds the fast path, the others use it
        assert reader.decode(world.encode(k * 100_000 + 3 * 10**9, values)) == (k * 100_000 + 3 * 10**9, values)
    other = cdr.StampedLayout('earth', 7).encode(7, values)  # same size, other frame_id
    assert len(other) == world.size
    assert reader.decode(other) == (7, values)
    longer = cdr.StampedLayout('rths/interface_point', 7).encode(8, values)
    assert reader.decode(longer) == (8, values)
    msg = TYPESTORE.deserialize_cdr(world.encode(9, values), 'geometry_msgs/msg/PoseStamped')
    big = TYPESTORE.serialize_cdr(msg, 'geometry_msgs/msg/PoseStamped', little_endian=False)
    assert reader.decode(big) == (9, values)
    assert cdr.stamp_of(big) == 9
    with pytest.raises(cdr.CdrError, match='encapsulation'):
        reader.decode(b'\x00\x07\x00\x00' + bytes(world.size - 4))
    assert reader.decode(world.encode(10, values)) == (10, values)  # and back on the fast path


@pytest.mark.parametrize('frame_id', ['world', 'w', 'a_longer_frame'])
def test_a_node_output_encoder_and_its_journal_record_are_encode_and_add_bytes(frame_id, tmp_path):
    """The loop's bound encoders (`rths_common.lockstep_wire`) give exactly encode's and JournalWriter.add's bytes."""
    rng = random.Random(7)
    topics = (IP_COMMAND, WRENCH_MEASURED, CONTACT_HEEL, NPC_RATIO, CLOCK_TOPIC)
    with JournalWriter(tmp_path / 'a.journal', [t.name for t in topics]) as journal:
        for index, topic in enumerate(topics):
            encode = lockstep_wire.encoder(topic, frame_id)
            record = lockstep_wire.record_encoder(topic, frame_id, index)
            n = {IP_COMMAND: 3, WRENCH_MEASURED: 3, CONTACT_HEEL: 2, NPC_RATIO: 3, CLOCK_TOPIC: 0}[topic]
            for j in (0, 1, 9_999, 10_000, 123_456_789, 2**40 + 3):
                stamp = j * 100_000
                value = tuple(rng.uniform(-1e3, 1e3) for _ in range(n))
                if topic is CLOCK_TOPIC:
                    expected = cdr.encode_clock(stamp)
                else:
                    layout = cdr.StampedLayout(frame_id, cdr.DOUBLES[topic.msgtype])
                    fields = lockstep_wire.fields_of(topic)
                    expected = layout.encode(stamp, value if fields is None else fields(value))
                assert encode(stamp, value) == expected
                packed = record(stamp, value)
                assert packed == RECORD.pack(index, stamp, len(expected)) + expected
                before = len(journal._parts)
                journal.add(topic.name, stamp, expected)
                assert journal._parts[before] == packed  # add's record, byte for byte
