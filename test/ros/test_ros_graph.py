"""All four nodes in one process on one executor, against the offline runner, step for step.

The nodes get their parameters from the params file generated from the same scenario the offline runner
reads; a capture node (named ``uuv_recorder``, so the nodes wait for it as they wait for the recorder)
keeps the CDR bytes of every loop-topic message. Expected: bit-identical numbers (tolerance 0), because
both sides evaluate the same cores on the same doubles in the same order, the attitudes cross the topics
as quaternions in both (the offline runner emulates it), and CDR carries float64 unchanged.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from ros_helpers import SCENARIO, WORKING_GAINS, spin_until

from uuv_common import ros_conversions as rc
from uuv_common.frames import BODY_FRAME, WORLD_FRAME, through_quaternion

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DOMAIN_OFFSET = 0
DURATION_S = 30.0


def _decode(msgs: dict[str, list[bytes]]) -> dict[str, np.ndarray]:
    """Arrays as the offline RunRecord has them, decoded from the captured bytes."""
    odom = {t: [rc.decode_odometry(m) for m in msgs[t]] for t in (rc.GROUND_TRUTH, rc.REFERENCE, rc.ESTIMATE)}
    inj = [rc.decode_wrench(m) for m in msgs[rc.INJECTION]]
    wr = [rc.decode_wrench(m) for m in msgs[rc.WRENCH]]
    return {
        "eta": np.array([rc.decode_pose(m)[2] for m in msgs[rc.MEASURED_POSE]]),
        "eta_true": np.array([o.eta for o in odom[rc.GROUND_TRUTH]]),
        "nu_true": np.array([o.nu for o in odom[rc.GROUND_TRUTH]]),
        "ref": np.array([[*o.eta, o.linear[0], o.angular[1], o.angular[2]] for o in odom[rc.REFERENCE]]),
        "eta_hat": np.array([o.eta for o in odom[rc.ESTIMATE]]),
        "nu_hat": np.array([o.nu for o in odom[rc.ESTIMATE]]),
        "f": np.array([[*w.force, w.torque[1], w.torque[2]] for w in inj]),
        "tau": np.array([[w.force[0], w.torque[1], w.torque[2]] for w in wr]),
    }


@pytest.fixture(scope="module")
def graph_run(ros_domain: int, tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    from uuv_common.lockstep import make_executor
    from uuv_controller.node import ControllerNode
    from uuv_observer.node import ObserverNode
    from uuv_plant.node import PlantNode
    from uuv_reference.node import ReferenceNode
    from uuv_sim.ros_params import load_setup, node_parameters, write_params

    overrides = {**WORKING_GAINS, "sim.duration": DURATION_S}
    setup = load_setup(SCENARIO, overrides)
    tmp = tmp_path_factory.mktemp("graph")
    # traced (uuv_common.steptrace), which must not change a number: the bit-for-bit test below runs on it
    params = write_params(tmp / "params.yaml", node_parameters(
        setup, scenario_file=SCENARIO, overrides=overrides, step_timeout_s=30.0, trace_dir=tmp / "trace"))
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain, args=["--ros-args", "--params-file", str(params)])

    class Capture(Node):
        def __init__(self) -> None:
            super().__init__("uuv_recorder", context=ctx)
            self.msgs: dict[str, list[bytes]] = {t: [] for t in rc.LOOP_TOPICS}
            for topic in rc.LOOP_TOPICS:
                self.create_subscription(rc.message_class(rc.TOPIC_TYPES[topic]), topic,
                                         lambda raw, topic=topic: self.msgs[topic].append(raw), rc.loop_qos(), raw=True)

    executor = make_executor("events", ctx)
    capture = Capture()
    nodes = {n.get_name(): n for n in (PlantNode(context=ctx), ReferenceNode(context=ctx),
                                        ObserverNode(context=ctx), ControllerNode(context=ctx))}
    for node in [*nodes.values(), capture]:
        executor.add_node(node)
    try:
        t0 = time.monotonic()
        done = spin_until(executor, lambda: all(n.done.done() for n in nodes.values())
                          and min(len(v) for v in capture.msgs.values()) >= setup.n_steps, timeout_s=240.0)
        wall = time.monotonic() - t0
        # graph introspection while every node is still alive
        subs = {name: dict(capture.get_subscriber_names_and_types_by_node(name, "/")) for name in nodes}
        gt_subscribers = sorted(i.node_name for i in capture.get_subscriptions_info_by_topic(rc.GROUND_TRUTH))
        summaries = {name: n.summary() for name, n in nodes.items()}
        errors = {name: n.error for name, n in nodes.items()}
        rejected = {name: n.inbox.rejected_total for name, n in nodes.items()}
        print(f"\nin-process graph (EventsExecutor): {summaries['uuv_plant']} (incl. discovery: {wall:.2f} s)")
    finally:
        executor.shutdown()
        for node in [*nodes.values(), capture]:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return {"done": done, "setup": setup, "msgs": capture.msgs, "subs": subs, "gt_subscribers": gt_subscribers,
            "errors": errors, "rejected": rejected, "trace_dir": tmp / "trace"}


def test_graph_completes_without_rejections(graph_run: dict) -> None:
    assert graph_run["errors"] == dict.fromkeys(graph_run["errors"])
    assert graph_run["done"], "the graph did not finish in time"
    assert set(graph_run["rejected"].values()) == {0}


def test_one_message_per_topic_per_step_with_monotonic_stamps(graph_run: dict) -> None:
    setup = graph_run["setup"]
    expected = np.arange(setup.n_steps, dtype=np.int64) * setup.dt_ns
    for topic, msgs in graph_run["msgs"].items():
        stamps = np.array([rc.stamp_ns(m) for m in msgs], dtype=np.int64)
        assert stamps.shape == expected.shape, f"{topic}: {len(stamps)} messages for {setup.n_steps} steps"
        assert np.all(np.diff(stamps) > 0), f"{topic}: stamps not strictly increasing"
        np.testing.assert_array_equal(stamps, expected, err_msg=topic)


def test_frames(graph_run: dict) -> None:
    msgs = graph_run["msgs"]
    assert rc.decode_pose(msgs[rc.MEASURED_POSE][0])[1] == WORLD_FRAME
    for topic in (rc.GROUND_TRUTH, rc.REFERENCE, rc.ESTIMATE):
        o = rc.decode_odometry(msgs[topic][-1])
        assert (o.frame_id, o.child_frame_id) == (WORLD_FRAME, BODY_FRAME), topic
    for topic in (rc.INJECTION, rc.WRENCH):
        assert rc.decode_wrench(msgs[topic][-1]).frame_id == BODY_FRAME, topic


def test_graph_equals_offline_runner_bit_for_bit(graph_run: dict) -> None:
    from uuv_sim.simulate import simulate

    result = simulate(graph_run["setup"])
    assert result.completed, result.stop_reason
    rec = result.record
    got = _decode(graph_run["msgs"])
    # eta_hat crosses /uuv/estimate as a quaternion; the offline record keeps the observer's raw angles
    eta_hat = rec.eta_hat.copy()
    eta_hat[:, 3:5] = [through_quaternion(th, ps) for th, ps in rec.eta_hat[:, 3:5]]
    want = {"eta": rec.eta, "eta_true": rec.eta_true, "nu_true": rec.nu_true, "ref": rec.ref, "eta_hat": eta_hat,
            "nu_hat": rec.nu_hat, "f": rec.f, "tau": rec.tau}
    for name, a in want.items():
        b = got[name]
        assert b.shape == a.shape, name
        diff = float(np.max(np.abs(b - a)))
        assert np.array_equal(b, a), f"{name}: graph differs from the offline runner by up to {diff:g}"
    # and the run is a real closed loop, not a trivial one: the vehicle moved towards the helix
    assert np.linalg.norm(rec.eta[-1, :3] - rec.eta[0, :3]) > 10.0


def test_observer_and_controller_do_not_subscribe_to_ground_truth(graph_run: dict) -> None:
    subs = graph_run["subs"]
    assert graph_run["gt_subscribers"] == ["uuv_recorder"]
    for name in ("uuv_observer", "uuv_controller"):
        assert rc.GROUND_TRUTH not in subs[name], f"{name} subscribes to {rc.GROUND_TRUTH}"
        assert rc.MEASURED_POSE in subs[name], f"{name}: introspection found no {rc.MEASURED_POSE} subscription"
    assert set(subs["uuv_observer"]) >= {rc.MEASURED_POSE, rc.WRENCH}
    assert set(subs["uuv_controller"]) >= {rc.MEASURED_POSE, rc.REFERENCE, rc.ESTIMATE, rc.INJECTION}
    assert set(subs["uuv_plant"]) >= {rc.WRENCH}


def test_step_trace_of_every_node_gives_the_per_hop_breakdown(graph_run: dict) -> None:
    from uuv_common.steptrace import CRITICAL_PATH, breakdown, read_trace

    n = graph_run["setup"].n_steps
    files = sorted(p.name for p in graph_run["trace_dir"].glob("trace_*.csv"))
    assert files == [f"trace_{x}.csv" for x in ("uuv_controller", "uuv_observer", "uuv_plant", "uuv_reference")]
    rows = [r for f in sorted(graph_run["trace_dir"].glob("trace_*.csv")) for r in read_trace(f)]
    pubs = {(node, topic) for node, event, topic, _, _ in rows if event == "pub"}
    assert pubs == {("uuv_plant", rc.CLOCK), ("uuv_plant", rc.MEASURED_POSE), ("uuv_plant", rc.GROUND_TRUTH),
                    ("uuv_reference", rc.REFERENCE), ("uuv_observer", rc.ESTIMATE), ("uuv_observer", rc.INJECTION),
                    ("uuv_controller", rc.WRENCH)}
    for node, topic in pubs:  # one publish per step of every output, in step order
        steps = [s for nd, e, tp, s, _ in rows if (nd, e, tp) == (node, "pub", topic)]
        assert steps == list(range(n)), f"{node} {topic}"
    b = breakdown(rows, warmup=100)
    assert b["steps"] == n - 1 - 100  # every step k -> k+1 after the warm-up
    segments = b["critical_path"]
    assert list(segments) == [label for label, _, _ in CRITICAL_PATH]
    assert all(st["n"] == b["steps"] and st["mean_us"] > 0 for st in segments.values())
    # the segments tile the step: their means add up to the mean period (each rounded to 0.1 us)
    assert abs(sum(st["mean_us"] for st in segments.values()) - b["step_period"]["mean_us"]) < 0.1 * 7
    # the controller hears every one of its four inputs; nobody hears the ground truth but the recorder
    assert {k.split(": ")[0] for k in b["hops"] if k.endswith("-> uuv_controller")} == {
        rc.MEASURED_POSE, rc.REFERENCE, rc.ESTIMATE, rc.INJECTION}
    assert not [k for k in b["hops"] if k.startswith(rc.GROUND_TRUTH)]
    assert set(b["cpu_us_per_step"]) == {"uuv_controller", "uuv_observer", "uuv_plant", "uuv_reference"}
    assert all(v > 0 for v in b["peak_rss_mib"].values())
