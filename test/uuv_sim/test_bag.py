"""Bag round trip: write a synthetic record, read it back with rosbags' AnyReader directly and with read_record."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosReliability
from rosbags.typesys import Stores, get_typestore

from uuv_common.frames import euler_from_quaternion, quaternion_from_euler
from uuv_sim.bag import (
    TOPICS,
    BagError,
    BagWriter,
    _build,
    _layout,
    _payloads,
    euler_from_quaternions,
    load_bag,
    quaternions_from_euler,
    read_record,
    write_bag,
)
from uuv_sim.record import RunRecord

DT_NS = 10_000_000
FIELDS = ("eta", "eta_true", "nu_true", "ref", "eta_hat", "nu_hat", "f", "tau")


def synthetic(n: int = 50, seed: int = 0, t0_ns: int = 0) -> RunRecord:
    rng = np.random.default_rng(seed)
    rec = RunRecord.empty(n)
    rec.t_ns[:] = t0_ns + np.arange(n, dtype=np.int64) * DT_NS + 1_234  # not on whole seconds
    for name in FIELDS:
        a = getattr(rec, name)
        a[:] = rng.normal(scale=10.0, size=a.shape)
    for a in (rec.eta, rec.eta_true, rec.eta_hat, rec.ref):
        a[:, 3] = rng.uniform(-1.5, 1.5, n)  # pitch in (-pi/2, pi/2)
        a[:, 4] = rng.uniform(-np.pi, np.pi, n)  # yaw in (-pi, pi]
    return rec


@pytest.fixture
def written(tmp_path: Path) -> tuple[Path, RunRecord, dict[str, int]]:
    rec = synthetic(50)
    path = tmp_path / "bag"
    counts = write_bag(path, rec, custom_data={"uuv_sim.scenario": "synthetic"})
    return path, rec, counts


def _stamp_ns(msg: object) -> int:
    stamp = msg.clock if hasattr(msg, "clock") else msg.header.stamp  # type: ignore[attr-defined]
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _euler(q: object) -> tuple[float, float]:
    return euler_from_quaternion(q.x, q.y, q.z, q.w)  # type: ignore[attr-defined]


def test_anyreader_sees_every_topic_field_and_stamp(written: tuple[Path, RunRecord, dict[str, int]]) -> None:
    path, rec, counts = written
    assert counts == dict.fromkeys(TOPICS, 50)
    assert (path / "metadata.yaml").exists() and list(path.glob("*.mcap"))
    seen: dict[str, list[object]] = {t: [] for t in TOPICS}
    order: list[str] = []
    with AnyReader([path]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == TOPICS
        for conn in reader.connections:
            assert conn.msgcount == 50
            assert [q.reliability for q in conn.ext.offered_qos_profiles] == [QosReliability.RELIABLE]
        for conn, log_ns, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            assert log_ns == _stamp_ns(msg)
            seen[conn.topic].append(msg)
            order.append(conn.topic)
    assert order == list(TOPICS) * 50  # lockstep order within each step
    t = rec.t_ns.tolist()
    for msgs in seen.values():
        assert [_stamp_ns(m) for m in msgs] == t
    for k in range(50):
        clock = seen["/clock"][k]
        assert (clock.clock.sec, clock.clock.nanosec) == divmod(t[k], 1_000_000_000)
        pose = seen["/uuv/measured_pose"][k]
        assert pose.header.frame_id == "world_ned"
        p = pose.pose.pose
        assert [p.position.x, p.position.y, p.position.z] == rec.eta[k, :3].tolist()
        assert np.allclose(_euler(p.orientation), rec.eta[k, 3:], atol=1e-12, rtol=0)
        for topic, eta, nu in (("/uuv/ground_truth", rec.eta_true, rec.nu_true),
                               ("/uuv/estimate", rec.eta_hat, rec.nu_hat)):
            m = seen[topic][k]
            assert (m.header.frame_id, m.child_frame_id) == ("world_ned", "base_link_frd")
            pp, tw = m.pose.pose, m.twist.twist
            assert [pp.position.x, pp.position.y, pp.position.z] == eta[k, :3].tolist()
            assert tuple(pp.orientation.__getattribute__(a) for a in "xyzw") == quaternion_from_euler(*eta[k, 3:])
            assert [tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.y, tw.angular.z] == nu[k].tolist()
            assert tw.angular.x == 0.0
        ref = seen["/uuv/reference"][k]
        assert (ref.header.frame_id, ref.child_frame_id) == ("world_ned", "base_link_frd")
        assert [ref.pose.pose.position.x, ref.pose.pose.position.y, ref.pose.pose.position.z] == rec.ref[k, :3].tolist()
        assert np.allclose(_euler(ref.pose.pose.orientation), rec.ref[k, 3:5], atol=1e-12, rtol=0)
        tw = ref.twist.twist
        assert [tw.linear.x, tw.angular.y, tw.angular.z] == rec.ref[k, 5:8].tolist()
        assert [tw.linear.y, tw.linear.z, tw.angular.x] == [0.0, 0.0, 0.0]
        inj = seen["/uuv/observer/injection"][k]
        assert inj.header.frame_id == "base_link_frd"
        w = inj.wrench
        assert [w.force.x, w.force.y, w.force.z, w.torque.y, w.torque.z] == rec.f[k].tolist()
        assert w.torque.x == 0.0
        tau = seen["/uuv/wrench"][k]
        assert tau.header.frame_id == "base_link_frd"
        w = tau.wrench
        assert [w.force.x, w.torque.y, w.torque.z] == rec.tau[k].tolist()
        assert [w.force.y, w.force.z, w.torque.x] == [0.0, 0.0, 0.0]


def test_read_record_equals_original(written: tuple[Path, RunRecord, dict[str, int]]) -> None:
    path, rec, _ = written
    back = read_record(path)
    assert np.array_equal(back.t_ns, rec.t_ns)
    for name in FIELDS:
        a, b = getattr(back, name), getattr(rec, name)
        assert a.shape == b.shape
        assert np.allclose(a, b, atol=1e-12, rtol=0), name
    for name in ("nu_true", "nu_hat", "f", "tau"):
        assert np.array_equal(getattr(back, name), getattr(rec, name)), name
    assert np.array_equal(back.eta[:, :3], rec.eta[:, :3])
    contents = load_bag(path.parent)  # a run directory holding bag/ works too
    assert contents.missing == dict.fromkeys(TOPICS, 0)
    assert contents.log_time_mismatches == dict.fromkeys(TOPICS, 0)
    assert contents.start_ns == int(rec.t_ns[0]) and contents.end_ns == int(rec.t_ns[-1])


def test_template_bytes_are_the_typestores(written: tuple[Path, RunRecord, dict[str, int]]) -> None:
    """The vectorized packer produces exactly Typestore.serialize_cdr's bytes."""
    _, rec, _ = written
    ts = get_typestore(Stores.ROS2_JAZZY)
    payloads = _payloads(rec)
    for topic, msgtype in TOPICS.items():
        packed = _layout(msgtype).pack(rec.t_ns[:5], payloads[topic][:5])
        for k in range(5):
            sec, nsec = divmod(int(rec.t_ns[k]), 1_000_000_000)
            msg = _build(msgtype, sec, nsec, payloads[topic][k].tolist())
            assert packed[k].tobytes() == bytes(ts.serialize_cdr(msg, msgtype)), topic


def test_vectorized_quaternions_match_frames() -> None:
    rng = np.random.default_rng(3)
    theta, psi = rng.uniform(-1.57, 1.57, 2000), rng.uniform(-np.pi, np.pi, 2000)
    q = quaternions_from_euler(theta, psi)
    assert np.array_equal(q, np.array([quaternion_from_euler(a, b) for a, b in zip(theta, psi, strict=True)]))
    th, ps = euler_from_quaternions(q)
    ref = np.array([euler_from_quaternion(*row) for row in q.tolist()])
    assert np.allclose(np.column_stack([th, ps]), ref, atol=1e-15, rtol=0)


def test_missing_messages_become_nan_rows(tmp_path: Path) -> None:
    rec = synthetic(20, seed=1)
    rec.eta_hat[5] = np.nan  # estimate absent at step 5 ...
    rec.nu_hat[5] = np.nan
    rec.tau[7:9] = np.nan  # ... and the wrench at steps 7 and 8
    counts = write_bag(tmp_path / "bag", rec)
    assert counts["/uuv/estimate"] == 19 and counts["/uuv/wrench"] == 18 and counts["/clock"] == 20
    contents = load_bag(tmp_path / "bag")
    assert contents.missing["/uuv/estimate"] == 1 and contents.missing["/uuv/wrench"] == 2
    back = contents.record
    assert len(back) == 20
    assert np.isnan(back.eta_hat[5]).all() and np.isnan(back.tau[7:9]).all()
    assert np.allclose(back.tau[:7], rec.tau[:7], atol=0, rtol=0)


def test_foreign_bytes_are_deserialized(tmp_path: Path) -> None:
    """A message with another layout (different frame id) goes through rosbags' deserializer."""
    rec = synthetic(3, seed=2)
    ts = get_typestore(Stores.ROS2_JAZZY)
    with BagWriter(tmp_path / "bag") as writer:
        writer.write_record(rec)
        msg = _build("geometry_msgs/msg/WrenchStamped", 9, 0, [1.0, 0.0, 0.0, 0.0, 2.0, 3.0])
        msg.header.frame_id = "base_link"  # not our layout
        writer.write_raw("/uuv/wrench", 9_000_000_000, ts.serialize_cdr(msg, "geometry_msgs/msg/WrenchStamped"))
    contents = load_bag(tmp_path / "bag")
    back = contents.record
    assert len(back) == 4 and back.t_ns[-1] == 9_000_000_000
    assert back.tau[-1].tolist() == [1.0, 2.0, 3.0]
    assert np.isnan(back.eta[-1]).all()
    assert contents.missing["/clock"] == 1


def test_streaming_writer_matches_bulk_and_closes_on_interrupt(tmp_path: Path) -> None:
    rec = synthetic(30, seed=4)
    writer = BagWriter(tmp_path / "bag", buffer_steps=7)

    def record_until_interrupted() -> None:
        with writer:
            for k in range(30):
                writer.write_step(int(rec.t_ns[k]), **{name: getattr(rec, name)[k] for name in FIELDS})
                if k == 19:
                    raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        record_until_interrupted()
    assert writer.closed
    back = read_record(tmp_path / "bag")  # still a readable bag, with the 20 steps written
    assert np.array_equal(back.t_ns, rec.t_ns[:20])
    assert np.array_equal(back.tau, rec.tau[:20])


def test_writer_rejects_bad_input(tmp_path: Path) -> None:
    rec = synthetic(5)
    write_bag(tmp_path / "bag", rec)
    with pytest.raises(BagError, match="exists"):
        write_bag(tmp_path / "bag", rec)
    row = {name: getattr(rec, name)[0] for name in FIELDS}
    with BagWriter(tmp_path / "b2") as writer:
        writer.write_step(10, **row)
        with pytest.raises(BagError, match="not after"):
            writer.write_step(10, **row)
    with pytest.raises(BagError, match="no such bag"):
        read_record(tmp_path / "nothing")


def test_recorded_quaternions_are_written_where_they_still_carry_the_angles() -> None:
    """q_eta / q_true / q_ref go out as recorded (the graph's bits), except a NaN row or a row whose angles
    were edited since: those are encoded from the angles."""
    from uuv_common.frames import euler_from_quaternion

    rec = synthetic(6)
    raw = rec.eta[:, 3:5] + 1e-9  # the plant's own angles; the record holds them as decoded from q
    q = quaternions_from_euler(raw[:, 0], raw[:, 1])
    for name, eta in (("q_eta", rec.eta), ("q_true", rec.eta_true), ("q_ref", rec.ref)):
        eta[:, 3:5] = [euler_from_quaternion(*row) for row in q]
        getattr(rec, name)[:] = q
    rec.q_eta[2] = np.nan  # not recorded
    rec.eta[4, 3] += 0.25  # edited after recording
    pose = _payloads(rec)["/uuv/measured_pose"][:, 3:7]
    encoded = quaternions_from_euler(rec.eta[:, 3], rec.eta[:, 4])
    for k in (0, 1, 3, 5):
        assert np.array_equal(pose[k], q[k]), k  # the recorded bits, not a re-encoding
    assert not np.array_equal(encoded[[0, 1, 3, 5]], q[[0, 1, 3, 5]])  # (which would differ)
    assert np.array_equal(pose[2], encoded[2]) and np.array_equal(pose[4], encoded[4])
    assert np.allclose(_euler_of(pose[4]), rec.eta[4, 3:5], atol=1e-12, rtol=0)
    assert np.array_equal(_payloads(rec)["/uuv/reference"][:, 3:7], q)


def _euler_of(q: np.ndarray) -> tuple[float, float]:
    return euler_from_quaternion(*q)
