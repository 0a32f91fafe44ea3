"""``scripts/run.sh`` end to end: five processes on a private domain, the run directory read back with rosbags."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from ros_helpers import REPO, as_received, bag_counts, domain_id

from uuv_common.frames import BODY_FRAME, WORLD_FRAME

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DOMAIN_OFFSET = 1
DURATION_S = 5.0
DT_NS = 10_000_000
N = int(DURATION_S * 1e9) // DT_NS

#: Design section 4.
SECTION_4 = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/uuv/measured_pose": "geometry_msgs/msg/PoseWithCovarianceStamped",
    "/uuv/ground_truth": "nav_msgs/msg/Odometry",
    "/uuv/reference": "nav_msgs/msg/Odometry",
    "/uuv/estimate": "nav_msgs/msg/Odometry",
    "/uuv/observer/injection": "geometry_msgs/msg/WrenchStamped",
    "/uuv/wrench": "geometry_msgs/msg/WrenchStamped",
}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("run") / "helix"
    env = {**os.environ, "UUV_ROS_DOMAIN_ID": str(domain_id(DOMAIN_OFFSET)), "UUV_RUN_PYTHON": sys.executable}
    proc = subprocess.run(
        ["bash", str(REPO / "scripts" / "run.sh"), "--duration", str(DURATION_S), "--out", str(out)],
        env=env, capture_output=True, text=True, timeout=240, check=False,
    )
    print(proc.stdout)
    assert proc.returncode == 0, f"run.sh failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    return out, proc.stdout


@pytest.mark.timeout(300)
def test_run_sh_reports_and_leaves_a_complete_run_dir(run_dir: tuple[Path, str]) -> None:
    out, stdout = run_dir
    assert "real-time factor" in stdout
    assert f"{N} steps" in stdout
    for name in ("run.yaml", "metrics.json", "ros_params.yaml", "bag/metadata.yaml"):
        assert (out / name).is_file(), name
    assert len(list((out / "figures").glob("*.png"))) == 7
    meta = yaml.safe_load((out / "run.yaml").read_text())
    assert meta["run"]["completed"] is True
    assert meta["run"]["steps_recorded"] == N
    assert meta["resolved"]["n_steps"] == N
    assert "true" in meta["resolved"] and "nominal" in meta["resolved"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics  # helper B's schema; here only that it was written from the bag


def test_bag_topics_types_frames_and_one_message_per_step(run_dir: tuple[Path, str]) -> None:
    from rosbags.highlevel import AnyReader

    out, _ = run_dir
    stamps: dict[str, list[int]] = {t: [] for t in SECTION_4}
    with AnyReader([out / "bag"]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == SECTION_4
        for conn, log_ns, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            stamp = msg.clock if conn.topic == "/clock" else msg.header.stamp
            t_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
            assert log_ns == t_ns, f"{conn.topic}: log time {log_ns} != stamp {t_ns}"
            stamps[conn.topic].append(t_ns)
            if conn.msgtype == "nav_msgs/msg/Odometry":
                assert (msg.header.frame_id, msg.child_frame_id) == (WORLD_FRAME, BODY_FRAME), conn.topic
            elif conn.msgtype == "geometry_msgs/msg/PoseWithCovarianceStamped":
                assert msg.header.frame_id == WORLD_FRAME
            elif conn.msgtype == "geometry_msgs/msg/WrenchStamped":
                assert msg.header.frame_id == BODY_FRAME, conn.topic
    expected = list(range(0, N * DT_NS, DT_NS))
    for topic, s in stamps.items():
        assert sorted(s) == expected, f"{topic}: not exactly one message per step"


def test_bag_metadata_is_complete(run_dir: tuple[Path, str]) -> None:
    out, _ = run_dir
    info = yaml.safe_load((out / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["storage_identifier"] == "mcap"
    assert info["message_count"] == 7 * N
    assert info["duration"]["nanoseconds"] == (N - 1) * DT_NS
    assert info["starting_time"]["nanoseconds_since_epoch"] == 0
    assert len(info["relative_file_paths"]) == 1 and info["relative_file_paths"][0].endswith(".mcap")
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(topics) == set(SECTION_4)
    for name, t in topics.items():
        assert t["message_count"] == N, name
        md = t["topic_metadata"]
        assert md["type"] == SECTION_4[name]
        assert md["serialization_format"] == "cdr"
        assert md["type_description_hash"].startswith("RIHS01_")
        assert md["offered_qos_profiles"][0]["reliability"] == "reliable"


def test_recorded_graph_equals_offline_runner(run_dir: tuple[Path, str]) -> None:
    """The bag read back equals simulate()'s record bit for bit (eta_hat's angles after one quaternion trip)."""
    from uuv_sim.bag import read_record
    from uuv_sim.ros_params import load_setup
    from uuv_sim.simulate import simulate

    out, _ = run_dir
    graph = read_record(out)
    setup = load_setup(REPO / "config" / "scenarios" / "paper_helix.yaml", {"sim.duration": DURATION_S})
    rec = simulate(setup).record
    as_received(rec)
    for name in ("t_ns", "eta", "eta_true", "nu_true", "ref", "eta_hat", "nu_hat", "f", "tau", "q_eta", "q_true",
                 "q_ref"):
        np.testing.assert_array_equal(getattr(graph, name), getattr(rec, name), err_msg=name)


def test_offline_run_directory_equals_the_graphs(run_dir: tuple[Path, str], tmp_path: Path) -> None:
    """``uuv-sim run``'s bag carries the same numbers as the graph's bag, message for message (every float
    of every message, the quaternions included), so their metrics.json agree exactly too."""
    from rosbags.highlevel import AnyReader

    from uuv_sim.cli import sim_main as uuv_sim

    out, _ = run_dir
    offline = tmp_path / "offline"
    assert uuv_sim(["run", str(REPO / "config" / "scenarios" / "paper_helix.yaml"), "--duration", str(DURATION_S),
                    "--out", str(offline), "--no-figures"]) == 0

    def numbers(msg: object) -> list[float]:
        """Every number of a deserialized message, depth first (stamps, pose, quaternion, covariance...)."""
        if isinstance(msg, (int, float)):
            return [float(msg)]
        if isinstance(msg, np.ndarray):
            return [float(v) for v in msg.ravel()]
        if hasattr(msg, "__dataclass_fields__"):
            return [v for name in msg.__dataclass_fields__ for v in numbers(getattr(msg, name))]
        return []  # strings (frame ids): checked by test_bag_topics_types_frames_and_one_message_per_step

    def payloads(d: Path) -> dict[str, np.ndarray]:
        got: dict[str, list[list[float]]] = {}
        with AnyReader([d / "bag"]) as reader:  # rosbags: an independent CDR reader
            for conn, _, raw in reader.messages():
                got.setdefault(conn.topic, []).append(numbers(reader.deserialize(raw, conn.msgtype)))
        return {k: np.array(v) for k, v in got.items()}

    g, o = payloads(out), payloads(offline)
    assert set(g) == set(o) == set(SECTION_4)
    for topic in SECTION_4:
        assert g[topic].shape == o[topic].shape == (N, g[topic].shape[1]), topic
        np.testing.assert_array_equal(o[topic], g[topic], err_msg=topic)
    mg, mo = (json.loads((d / "metrics.json").read_text()) for d in (out, offline))
    assert mg["quantities"] == mo["quantities"]


def _processes_mentioning(text: str) -> list[int]:
    pids = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                if text.encode() in (proc / "cmdline").read_bytes():
                    pids.append(int(proc.name))
            except OSError:
                pass
    return pids


@pytest.mark.timeout(300)
def test_sigint_stops_every_process_and_leaves_a_readable_bag(tmp_path: Path) -> None:
    import signal

    out = tmp_path / "interrupted"
    proc = _start_run(out, DOMAIN_OFFSET + 1, settle_s=8.0)
    try:
        proc.send_signal(signal.SIGINT)
        stdout, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stdout
    assert _processes_mentioning(str(out)) == [], "run.sh left processes behind"
    counts = bag_counts(out)  # finalized: metadata and index written
    assert len(counts) == 7
    assert min(counts.values()) > 10 and max(counts.values()) - min(counts.values()) <= 1, counts
    meta = yaml.safe_load((out / "run.yaml").read_text())
    assert meta["run"]["completed"] is False
    assert (out / "metrics.json").is_file()


def _start_run(out: Path, offset: int, *extra: str, settle_s: float = 6.0) -> subprocess.Popen[str]:
    """scripts/run.sh on a long helix run in the background, once its recorder records and the graph has
    stepped for about ``settle_s`` (discovery included)."""
    import time

    env = {**os.environ, "UUV_ROS_DOMAIN_ID": str(domain_id(offset)), "UUV_RUN_PYTHON": sys.executable}
    proc = subprocess.Popen(["bash", str(REPO / "scripts" / "run.sh"), "--duration", "600", "--out", str(out),
                             *extra], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 120
    log = out / "logs" / "uuv_recorder.log"
    while not (log.exists() and "recording to" in log.read_text()):
        assert proc.poll() is None, proc.stdout.read() if proc.stdout else ""
        assert time.monotonic() < deadline, "the recorder did not start"
        time.sleep(0.2)
    time.sleep(settle_s)  # discovery, then a few seconds of stepping
    return proc


def _assert_prefix_equals_offline(out: Path, complete: int) -> None:
    """Every step the graph completed before the fault is in the bag, bit for bit the offline runner's."""
    from uuv_sim.bag import read_record
    from uuv_sim.ros_params import load_setup
    from uuv_sim.simulate import simulate

    graph = read_record(out)
    setup = load_setup(REPO / "config" / "scenarios" / "paper_helix.yaml", {"sim.duration": 600.0})
    rec = simulate(setup, n_steps=complete).record
    as_received(rec)
    for name in ("t_ns", "eta", "eta_true", "nu_true", "ref", "eta_hat", "nu_hat", "f", "tau"):
        np.testing.assert_array_equal(getattr(graph, name)[:complete], getattr(rec, name), err_msg=name)


@pytest.mark.timeout(300)
def test_sigterm_stops_every_process_and_keeps_every_recorded_message(tmp_path: Path) -> None:
    import signal

    out = tmp_path / "terminated"
    proc = _start_run(out, DOMAIN_OFFSET + 2)
    try:
        proc.send_signal(signal.SIGTERM)
        stdout, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, stdout
    assert "interrupted (SIGTERM)" in stdout
    assert _processes_mentioning(str(out)) == [], "run.sh left processes behind"
    counts = bag_counts(out)
    assert len(counts) == 7 and min(counts.values()) > 50, counts
    assert max(counts.values()) - min(counts.values()) <= 1, counts  # at most the step in flight is partial
    meta = yaml.safe_load((out / "run.yaml").read_text())
    assert meta["run"]["completed"] is False and "interrupted" in meta["run"]["stop_reason"]
    assert json.loads((out / "metrics.json").read_text())["run"]["stop_reason"] == meta["run"]["stop_reason"]
    _assert_prefix_equals_offline(out, min(counts.values()))


@pytest.mark.timeout(300)
def test_killed_node_is_named_and_the_run_ends_cleanly(tmp_path: Path) -> None:
    """SIGKILL the observer mid-run: the plant notices within its step timeout (2 s, + 1 s for the others'
    reports), names the topic it misses and, through the controller's report, the node that went silent; every
    other process ends by itself and the recorder closes the bag with every message published before the kill."""
    import signal
    import time

    out = tmp_path / "killed"
    proc = _start_run(out, DOMAIN_OFFSET + 3, "--step-timeout", "2")
    try:
        observer = [p for p in _processes_mentioning(str(out)) if b"uuv_observer" in Path(f"/proc/{p}/cmdline")
                    .read_bytes()]
        assert len(observer) == 1, observer
        os.kill(observer[0], signal.SIGKILL)
        killed = time.monotonic()
        stdout, _ = proc.communicate(timeout=120)
        ended = time.monotonic()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, stdout
    assert _processes_mentioning(str(out)) == [], "run.sh left processes behind"
    assert ended - killed < 30.0
    meta = yaml.safe_load((out / "run.yaml").read_text())
    reason = meta["run"]["stop_reason"]
    for text in ("failed: uuv_plant: no /uuv/wrench (published by uuv_controller)", "within step_timeout_s = 2 s",
                 "uuv_controller waits for /uuv/", "(published by uuv_observer)", "uuv_observer sent no report"):
        assert text in reason, (text, reason)
    assert json.loads((out / "metrics.json").read_text())["run"]["stop_reason"] == reason
    nodes = meta["run"]["nodes"]
    assert nodes["uuv_plant"]["event"] == "failed"
    assert nodes.get("uuv_observer", {}).get("event") in (None, "waiting")  # killed: it never announced an end
    assert {nodes[n]["event"] for n in ("uuv_controller", "uuv_reference")} == {"ended"}
    counts = bag_counts(out)
    k = counts["/clock"] - 1  # the plant published steps 0..k; the controller never got the step-k estimate
    assert k > 50
    assert counts["/uuv/wrench"] == k, counts
    for topic in ("/uuv/measured_pose", "/uuv/ground_truth", "/uuv/reference"):
        assert counts[topic] == k + 1, counts
    for topic in ("/uuv/estimate", "/uuv/observer/injection"):  # the kill may fall between the two publications
        assert counts[topic] in (k, k + 1), counts
    _assert_prefix_equals_offline(out, k)


@pytest.mark.timeout(300)
def test_killed_recorder_loses_only_what_it_held_in_memory(tmp_path: Path) -> None:
    """SIGKILL the recorder mid-run: its bag has no footer and no metadata.yaml, so run.sh recovers it
    (uuv-bag recover): every step in a chunk that reached the disk is read back, bit for bit the offline
    runner's, and the run directory is finished (run.yaml says why it is short, metrics.json, figures/)."""
    import signal
    import time

    from uuv_sim.bag import read_record
    from uuv_sim.recover import complete_prefix

    out = tmp_path / "recorder_killed"
    proc = _start_run(out, DOMAIN_OFFSET + 10, "--duration", "60")  # the graph goes on without its recorder
    try:
        mcap = next((out / "bag").glob("*.mcap"))
        deadline = time.monotonic() + 60
        while complete_prefix(mcap.read_bytes())[1] < 3:  # three chunks on disk
            assert proc.poll() is None and time.monotonic() < deadline, "no chunk reached the disk"
            time.sleep(0.2)
        recorder = [p for p in _processes_mentioning(str(out)) if b"uuv_sim.recorder" in Path(f"/proc/{p}/cmdline")
                    .read_bytes()]
        assert len(recorder) == 1, recorder
        os.kill(recorder[0], signal.SIGKILL)
        while True:  # until it is gone (or a zombie): then nothing more reaches the file
            try:
                if Path(f"/proc/{recorder[0]}/stat").read_text().split(") ", 1)[1][0] == "Z":
                    break
            except OSError:
                break
            time.sleep(0.01)
        on_disk = mcap.read_bytes()  # what the killed recorder left
        stdout, _ = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, stdout
    assert "without finalizing the bag: recovering it" in stdout and "recovered " in stdout, stdout
    assert "uuv_recorder exited with code 137" in stdout, stdout  # SIGKILL
    assert _processes_mentioning(str(out)) == [], "run.sh left processes behind"
    assert (out / "bag.unfinalized").is_dir() and (out / "bag" / "metadata.yaml").is_file()
    _, chunks, footer = complete_prefix(on_disk)
    assert chunks >= 3 and not footer
    counts = bag_counts(out)  # rosbags reads the recovered bag
    assert len(counts) == 7
    complete = min(counts.values())
    assert complete >= 3 * 300, counts  # a 1 MiB chunk holds ~350 steps of the 7 topics
    assert max(counts.values()) - complete <= 1, counts  # a chunk may end inside a step
    _assert_prefix_equals_offline(out, complete)
    meta = yaml.safe_load((out / "run.yaml").read_text())
    assert meta["run"]["completed"] is False
    assert f"uuv-bag recover kept {complete} complete steps of 6000" in meta["run"]["stop_reason"]
    assert meta["run"]["recovered"]["chunks"] == chunks  # exactly the chunks the killed recorder left
    assert json.loads((out / "metrics.json").read_text())["run"]["stop_reason"] == meta["run"]["stop_reason"]
    assert len(list((out / "figures").glob("*.png"))) == 7
    assert len(read_record(out)) == max(counts.values())


def test_rejected_scenario_exits_2_and_writes_nothing(tmp_path: Path) -> None:
    env = {**os.environ, "UUV_ROS_DOMAIN_ID": str(domain_id(DOMAIN_OFFSET + 4)), "UUV_RUN_PYTHON": sys.executable}
    out = tmp_path / "never"
    for args, fragments in (
        (["--set", "controller.B=[0.0, 1.0, 1.0]"], ["paper_helix.yaml", "controller.B.0 = 0.0", "greater than 0"]),
        (["--set", "limits.min_turn_radius=150"], ["feasibility condition (5) first at t = 0 s"]),
        (["--set", "faults.pose_drop=1.5"], ["faults.pose_drop = 1.5", "less than or equal to 1"]),
    ):
        proc = subprocess.run(["bash", str(REPO / "scripts" / "run.sh"), "--duration", "1", "--out", str(out), *args],
                              env=env, capture_output=True, text=True, timeout=120, check=False)
        assert proc.returncode == 2, (args, proc.stdout, proc.stderr)
        for fragment in fragments:
            assert fragment in proc.stderr, (fragment, proc.stderr)
        assert "nothing was written or started" in proc.stderr
        assert not out.exists()
    # an existing directory that is not a run directory is never replaced, even with --overwrite
    out.mkdir()
    (out / "precious.txt").write_text("keep")
    for extra in ([], ["--overwrite"]):
        proc = subprocess.run(["bash", str(REPO / "scripts" / "run.sh"), "--duration", "1", "--out", str(out), *extra],
                              env=env, capture_output=True, text=True, timeout=120, check=False)
        assert proc.returncode == 2, proc.stderr
        assert str(out) in proc.stderr and ("exists already" in proc.stderr or "not a run directory" in proc.stderr)
    assert sorted(p.name for p in out.iterdir()) == ["precious.txt"]
    # a start script rejects the scenario the same way, before its node starts
    bad = tmp_path / "bad.yaml"
    bad.write_text((REPO / "config" / "scenarios" / "paper_helix.yaml").read_text()
                   .replace("../vehicles/", str(REPO / "config" / "vehicles") + "/").replace("kx: 0.6", "kx: .nan"))
    proc = subprocess.run(["bash", str(REPO / "scripts" / "start_plant.sh"), str(bad)], env=env,
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 2 and "controller.kx = nan" in proc.stderr, proc.stderr
