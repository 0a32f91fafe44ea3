"""Faults and runtime guards in the real graph (four nodes and the real recorder in one process), against the
offline runner: the same messages survive, the same steps are recorded, the bag reopens with rosbags and
holds every message of every step done, and run.yaml / metrics.json say why the run ended.

Each run is a few seconds of sim time; the recorder writes a real run directory (figures skipped).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from ros_helpers import SCENARIO, as_received, bag_counts, spin_until

from uuv_common import ros_conversions as rc

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DOMAIN_OFFSET = 5
FIELDS = ("t_ns", "eta", "eta_true", "nu_true", "ref", "eta_hat", "nu_hat", "f", "tau")
FAULTS = {"faults.pose_drop": 0.15, "faults.pose_delay": 0.1, "faults.delay_steps": 3, "faults.pose_duplicate": 0.1,
          "faults.pose_noise_std": [0.05, 0.05, 0.02, 0.001, 0.002], "faults.start_s": 0.2}


def run_graph(ros_domain: int, out: Path, overrides: dict[str, Any]) -> dict[str, Any]:
    """The graph on ``overrides`` of the paper helix, recorded into ``out``; what every node said at the end."""
    import rclpy
    from rclpy.context import Context

    from uuv_common.lockstep import make_executor
    from uuv_controller.node import ControllerNode
    from uuv_observer.node import ObserverNode
    from uuv_plant.node import PlantNode
    from uuv_reference.node import ReferenceNode
    from uuv_sim.recorder import RecorderNode, finish_run_dir
    from uuv_sim.ros_params import load_setup, node_parameters, write_params

    setup = load_setup(SCENARIO, overrides)
    params = write_params(out.parent / f"{out.name}.params.yaml", node_parameters(
        setup, scenario_file=SCENARIO, overrides=overrides, run_dir=out, step_timeout_s=20.0))
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain, args=["--ros-args", "--params-file", str(params)])
    executor = make_executor("events", ctx)
    recorder = RecorderNode(context=ctx)
    nodes = {n.get_name(): n for n in (PlantNode(context=ctx), ReferenceNode(context=ctx),
                                        ObserverNode(context=ctx), ControllerNode(context=ctx))}
    for node in [*nodes.values(), recorder]:
        executor.add_node(node)
    try:
        done = spin_until(executor, lambda: all(n.done.done() for n in nodes.values()) and recorder.done.done(),
                          timeout_s=120.0)
        recorder.close()
        metrics = finish_run_dir(recorder, figures=False)
        ends = {name: (n.end_event, n.end_reason) for name, n in nodes.items()}
        rejected = {name: dict(n.inbox.rejected) for name, n in nodes.items()}
    finally:
        executor.shutdown()
        for node in [*nodes.values(), recorder]:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return {"done": done, "setup": setup, "ends": ends, "rejected": rejected, "metrics": metrics,
            "run_yaml": yaml.safe_load((out / "run.yaml").read_text()), "not_recorded": recorder.rejected}


def offline(setup: Any) -> Any:
    from uuv_sim.simulate import simulate

    result = simulate(setup)
    as_received(result.record)
    return result


def assert_same_record(out: Path, want: Any) -> None:
    from uuv_sim.bag import read_record

    got = read_record(out)
    assert len(got) == len(want), (len(got), len(want))
    for name in FIELDS:  # NaN rows (no-fix poses, the missing last wrench) compare equal too
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)


def test_faulty_run_graph_equals_offline_and_loses_nothing(ros_domain: int, tmp_path: Path) -> None:
    out = tmp_path / "faulty"
    g = run_graph(ros_domain, out, {**FAULTS, "sim.duration": 3.0})
    assert g["done"], g["ends"]
    n = g["setup"].n_steps
    assert {name: e for name, (e, _) in g["ends"].items()} == dict.fromkeys(g["ends"], "completed")
    result = offline(g["setup"])
    assert result.completed and len(result.record) == n
    c = result.counters
    assert c["pose_dropped"] > 10 and c["pose_delayed"] > 5 and c["pose_duplicated"] > 5 and c["pose_late_sent"] > 5
    # what survived: the same messages were accepted and rejected, and the same numbers came out
    assert g["run_yaml"]["run"]["counters"] == c
    assert_same_record(out, result.record)
    assert c["rejected_no_fix"] == c["pose_dropped"] + c["pose_delayed"]
    assert c["rejected_out_of_step"] == c["pose_duplicated"] + c["pose_late_sent"]
    for node in ("uuv_observer", "uuv_controller"):  # both consumers rejected exactly these, never integrated
        rej = g["rejected"][node]
        assert rej[(rc.MEASURED_POSE, "no-fix")] == c["rejected_no_fix"], (node, rej)
        assert sum(v for (t, r), v in rej.items() if t == rc.MEASURED_POSE and r != "no-fix") \
            == c["rejected_out_of_step"], (node, rej)
    # nothing lost: one message per topic per step (the no-fix poses included), the extra copies not recorded
    assert bag_counts(out) == dict.fromkeys(rc.LOOP_TOPICS, n)
    assert g["not_recorded"] == c["rejected_out_of_step"]
    rec = result.record
    assert np.isnan(rec.eta[:, 0]).sum() == c["rejected_no_fix"] and not np.isnan(rec.eta_true).any()
    assert g["metrics"]["run"]["completed"] is True


def test_divergence_stops_graph_and_offline_at_the_same_step(ros_domain: int, tmp_path: Path) -> None:
    out = tmp_path / "diverged"
    # the helix starts 14.9 m away from the vehicle: a 12 m bound armed at 0.5 s fires at once
    overrides = {"guards.max_position_error_m": 12.0, "guards.grace_s": 0.5, "sim.duration": 5.0,
                 "faults.pose_drop": 0.3}
    g = run_graph(ros_domain + 50, out, overrides)
    assert g["done"], g["ends"]
    result = offline(g["setup"])
    assert not result.completed and result.stop_reason.startswith("divergence: position error")
    assert "guards.max_position_error_m = 12 m at t = 0.500 s" in result.stop_reason
    k = len(result.record) - 1
    assert k == 50 and np.isnan(result.record.tau[k]).all()  # step k recorded, its wrench never computed
    ends = g["ends"]
    assert ends["uuv_controller"] == ("stopped", result.stop_reason)
    assert ends["uuv_plant"][0] == "stopped" and ends["uuv_plant"][1].endswith(result.stop_reason)
    assert ends["uuv_observer"][0] == ends["uuv_reference"][0] == "ended"
    # the reason reaches run.yaml and metrics.json word for word; the bag is closed with every step done
    assert g["metrics"]["run"]["completed"] is False
    assert g["metrics"]["run"]["stop_reason"] == result.stop_reason
    assert g["run_yaml"]["run"]["stop_reason"] == result.stop_reason
    assert json.loads((out / "metrics.json").read_text())["run"]["stop_reason"] == result.stop_reason
    assert bag_counts(out) == {**dict.fromkeys(rc.LOOP_TOPICS, k + 1), rc.WRENCH: k}
    assert_same_record(out, result.record)


def test_pitch_guard_stops_the_graph_cleanly(ros_domain: int, tmp_path: Path) -> None:
    out = tmp_path / "pitch"
    g = run_graph(ros_domain + 51, out, {"limits.pitch_guard_deg": 0.5, "sim.duration": 5.0})
    assert g["done"], g["ends"]
    result = offline(g["setup"])
    assert not result.completed and "reached the guard 0.5 deg" in result.stop_reason
    k = len(result.record)
    assert 1 < k < g["setup"].n_steps
    assert g["ends"]["uuv_plant"] == ("stopped", result.stop_reason)
    assert {g["ends"][n][0] for n in ("uuv_observer", "uuv_controller", "uuv_reference")} == {"ended"}
    assert g["metrics"]["run"]["stop_reason"] == result.stop_reason
    assert bag_counts(out) == dict.fromkeys(rc.LOOP_TOPICS, k)  # the last step, whose wrench tipped it, too
    assert_same_record(out, result.record)


def test_non_finite_wrench_is_rejected_and_never_integrated(ros_context: object, tmp_path: Path) -> None:
    """A NaN wrench for step 0 is counted and not used; the valid one that follows is integrated."""
    from rclpy.node import Node

    from uuv_common.lockstep import make_executor
    from uuv_plant.node import PlantNode
    from uuv_plant.plant import step
    from uuv_sim.ros_params import load_setup, node_parameters, write_params

    setup = load_setup(SCENARIO, {"sim.duration": 1.0})
    params = write_params(tmp_path / "p.yaml", node_parameters(setup, recorder=False))
    plant = PlantNode(context=ros_context, cli_args=["--ros-args", "--params-file", str(params),
                                                     "-p", "wait_for_peers:=false"])
    probe = Node("probe_wrench", context=ros_context)
    poses: list[bytes] = []
    probe.create_subscription(rc.message_class(rc.TOPIC_TYPES[rc.MEASURED_POSE]), rc.MEASURED_POSE, poses.append,
                              rc.loop_qos(), raw=True)
    wrench = probe.create_publisher(rc.message_class(rc.TOPIC_TYPES[rc.WRENCH]), rc.WRENCH, rc.loop_qos())
    ex = make_executor("events", ros_context)
    ex.add_node(plant)
    ex.add_node(probe)
    try:
        assert spin_until(ex, lambda: wrench.get_subscription_count() >= 1 and len(poses) >= 1, 10.0)
        x0 = plant.x.copy()
        wrench.publish(rc.encode_wrench(0, [float("nan"), 0.0, 0.0], [0.0, 0.0, 0.0]))
        assert spin_until(ex, lambda: plant.inbox.rejected_total >= 1, 10.0)
        assert plant.inbox.step == 0 and np.array_equal(plant.x, x0)  # not integrated
        wrench.publish(rc.encode_wrench(0, [100.0, 0.0, 0.0], [0.0, 1.0, -1.0]))
        assert spin_until(ex, lambda: len(poses) >= 2, 10.0)
        assert dict(plant.inbox.rejected) == {(rc.WRENCH, "non-finite"): 1}
        want = step(x0, np.array([100.0, 1.0, -1.0]), 0.0, setup.dt, setup.plant)
        np.testing.assert_array_equal(plant.x, want)
        assert rc.stamp_ns(poses[1]) == setup.dt_ns
    finally:
        ex.shutdown()
        plant.destroy_node()
        probe.destroy_node()
