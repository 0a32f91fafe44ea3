"""The CDR codec of uuv_common.ros_conversions against rclpy's own serializer, field by field."""

from __future__ import annotations

import numpy as np
import pytest
import ros_helpers  # noqa: F401
from geometry_msgs.msg import PoseWithCovarianceStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock

from uuv_common import ros_conversions as rc
from uuv_common.frames import BODY_FRAME, WORLD_FRAME, quaternion_from_euler, through_quaternion

pytestmark = pytest.mark.ros

STAMPS = [0, 10_000_000, 1_234_567_890_123, 999_999_999]


def _odom(t_ns: int, eta: np.ndarray, lin: np.ndarray, ang: np.ndarray, frame: str, child: str) -> Odometry:
    m = Odometry()
    m.header.stamp.sec, m.header.stamp.nanosec = rc.to_stamp(t_ns)
    m.header.frame_id, m.child_frame_id = frame, child
    p, o = m.pose.pose.position, m.pose.pose.orientation
    p.x, p.y, p.z = (float(v) for v in eta[:3])
    o.x, o.y, o.z, o.w = quaternion_from_euler(float(eta[3]), float(eta[4]))
    tl, ta = m.twist.twist.linear, m.twist.twist.angular
    tl.x, tl.y, tl.z = (float(v) for v in lin)
    ta.x, ta.y, ta.z = (float(v) for v in ang)
    return m


@pytest.mark.parametrize("t_ns", STAMPS)
def test_odometry_encodes_what_rclpy_reads(t_ns: int, rng: np.random.Generator) -> None:
    eta = np.concatenate([rng.normal(0, 100, 3), rng.uniform(-1.5, 1.5, 1), rng.uniform(-np.pi, np.pi, 1)])
    lin, ang = rng.normal(size=3), rng.normal(size=3)
    raw = rc.encode_odometry(t_ns, eta, lin, ang)
    assert deserialize_message(raw, Odometry) == _odom(t_ns, eta, lin, ang, WORLD_FRAME, BODY_FRAME)
    assert len(raw) == len(serialize_message(_odom(t_ns, eta, lin, ang, WORLD_FRAME, BODY_FRAME)))


FRAMES = [(WORLD_FRAME, BODY_FRAME), ("", ""), ("map", "a"), ("odom_ned_x", "b" * 7)]


@pytest.mark.parametrize(("frame", "child"), FRAMES)
def test_odometry_decodes_rclpy_bytes_with_any_frame_ids(frame: str, child: str, rng: np.random.Generator) -> None:
    eta = np.array([1.5, -2.0, 30.25, 0.3, -2.5])
    lin, ang = rng.normal(size=3), rng.normal(size=3)
    o = rc.decode_odometry(serialize_message(_odom(42_000_000_007, eta, lin, ang, frame, child)))
    assert (o.t_ns, o.frame_id, o.child_frame_id) == (42_000_000_007, frame, child)
    np.testing.assert_array_equal(o.eta[:3], eta[:3])
    assert tuple(o.eta[3:]) == through_quaternion(0.3, -2.5)
    np.testing.assert_array_equal(o.linear, lin)
    np.testing.assert_array_equal(o.angular, ang)
    np.testing.assert_array_equal(o.nu, [*lin, ang[1], ang[2]])


def test_pose_round_trip_and_rclpy_agreement() -> None:
    eta = np.array([-10.0, 100.0, 11.6, 0.1, 3.0])
    raw = rc.encode_pose(7_000_000, eta)
    m = deserialize_message(raw, PoseWithCovarianceStamped)
    assert m.header.frame_id == WORLD_FRAME and m.header.stamp.nanosec == 7_000_000
    assert list(m.pose.covariance) == [0.0] * 36
    t_ns, frame, got = rc.decode_pose(serialize_message(m))
    assert (t_ns, frame) == (7_000_000, WORLD_FRAME)
    np.testing.assert_array_equal(got, [*eta[:3], *through_quaternion(0.1, 3.0)])


def test_wrench_and_clock() -> None:
    raw = rc.encode_wrench(3_000_000_000, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0])
    m = deserialize_message(raw, WrenchStamped)
    assert m.header.frame_id == BODY_FRAME and m.header.stamp.sec == 3
    assert (m.wrench.force.x, m.wrench.torque.z) == (1.0, 6.0)
    w = rc.decode_wrench(serialize_message(m))
    np.testing.assert_array_equal(np.concatenate([w.force, w.torque]), [1, 2, 3, 4, 5, 6])
    c = Clock()
    c.clock.sec, c.clock.nanosec = 12, 345
    assert rc.encode_clock(12_000_000_345) == serialize_message(c)
    assert rc.decode_clock(serialize_message(c)) == rc.stamp_ns(serialize_message(c)) == 12_000_000_345


def test_big_endian_cdr_is_read() -> None:
    import struct

    body = struct.pack(">iI", 5, 6) + struct.pack(">I", 4) + b"abc\x00" + struct.pack(">6d", 1, 2, 3, 4, 5, 6)
    w = rc.decode_wrench(b"\x00\x00\x00\x00" + body)
    assert (w.t_ns, w.frame_id) == (5_000_000_006, "abc")
    np.testing.assert_array_equal(np.concatenate([w.force, w.torque]), [1, 2, 3, 4, 5, 6])


def test_bad_bytes_raise_message_error() -> None:
    with pytest.raises(rc.MessageError, match="too short"):
        rc.decode_odometry(b"\x00\x01\x00\x00")
    with pytest.raises(rc.MessageError, match="not plain CDR"):
        rc.decode_wrench(b"\x00\x07\x00\x00" + bytes(80))
    with pytest.raises(rc.MessageError, match="malformed"):
        rc.decode_odometry(rc.encode_odometry(0, np.zeros(5), np.zeros(3), np.zeros(3))[:100])
    with pytest.raises(ValueError, match="never negative"):
        rc.to_stamp(-1)


def test_topic_table_is_the_bag_modules() -> None:
    from uuv_sim.bag import TOPICS

    assert dict(TOPICS) == rc.TOPIC_TYPES
