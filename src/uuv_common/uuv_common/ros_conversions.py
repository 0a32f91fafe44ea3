"""Message <-> array conversion for the section-4 topics, in one place.

The nodes publish pre-serialized CDR bytes and subscribe with ``raw=True``: rclpy's own message
(de)serialization costs about 100 us per Odometry (design section 6), while packing the handful of
float64 fields with :mod:`struct` costs a few microseconds and is exact (IEEE doubles cross the wire
unchanged). The encoder writes the plain little-endian CDR (XCDR1) that rmw_fastrtps writes, with our
fixed frame ids; the decoder reads any writer's plain CDR (either byte order, any frame ids), so a pose
from another source is read correctly. Both are checked against rclpy's serializer in the tests.

Content of each topic (design section 4; ``eta = [x, y, z, theta, psi]``, ``nu = [u, v, w, q, r]``):

* ``/clock`` (rosgraph_msgs/Clock): the step's sim time.
* ``/uuv/measured_pose`` (PoseWithCovarianceStamped): eta, attitude as the ZYX quaternion of (0, theta, psi).
* ``/uuv/ground_truth``, ``/uuv/estimate`` (Odometry): eta and nu (twist in the body frame, p = 0).
* ``/uuv/reference`` (Odometry): p_R, (theta_R, psi_R), u_R in twist.linear.x, q_R, r_R in twist.angular.y/z.
* ``/uuv/observer/injection`` (WrenchStamped): f_u, f_v, f_w as force, f_q, f_r as torque.y/z.
* ``/uuv/wrench`` (WrenchStamped): tau1 as force.x, tau5, tau6 as torque.y/z.

Beside the loop, ``/uuv/status`` (std_msgs/String, reliable, transient local) carries each node's run
events as one JSON object (see :mod:`uuv_common.lockstep`): not a loop topic, not in the bag.

Stamps are integer nanoseconds here and everywhere at the boundaries. This is the only module that
imports rclpy message types.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from uuv_common.errors import UUVError
from uuv_common.frames import BODY_FRAME, WORLD_FRAME, euler_from_quaternion, quaternion_from_euler

__all__ = [
    "CLOCK",
    "ESTIMATE",
    "GROUND_TRUTH",
    "INJECTION",
    "LOOP_TOPICS",
    "MEASURED_POSE",
    "REFERENCE",
    "STATUS",
    "STATUS_TYPE",
    "TOPIC_TYPES",
    "WRENCH",
    "MessageError",
    "Odom",
    "Wrench",
    "decode_clock",
    "decode_odometry",
    "decode_pose",
    "decode_wrench",
    "encode_clock",
    "encode_odometry",
    "encode_pose",
    "encode_wrench",
    "from_stamp",
    "loop_qos",
    "message_class",
    "stamp_ns",
    "status_qos",
    "to_stamp",
]

Array = NDArray[np.float64]
#: Anything indexable by 0..n-1 that yields floats: a numpy vector or a list.
Vec = NDArray[np.float64] | Sequence[float]

CLOCK: Final = "/clock"
MEASURED_POSE: Final = "/uuv/measured_pose"
GROUND_TRUTH: Final = "/uuv/ground_truth"
REFERENCE: Final = "/uuv/reference"
ESTIMATE: Final = "/uuv/estimate"
INJECTION: Final = "/uuv/observer/injection"
WRENCH: Final = "/uuv/wrench"
STATUS: Final = "/uuv/status"
STATUS_TYPE: Final = "std_msgs/msg/String"

#: The topics of design section 4 and their types, in the lockstep order of a step.
TOPIC_TYPES: Final[dict[str, str]] = {
    CLOCK: "rosgraph_msgs/msg/Clock",
    MEASURED_POSE: "geometry_msgs/msg/PoseWithCovarianceStamped",
    GROUND_TRUTH: "nav_msgs/msg/Odometry",
    REFERENCE: "nav_msgs/msg/Odometry",
    ESTIMATE: "nav_msgs/msg/Odometry",
    INJECTION: "geometry_msgs/msg/WrenchStamped",
    WRENCH: "geometry_msgs/msg/WrenchStamped",
}
LOOP_TOPICS: Final[tuple[str, ...]] = tuple(TOPIC_TYPES)

_NS: Final = 1_000_000_000


class MessageError(UUVError):
    """Bytes on a topic could not be decoded as the expected message."""


def message_class(msgtype: str) -> Any:
    """The rclpy message class of ``pkg/msg/Name`` (imported on first use)."""
    pkg, _, name = msgtype.split("/")
    module = __import__(f"{pkg}.msg", fromlist=[name])
    return getattr(module, name)


def loop_qos() -> Any:
    """QoS of every loop topic: reliable, volatile, KEEP_ALL.

    KEEP_ALL on both ends means a slow reader (the recorder) is never overwritten: when its history fills
    up, the writer waits for it (flow control) instead of dropping the oldest samples, which KEEP_LAST
    would do on the reader side as soon as ``depth`` messages are queued. In lockstep every loop reader
    holds at most a step or two, so the history never grows for them.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
    )


def status_qos() -> Any:
    """QoS of /uuv/status: reliable, transient local (a late subscriber still gets the run's end), last 50."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


# ---------------------------------------------------------------------------------------------------------
# stamps


def to_stamp(t_ns: int) -> tuple[int, int]:
    """(sec, nanosec) of a non-negative integer time in nanoseconds."""
    if t_ns < 0:
        raise ValueError(f"stamp {t_ns} ns: sim time is never negative")
    return t_ns // _NS, t_ns % _NS


def from_stamp(sec: int, nanosec: int) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time (sec, nanosec)."""
    return int(sec) * _NS + int(nanosec)


# ---------------------------------------------------------------------------------------------------------
# CDR encoding (plain CDR, little endian; alignment is relative to the byte after the 4-byte encapsulation)

_ENCAP_LE: Final = b"\x00\x01\x00\x00"
_STAMP_LE: Final = struct.Struct("<iI")


def _cdr_string(s: str, offset: int) -> tuple[bytes, int]:
    """A CDR string at body offset ``offset`` (aligned to 4 first): its bytes and the offset after it."""
    pad = -offset % 4
    enc = s.encode() + b"\x00"
    return b"\x00" * pad + struct.pack("<I", len(enc)) + enc, offset + pad + 4 + len(enc)


def _middle(frame_id: str, child_frame_id: str | None) -> bytes:
    """The bytes between the stamp and the first float64 (frame ids and padding) for fixed frame ids."""
    out, off = _cdr_string(frame_id, 8)
    if child_frame_id is not None:
        child, off = _cdr_string(child_frame_id, off)
        out += child
    return out + b"\x00" * (-off % 8)


_ZERO36: Final = (0.0,) * 36
_POSE_MIDDLE: Final = _middle(WORLD_FRAME, None)
_ODOM_MIDDLE: Final = _middle(WORLD_FRAME, BODY_FRAME)
_WRENCH_MIDDLE: Final = _middle(BODY_FRAME, None)
_POSE_BODY: Final = struct.Struct("<43d")  # pose (7) + covariance (36)
_ODOM_BODY: Final = struct.Struct("<85d")  # pose (7) + covariance (36) + twist (6) + covariance (36)
_WRENCH_BODY: Final = struct.Struct("<6d")


def encode_clock(t_ns: int) -> bytes:
    """rosgraph_msgs/Clock at ``t_ns``."""
    return _ENCAP_LE + _STAMP_LE.pack(*to_stamp(t_ns))


def encode_pose(t_ns: int, eta: Vec) -> bytes:
    """geometry_msgs/PoseWithCovarianceStamped of the pose ``eta`` (covariance zero) in ``world_ned``."""
    q = quaternion_from_euler(float(eta[3]), float(eta[4]))
    return b"".join(
        (_ENCAP_LE, _STAMP_LE.pack(*to_stamp(t_ns)), _POSE_MIDDLE,
         _POSE_BODY.pack(float(eta[0]), float(eta[1]), float(eta[2]), *q, *_ZERO36))
    )


def encode_odometry(t_ns: int, eta: Vec, linear: Vec, angular: Vec) -> bytes:
    """nav_msgs/Odometry: pose ``eta`` in ``world_ned``, twist (linear, angular) in ``base_link_frd``."""
    q = quaternion_from_euler(float(eta[3]), float(eta[4]))
    return b"".join(
        (_ENCAP_LE, _STAMP_LE.pack(*to_stamp(t_ns)), _ODOM_MIDDLE,
         _ODOM_BODY.pack(float(eta[0]), float(eta[1]), float(eta[2]), *q, *_ZERO36,
                         float(linear[0]), float(linear[1]), float(linear[2]),
                         float(angular[0]), float(angular[1]), float(angular[2]), *_ZERO36))
    )


def encode_wrench(t_ns: int, force: Vec, torque: Vec) -> bytes:
    """geometry_msgs/WrenchStamped in ``base_link_frd``."""
    return b"".join(
        (_ENCAP_LE, _STAMP_LE.pack(*to_stamp(t_ns)), _WRENCH_MIDDLE,
         _WRENCH_BODY.pack(float(force[0]), float(force[1]), float(force[2]),
                           float(torque[0]), float(torque[1]), float(torque[2])))
    )


# ---------------------------------------------------------------------------------------------------------
# CDR decoding (any plain-CDR writer)


@dataclass(frozen=True)
class Odom:
    """A decoded Odometry: stamp, frames, pose as eta (5) and body twist (linear 3, angular 3)."""

    t_ns: int
    frame_id: str
    child_frame_id: str
    eta: Array
    linear: Array
    angular: Array

    @property
    def nu(self) -> Array:
        """[u, v, w, q, r] (roll rate p dropped: 5-DOF model)."""
        return np.array([self.linear[0], self.linear[1], self.linear[2], self.angular[1], self.angular[2]])


@dataclass(frozen=True)
class Wrench:
    t_ns: int
    frame_id: str
    force: Array
    torque: Array


class _Reader:
    """Sequential reader of a plain-CDR buffer (XCDR1, either byte order)."""

    __slots__ = ("buf", "end", "off")

    def __init__(self, buf: bytes | memoryview, what: str) -> None:
        if len(buf) < 12:
            raise MessageError(f"{what}: {len(buf)} bytes is too short for a CDR message")
        kind = bytes(buf[:2])
        if kind == b"\x00\x01":
            self.end = "<"
        elif kind == b"\x00\x00":
            self.end = ">"
        else:
            raise MessageError(f"{what}: CDR encapsulation {kind.hex()} is not plain CDR (0000 or 0001)")
        self.buf = buf
        self.off = 4

    def _align(self, n: int) -> None:
        self.off += -(self.off - 4) % n

    def stamp(self) -> int:
        sec, nsec = struct.unpack_from(self.end + "iI", self.buf, self.off)
        self.off += 8
        return from_stamp(sec, nsec)

    def string(self) -> str:
        self._align(4)
        (n,) = struct.unpack_from(self.end + "I", self.buf, self.off)
        self.off += 4
        raw = bytes(self.buf[self.off : self.off + n])
        self.off += n
        return raw[:-1].decode() if raw.endswith(b"\x00") else raw.decode()

    def doubles(self, n: int) -> tuple[float, ...]:
        self._align(8)
        out = struct.unpack_from(f"{self.end}{n}d", self.buf, self.off)
        self.off += 8 * n
        return out


def stamp_ns(raw: bytes | memoryview) -> int:
    """The stamp of any of the section-4 messages (header.stamp or the Clock value) without decoding the rest."""
    end = "<" if raw[1:2] == b"\x01" else ">"
    sec, nsec = struct.unpack_from(end + "iI", raw, 4)
    return from_stamp(sec, nsec)


def _pose_eta(p: tuple[float, ...]) -> Array:
    theta, psi = euler_from_quaternion(p[3], p[4], p[5], p[6])
    return np.array([p[0], p[1], p[2], theta, psi])


def decode_clock(raw: bytes | memoryview) -> int:
    return _Reader(raw, "rosgraph_msgs/Clock").stamp()


def decode_pose(raw: bytes | memoryview) -> tuple[int, str, Array]:
    """(t_ns, frame_id, eta) of a PoseWithCovarianceStamped; the attitude's roll is discarded."""
    r = _Reader(raw, "geometry_msgs/PoseWithCovarianceStamped")
    try:
        t_ns, frame = r.stamp(), r.string()
        return t_ns, frame, _pose_eta(r.doubles(7))
    except (struct.error, UnicodeDecodeError) as err:
        raise MessageError(f"geometry_msgs/PoseWithCovarianceStamped: malformed CDR: {err}") from err


def decode_odometry(raw: bytes | memoryview) -> Odom:
    r = _Reader(raw, "nav_msgs/Odometry")
    try:
        t_ns, frame, child = r.stamp(), r.string(), r.string()
        pose = r.doubles(43)
        twist = r.doubles(6)
    except (struct.error, UnicodeDecodeError) as err:
        raise MessageError(f"nav_msgs/Odometry: malformed CDR: {err}") from err
    return Odom(t_ns, frame, child, _pose_eta(pose), np.array(twist[:3]), np.array(twist[3:]))


def decode_wrench(raw: bytes | memoryview) -> Wrench:
    r = _Reader(raw, "geometry_msgs/WrenchStamped")
    try:
        t_ns, frame = r.stamp(), r.string()
        w = r.doubles(6)
    except (struct.error, UnicodeDecodeError) as err:
        raise MessageError(f"geometry_msgs/WrenchStamped: malformed CDR: {err}") from err
    return Wrench(t_ns, frame, np.array(w[:3]), np.array(w[3:]))
