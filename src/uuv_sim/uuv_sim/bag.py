"""The run's rosbag2 (MCAP) bag: the section-4 topics written from, and read back into, a :class:`RunRecord`.

Writing: every message of a topic has the same CDR layout (fixed frame ids, fixed-size fields), so each
topic is serialized once by the rosbags typestore as a template, the byte offset of every number in it is
found by serializing sentinel values, and a block of steps is then packed with numpy into those offsets.
That makes serialization vectorized; only ``Writer.write`` stays per message. The template bytes are
exactly ``Typestore.serialize_cdr``'s (a test checks it), so the bag is what rosbags itself would write.

Reading: :func:`load_bag` reads any rosbag2 directory with rosbags' :class:`AnyReader` (offline runs and
bags recorded from the ROS graph alike), using the bag's own embedded message definitions. A message whose
bytes have our layout is decoded through the offsets; any other is deserialized by rosbags. Topics are
aligned by their stamp (``header.stamp``, or the ``/clock`` value): a step where a topic is missing is a
NaN row, and the counts of messages, missing steps and duplicate stamps are reported.
"""

from __future__ import annotations

import signal
import struct
import threading
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cache
from operator import attrgetter
from pathlib import Path
from types import TracebackType
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from uuv_common.errors import UUVError
from uuv_common.frames import BODY_FRAME, WORLD_FRAME, euler_from_quaternion, quaternion_from_euler
from uuv_common.ros_conversions import TOPIC_TYPES
from uuv_sim.record import RunRecord

__all__ = [
    "BAG_VERSION",
    "RELIABLE_QOS",
    "TOPICS",
    "BagContents",
    "BagError",
    "BagWriter",
    "bag_dir",
    "euler_from_quaternions",
    "load_bag",
    "quaternions_from_euler",
    "read_record",
    "write_bag",
]

Array = NDArray[np.float64]

#: The topics of design section 4, in the lockstep order they are written at every step (one table for the
#: nodes, the recorder and the bag tools; it lives beside the message codec).
TOPICS: Final[dict[str, str]] = TOPIC_TYPES

#: rosbag2 metadata version written by ROS 2 Jazzy.
BAG_VERSION: Final = 9

#: The offered QoS recorded for every topic: reliable (the loop topics' QoS), volatile, keep last 10.
RELIABLE_QOS: Final = Qos(
    history=QosHistory.KEEP_LAST,
    depth=10,
    reliability=QosReliability.RELIABLE,
    durability=QosDurability.VOLATILE,
    deadline=QosTime(0, 0),
    lifespan=QosTime(0, 0),
    liveliness=QosLiveliness.AUTOMATIC,
    liveliness_lease_duration=QosTime(0, 0),
    avoid_ros_namespace_conventions=False,
)

_POSE = [f"pose.pose.position.{a}" for a in "xyz"] + [f"pose.pose.orientation.{a}" for a in "xyzw"]
_TWIST = [f"twist.twist.linear.{a}" for a in "xyz"] + [f"twist.twist.angular.{a}" for a in "xyz"]
_WRENCH = [f"wrench.force.{a}" for a in "xyz"] + [f"wrench.torque.{a}" for a in "xyz"]

#: The float fields each message type carries, in payload-column order.
_FIELDS: Final[dict[str, list[str]]] = {
    "rosgraph_msgs/msg/Clock": [],
    "geometry_msgs/msg/PoseWithCovarianceStamped": _POSE,
    "nav_msgs/msg/Odometry": _POSE + _TWIST,
    "geometry_msgs/msg/WrenchStamped": _WRENCH,
}

_STEP_BLOCK = 5000  # steps packed at once (about 25 MB of messages)


class BagError(UUVError):
    """A bag could not be written or read; the message names the path and the cause."""


# --------------------------------------------------------------------------------------------------------
# quaternions: uuv_common.frames' mapping, shaped as (N, 4) columns for whole records


def quaternions_from_euler(theta: Array, psi: Array) -> Array:
    """(N, 4) quaternions (x, y, z, w) of roll = 0, pitch theta, yaw psi: ``frames.quaternion_from_euler``."""
    return np.stack(quaternion_from_euler(theta, psi), axis=-1)


def euler_from_quaternions(q: Array) -> tuple[Array, Array]:
    """(theta, psi) of (N, 4) quaternions (x, y, z, w): ``frames.euler_from_quaternion``, roll discarded."""
    return euler_from_quaternion(q[..., 0], q[..., 1], q[..., 2], q[..., 3])


# --------------------------------------------------------------------------------------------------------
# record <-> per-topic payload columns


def _payloads(rec: RunRecord) -> dict[str, Array]:
    """The float payload of every topic's message at every step, columns in ``_FIELDS`` order.

    The attitudes go out as the record's quaternion columns where it has them (``q_eta``, ``q_true``,
    ``q_ref``: the offline runner's are the very quaternions the nodes publish) where they still carry the
    row's angles, else (None, a row left NaN as in a record filled by hand, or angles edited since) encoded
    from its angles."""
    n = len(rec)
    zero = np.zeros((n, 1))

    def quat(q: Array | None, eta: Array) -> Array:
        encoded = quaternions_from_euler(eta[:, 3], eta[:, 4])
        if q is None:
            return encoded
        # a row's quaternion is used only if it still carries the row's angles (a NaN row was not recorded;
        # angles edited after the record was made no longer match): else the angles are encoded
        theta, psi = euler_from_quaternions(q)
        d_psi = np.abs(np.angle(np.exp(1j * (psi - eta[:, 4]))))
        same = np.isfinite(theta) & (np.abs(theta - eta[:, 3]) <= 1e-12) & (d_psi <= 1e-12)
        return np.where(same[:, None], q, encoded)

    def odom(eta: Array, q: Array, lin: Array, ang: Array) -> Array:
        return np.hstack([eta[:, :3], q, lin, ang])

    nu, nh = rec.nu_true, rec.nu_hat
    return {
        "/clock": np.zeros((n, 0)),
        "/uuv/measured_pose": np.hstack([rec.eta[:, :3], quat(rec.q_eta, rec.eta)]),
        "/uuv/ground_truth": odom(rec.eta_true, quat(rec.q_true, rec.eta_true), nu[:, 0:3],
                                  np.hstack([zero, nu[:, 3:5]])),
        "/uuv/reference": odom(rec.ref[:, :5], quat(rec.q_ref, rec.ref), np.hstack([rec.ref[:, 5:6], zero, zero]),
                               np.hstack([zero, rec.ref[:, 6:8]])),
        "/uuv/estimate": odom(rec.eta_hat, quat(None, rec.eta_hat), nh[:, 0:3], np.hstack([zero, nh[:, 3:5]])),
        "/uuv/observer/injection": np.hstack([rec.f[:, 0:3], zero, rec.f[:, 3:5]]),
        "/uuv/wrench": np.hstack([rec.tau[:, 0:1], zero, zero, zero, rec.tau[:, 1:3]]),
    }


def _present(rec: RunRecord) -> dict[str, NDArray[np.bool_]]:
    """Which steps carry each topic: a topic whose record values at a step are all NaN is not written.

    Except /clock and /uuv/measured_pose: the plant publishes both at every step, the pose as a NaN
    "no fix" when the measurement is missing (uuv_common.faults), so the bag has it as the graph's has."""

    def some(*arrays: Array) -> NDArray[np.bool_]:
        return np.any(~np.isnan(np.hstack(arrays)), axis=1)

    return {
        "/clock": np.ones(len(rec), dtype=bool),
        "/uuv/measured_pose": np.ones(len(rec), dtype=bool),
        "/uuv/ground_truth": some(rec.eta_true, rec.nu_true),
        "/uuv/reference": some(rec.ref),
        "/uuv/estimate": some(rec.eta_hat, rec.nu_hat),
        "/uuv/observer/injection": some(rec.f),
        "/uuv/wrench": some(rec.tau),
    }


def _fill(rec: RunRecord, topic: str, rows: NDArray[np.intp], p: Array) -> None:
    """Inverse of :func:`_payloads`: put one topic's payload rows ``p`` into ``rec`` at ``rows``."""
    if topic == "/clock":
        return
    if topic == "/uuv/observer/injection":
        rec.f[rows] = p[:, [0, 1, 2, 4, 5]]
        return
    if topic == "/uuv/wrench":
        rec.tau[rows] = p[:, [0, 4, 5]]
        return
    theta, psi = euler_from_quaternions(p[:, 3:7])
    eta = np.column_stack([p[:, 0:3], theta, psi])
    if topic == "/uuv/measured_pose":
        rec.eta[rows] = eta
        _set(rec.q_eta, rows, p[:, 3:7])
    elif topic == "/uuv/reference":
        rec.ref[rows] = np.column_stack([eta, p[:, 7], p[:, 11], p[:, 12]])
        _set(rec.q_ref, rows, p[:, 3:7])
    else:
        nu = p[:, [7, 8, 9, 11, 12]]
        if topic == "/uuv/ground_truth":
            rec.eta_true[rows], rec.nu_true[rows] = eta, nu
            _set(rec.q_true, rows, p[:, 3:7])
        else:
            rec.eta_hat[rows], rec.nu_hat[rows] = eta, nu


def _set(column: Array | None, rows: NDArray[np.intp], values: Array) -> None:
    if column is not None:
        column[rows] = values


# --------------------------------------------------------------------------------------------------------
# message layout: template bytes and the offsets of every number in them


@cache
def _typestore() -> Typestore:
    return get_typestore(Stores.ROS2_JAZZY)


def _build(msgtype: str, sec: int, nanosec: int, values: list[float]) -> Any:
    """A typestore message of ``msgtype`` with the given stamp and payload values (``_FIELDS`` order)."""
    t = _typestore().types
    time = t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
    if msgtype == "rosgraph_msgs/msg/Clock":
        return t[msgtype](clock=time)
    vec, point, quat = t["geometry_msgs/msg/Vector3"], t["geometry_msgs/msg/Point"], t["geometry_msgs/msg/Quaternion"]
    if msgtype == "geometry_msgs/msg/WrenchStamped":
        header = t["std_msgs/msg/Header"](stamp=time, frame_id=BODY_FRAME)
        wrench = t["geometry_msgs/msg/Wrench"](force=vec(*values[0:3]), torque=vec(*values[3:6]))
        return t[msgtype](header=header, wrench=wrench)
    header = t["std_msgs/msg/Header"](stamp=time, frame_id=WORLD_FRAME)
    pose = t["geometry_msgs/msg/PoseWithCovariance"](
        pose=t["geometry_msgs/msg/Pose"](position=point(*values[0:3]), orientation=quat(*values[3:7])),
        covariance=np.zeros(36),
    )
    if msgtype == "geometry_msgs/msg/PoseWithCovarianceStamped":
        return t[msgtype](header=header, pose=pose)
    twist = t["geometry_msgs/msg/TwistWithCovariance"](
        twist=t["geometry_msgs/msg/Twist"](linear=vec(*values[7:10]), angular=vec(*values[10:13])),
        covariance=np.zeros(36),
    )
    return t[msgtype](header=header, child_frame_id=BODY_FRAME, pose=pose, twist=twist)


def _stamp_of(msg: Any) -> tuple[int, int]:
    stamp = msg.clock if hasattr(msg, "clock") else msg.header.stamp
    return int(stamp.sec), int(stamp.nanosec)


@dataclass(frozen=True)
class _Layout:
    """CDR layout of one message type with our frame ids: template, number offsets, fixed string bytes."""

    msgtype: str
    template: NDArray[np.uint8]
    sec: int
    nanosec: int
    floats: tuple[int, ...]
    strings: tuple[tuple[int, int, bytes], ...]  # (start, stop, bytes) of each string (length, chars, NUL)

    @property
    def size(self) -> int:
        return int(self.template.shape[0])

    def matches(self, raw: bytes | memoryview) -> bool:
        """True if ``raw`` (any writer's CDR bytes) has exactly this layout, so the offsets apply."""
        if len(raw) != self.size or raw[:2] != b"\x00\x01":  # little-endian plain CDR
            return False
        return all(raw[a:b] == want for a, b, want in self.strings)

    def pack(self, t_ns: NDArray[np.int64], payload: Array) -> NDArray[np.uint8]:
        """(N, size) message bytes: the template with the stamps and the payload written in."""
        n = t_ns.shape[0]
        buf = np.tile(self.template, (n, 1))
        buf[:, self.sec : self.sec + 4] = (t_ns // 1_000_000_000).astype("<i4").view(np.uint8).reshape(n, 4)
        buf[:, self.nanosec : self.nanosec + 4] = (t_ns % 1_000_000_000).astype("<u4").view(np.uint8).reshape(n, 4)
        for j, off in enumerate(self.floats):
            buf[:, off : off + 8] = np.ascontiguousarray(payload[:, j], dtype="<f8").view(np.uint8).reshape(n, 8)
        return buf

    def unpack(self, raw: NDArray[np.uint8]) -> tuple[NDArray[np.int64], Array]:
        """Inverse of :meth:`pack` on (N, size) bytes: stamps (ns) and payload columns."""
        n = raw.shape[0]
        sec = np.ascontiguousarray(raw[:, self.sec : self.sec + 4]).view("<i4").reshape(n).astype(np.int64)
        nsec = np.ascontiguousarray(raw[:, self.nanosec : self.nanosec + 4]).view("<u4").reshape(n).astype(np.int64)
        payload = np.empty((n, len(self.floats)))
        for j, off in enumerate(self.floats):
            payload[:, j] = np.ascontiguousarray(raw[:, off : off + 8]).view("<f8").reshape(n)
        return sec * 1_000_000_000 + nsec, payload


def _find_once(data: bytes, pattern: bytes, what: str) -> int:
    pos = data.find(pattern)
    if pos < 0 or data.find(pattern, pos + 1) >= 0:
        raise RuntimeError(f"cannot locate {what} uniquely in the serialized template")  # a programming error
    return pos


@cache
def _layout(msgtype: str) -> _Layout:
    ts = _typestore()
    names = _FIELDS[msgtype]
    template = bytes(ts.serialize_cdr(_build(msgtype, 0, 0, [0.0] * len(names)), msgtype))
    sentinels = [-(12345.678901 + 1.000123 * j) for j in range(len(names))]
    sec, nsec = 0x3A5B3C11, 0x1D2C3B4A
    probe = bytes(ts.serialize_cdr(_build(msgtype, sec, nsec, sentinels), msgtype))
    if len(probe) != len(template):
        raise RuntimeError(f"{msgtype}: CDR size depends on the values")
    floats = tuple(
        _find_once(probe, struct.pack("<d", v), f"{msgtype}.{n}") for v, n in zip(sentinels, names, strict=True)
    )
    strings = []
    for s in (WORLD_FRAME, BODY_FRAME):
        enc = s.encode() + b"\x00"
        pat = struct.pack("<I", len(enc)) + enc
        if pat in template:
            pos = _find_once(template, pat, f"{msgtype} string {s!r}")
            strings.append((pos, pos + len(pat), pat))
    return _Layout(
        msgtype=msgtype,
        template=np.frombuffer(template, dtype=np.uint8).copy(),
        sec=_find_once(probe, struct.pack("<i", sec), f"{msgtype} stamp.sec"),
        nanosec=_find_once(probe, struct.pack("<I", nsec), f"{msgtype} stamp.nanosec"),
        floats=floats,
        strings=tuple(sorted(strings)),
    )


# --------------------------------------------------------------------------------------------------------
# writing


@contextmanager
def _sigint_deferred() -> Iterator[None]:
    """Hold a Ctrl-C that arrives while the bag is being finalized, and raise it afterwards."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    try:
        previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    except ValueError:  # not the main interpreter
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt


class BagWriter:
    """Streaming writer of a run's bag: one step (or a whole record) at a time, lockstep topic order.

    Use as a context manager. Steps given with :meth:`write_step` are buffered and packed in blocks;
    :meth:`close` flushes them and finalizes the bag whatever happened before (an exception, Ctrl-C), so
    the directory always holds a readable bag of every step written so far.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        custom_data: Mapping[str, str] | None = None,
        compress: bool = True,
        qos: Qos = RELIABLE_QOS,
        buffer_steps: int = 1000,
    ) -> None:
        self.path = Path(path)
        self._custom = dict(custom_data or {})
        self._compress = compress
        self._qos = qos
        self._buffer_steps = max(1, int(buffer_steps))
        self._writer: Writer | None = None
        self._conns: dict[str, Any] = {}
        self._pending: list[tuple[int, tuple[Array, ...]]] = []
        self._last_ns: int | None = None
        self.counts: dict[str, int] = dict.fromkeys(TOPICS, 0)
        self.steps = 0

    # -- lifecycle
    def open(self) -> BagWriter:
        try:
            writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
            if self._compress:
                writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
            for key, value in self._custom.items():
                writer.set_custom_data(key, str(value))
            writer.open()
        except (WriterError, OSError) as err:
            raise BagError(f"{self.path}: cannot create bag: {err}") from err
        self._writer = writer
        try:
            ts = _typestore()
            self._conns = {
                topic: writer.add_connection(topic, msgtype, typestore=ts, offered_qos_profiles=[self._qos])
                for topic, msgtype in TOPICS.items()
            }
        except BaseException:
            self.close()
            raise
        return self

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return self._writer is None

    def close(self) -> None:
        """Flush buffered steps and finalize the bag (index, metadata.yaml). Safe to call twice."""
        if self._writer is None:
            return
        with _sigint_deferred():
            try:
                self.flush()
            finally:
                writer, self._writer = self._writer, None
                try:
                    writer.close()
                except (WriterError, OSError) as err:
                    raise BagError(f"{self.path}: cannot finalize bag: {err}") from err

    # -- writing
    def _check_open(self) -> Writer:
        if self._writer is None:
            raise BagError(f"{self.path}: bag is not open")
        return self._writer

    def _check_time(self, t_ns: int) -> None:
        if self._last_ns is not None and t_ns <= self._last_ns:
            raise BagError(f"{self.path}: step stamp {t_ns} ns is not after the previous one ({self._last_ns} ns)")
        self._last_ns = t_ns

    def write_step(
        self,
        t_ns: int,
        *,
        eta: Array,
        eta_true: Array,
        nu_true: Array,
        ref: Array,
        eta_hat: Array,
        nu_hat: Array,
        f: Array,
        tau: Array,
    ) -> None:
        """Add the seven messages of one step (time ``t_ns``); arrays as in :class:`RunRecord` rows."""
        self._check_open()
        t_ns = int(t_ns)
        self._check_time(t_ns)
        self._pending.append((t_ns, (eta, eta_true, nu_true, ref, eta_hat, nu_hat, f, tau)))
        if len(self._pending) >= self._buffer_steps:
            self.flush()

    def write_record(self, record: RunRecord) -> None:
        """Add every step of ``record`` (after any buffered steps)."""
        self._check_open()
        self.flush()
        n = len(record)
        if n == 0:
            return
        if np.any(np.diff(record.t_ns) <= 0):
            raise BagError(f"{self.path}: record stamps are not strictly increasing")
        self._check_time(int(record.t_ns[0]))
        self._last_ns = int(record.t_ns[-1])
        for a in range(0, n, _STEP_BLOCK):
            self._write_block(record.rows(a, min(n, a + _STEP_BLOCK)))

    def write_raw(self, topic: str, t_ns: int, data: bytes | memoryview) -> None:
        """Write one already-serialized CDR message (e.g. a recorder's received bytes) at log time ``t_ns``."""
        writer = self._check_open()
        if topic not in self._conns:
            raise BagError(f"{self.path}: {topic!r} is not a run topic; expected one of {list(TOPICS)}")
        self.flush()
        writer.write(self._conns[topic], int(t_ns), data)
        self.counts[topic] += 1

    def flush(self) -> None:
        """Pack and write the buffered steps."""
        if not self._pending:
            return
        pending, self._pending = self._pending, []
        rec = RunRecord(
            t_ns=np.array([t for t, _ in pending], dtype=np.int64),
            **{
                name: np.array([np.asarray(row[i], dtype=np.float64) for _, row in pending])
                for i, name in enumerate(("eta", "eta_true", "nu_true", "ref", "eta_hat", "nu_hat", "f", "tau"))
            },
        )
        self._write_block(rec)

    def _write_block(self, rec: RunRecord) -> None:
        writer = self._check_open()
        _check_shapes(rec, self.path)
        payloads, present = _payloads(rec), _present(rec)
        t_list = rec.t_ns.tolist()
        n = len(rec)
        streams = []
        for topic, msgtype in TOPICS.items():
            layout = _layout(msgtype)
            data = memoryview(layout.pack(rec.t_ns, payloads[topic]).tobytes())
            streams.append((self._conns[topic], layout.size, data, present[topic].tolist(), topic))
        write = writer.write
        for k in range(n):
            t = t_list[k]
            for conn, size, data, mask, _ in streams:
                if mask[k]:
                    write(conn, t, data[k * size : (k + 1) * size])
        for _, _, _, mask, topic in streams:
            self.counts[topic] += sum(mask)
        self.steps += n


_WIDTHS: Final = {"eta": 5, "eta_true": 5, "nu_true": 5, "ref": 8, "eta_hat": 5, "nu_hat": 5, "f": 5, "tau": 3}


def _check_shapes(rec: RunRecord, path: Path) -> None:
    n = len(rec)
    for name, width in _WIDTHS.items():
        shape = np.shape(getattr(rec, name))
        if shape != (n, width):
            raise BagError(f"{path}: record field {name!r} has shape {shape}, expected ({n}, {width})")
    for name in ("q_eta", "q_true", "q_ref"):
        q = getattr(rec, name)
        if q is not None and np.shape(q) != (n, 4):
            raise BagError(f"{path}: record field {name!r} has shape {np.shape(q)}, expected ({n}, 4) or None")
    if n and int(rec.t_ns.min()) < 0:
        raise BagError(f"{path}: negative stamp {int(rec.t_ns.min())} ns")


def write_bag(
    path: str | Path, record: RunRecord, *, custom_data: Mapping[str, str] | None = None, compress: bool = True
) -> dict[str, int]:
    """Write ``record`` as a rosbag2 MCAP directory at ``path`` (must not exist); return messages per topic."""
    with BagWriter(path, custom_data=custom_data, compress=compress) as writer:
        writer.write_record(record)
    return dict(writer.counts)


# --------------------------------------------------------------------------------------------------------
# reading


@dataclass
class BagContents:
    """What :func:`load_bag` found: the aligned record and, per topic, what was there and what was not."""

    path: Path
    record: RunRecord
    msgtypes: dict[str, str]  # topic -> type found in the bag (run topics only)
    counts: dict[str, int]  # messages read per run topic
    missing: dict[str, int]  # steps (union of all stamps) where the topic has no message
    duplicates: dict[str, int]  # messages dropped because an earlier one had the same stamp
    log_time_mismatches: dict[str, int]  # messages whose log time differs from their stamp
    other_topics: dict[str, str] = field(default_factory=dict)  # topics in the bag that are not run topics
    start_ns: int = 0
    end_ns: int = 0

    def report(self) -> str:
        """One line per topic: type, messages, missing steps (and duplicates / log-time mismatches)."""
        lines = []
        for topic in TOPICS:
            extra = []
            if self.duplicates.get(topic):
                extra.append(f"{self.duplicates[topic]} duplicate stamps")
            if self.log_time_mismatches.get(topic):
                extra.append(f"{self.log_time_mismatches[topic]} log time != stamp")
            lines.append(
                f"{topic:<26} {self.msgtypes.get(topic, '(absent)'):<45} {self.counts.get(topic, 0):>9} msgs"
                f" {self.missing.get(topic, 0):>7} missing" + (f" ({', '.join(extra)})" if extra else "")
            )
        return "\n".join(lines)


def bag_dir(path: str | Path) -> Path:
    """The bag directory of a run directory (``DIR/bag``), or ``path`` itself if it is a bag directory."""
    p = Path(path)
    if (p / "bag" / "metadata.yaml").exists() or ((p / "bag").is_dir() and not (p / "metadata.yaml").exists()):
        return p / "bag"
    return p


def _extract(msg: Any, msgtype: str) -> list[float]:
    return [float(attrgetter(name)(msg)) for name in _FIELDS[msgtype]]


def load_bag(path: str | Path) -> BagContents:
    """Read the run topics of any rosbag2 directory (or run directory) into an aligned :class:`RunRecord`."""
    bpath = bag_dir(path)
    if not bpath.exists():
        raise BagError(f"{bpath}: no such bag directory")
    if not (bpath / "metadata.yaml").exists():
        hint = (" (a bag whose writer died before finalizing it: recover it with `uuv-bag recover RUN_DIR`)"
                if list(bpath.glob("*.mcap")) else "")
        raise BagError(f"{bpath}: not a finalized rosbag2 directory: no metadata.yaml{hint}")
    raws: dict[str, list[bytes]] = {t: [] for t in TOPICS}
    mismatched = dict.fromkeys(TOPICS, 0)
    try:
        with AnyReader([bpath]) as reader:
            msgtypes: dict[str, str] = {}
            other: dict[str, str] = {}
            wanted = []
            for conn in reader.connections:
                if conn.topic not in TOPICS:
                    other[conn.topic] = conn.msgtype
                    continue
                if conn.msgtype != TOPICS[conn.topic]:
                    raise BagError(
                        f"{bpath}: topic {conn.topic} has type {conn.msgtype}, expected {TOPICS[conn.topic]}"
                    )
                msgtypes[conn.topic] = conn.msgtype
                wanted.append(conn)
            payload_rows: dict[str, list[tuple[int, list[float]]]] = {t: [] for t in TOPICS}
            fast: dict[str, list[int]] = {t: [] for t in TOPICS}  # log times of fast-path messages
            if wanted:
                layouts = {t: _layout(TOPICS[t]) for t in TOPICS}
                for conn, log_ns, raw in reader.messages(connections=wanted):
                    topic = conn.topic
                    if layouts[topic].matches(raw):
                        raws[topic].append(bytes(raw))
                        fast[topic].append(log_ns)
                    else:
                        msg = reader.deserialize(raw, conn.msgtype)
                        sec, nsec = _stamp_of(msg)
                        stamp = sec * 1_000_000_000 + nsec
                        payload_rows[topic].append((stamp, _extract(msg, conn.msgtype)))
                        mismatched[topic] += int(stamp != log_ns)
            start_ns, end_ns = (reader.start_time, reader.end_time - 1) if reader.message_count else (0, 0)
    except AnyReaderError as err:
        raise BagError(f"{bpath}: cannot read bag: {err}") from err

    # decode, per topic: (stamps, payload) arrays
    decoded: dict[str, tuple[NDArray[np.int64], Array]] = {}
    for topic, msgtype in TOPICS.items():
        layout = _layout(msgtype)
        parts_t, parts_p = [], []
        if raws[topic]:
            buf = np.frombuffer(b"".join(raws[topic]), dtype=np.uint8).reshape(-1, layout.size)
            t_fast, p_fast = layout.unpack(buf)
            mismatched[topic] += int(np.count_nonzero(t_fast != np.array(fast[topic], dtype=np.int64)))
            parts_t.append(t_fast)
            parts_p.append(p_fast)
        if payload_rows[topic]:
            parts_t.append(np.array([s for s, _ in payload_rows[topic]], dtype=np.int64))
            rows_p = np.array([v for _, v in payload_rows[topic]], dtype=np.float64)
            parts_p.append(rows_p.reshape(-1, len(layout.floats)))
        if parts_t:
            decoded[topic] = (np.concatenate(parts_t), np.concatenate(parts_p))
        else:
            decoded[topic] = (np.zeros(0, dtype=np.int64), np.zeros((0, len(layout.floats))))

    all_t = np.unique(np.concatenate([t for t, _ in decoded.values()]))
    rec = RunRecord.empty(all_t.shape[0])
    rec.t_ns[:] = all_t
    counts, missing, dups = {}, {}, {}
    for topic, (t, p) in decoded.items():
        counts[topic] = int(t.shape[0])
        # keep the first message of each stamp (stable sort keeps bag order among equal stamps)
        order = np.argsort(t, kind="stable")
        t_sorted, p_sorted = t[order], p[order]
        first = np.ones(t_sorted.shape[0], dtype=bool)
        first[1:] = t_sorted[1:] != t_sorted[:-1]
        dups[topic] = int(np.count_nonzero(~first))
        rows = np.searchsorted(all_t, t_sorted[first])
        _fill(rec, topic, rows, p_sorted[first])
        missing[topic] = int(all_t.shape[0] - rows.shape[0])
    return BagContents(
        path=bpath, record=rec, msgtypes=msgtypes, counts=counts, missing=missing, duplicates=dups,
        log_time_mismatches=mismatched, other_topics=other, start_ns=int(start_ns), end_ns=int(end_ns),
    )


def read_record(path: str | Path) -> RunRecord:
    """The :class:`RunRecord` of any run directory's (or bag directory's) bag; see :func:`load_bag`."""
    return load_bag(path).record
