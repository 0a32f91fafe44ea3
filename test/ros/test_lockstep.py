"""The lockstep rules: inputs keyed by stamp, out-of-step messages rejected and counted, timeouts that name
the missing topic and its publisher, peers that must match before anything is published."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from ros_helpers import SCENARIO, spin_until

from uuv_common import ros_conversions as rc
from uuv_common.lockstep import LockstepError, StepInbox, default_wait_for_subscribers

pytestmark = pytest.mark.ros

DOMAIN_OFFSET = 2
DT = 10_000_000


# -- the inbox (pure) -------------------------------------------------------------------------------------


def test_inbox_accepts_the_expected_and_the_next_step_only() -> None:
    box = StepInbox(["/a", "/b"], dt_ns=DT)
    assert box.offer("/a", 0, b"a0") is None
    assert box.offer("/b", DT, b"b1") is None  # early input of the next step: buffered, not rejected
    assert box.offer("/a", 0, b"again") == "duplicate"
    assert box.offer("/a", 5, b"x") == "off-grid"
    assert box.offer("/a", 2 * DT, b"x") == "future"
    assert box.has("/a") and not box.has("/a", "/b")
    assert box.missing(["/a", "/b"]) == ["/b"]
    assert box.get("/a") == b"a0"
    box.advance()
    assert box.step == 1 and box.t_ns() == DT
    assert box.has("/b") and box.get("/b") == b"b1"
    assert box.offer("/a", 0, b"late") == "stale"
    assert box.offer("/a", DT, b"a1") is None
    assert box.rejected_total == 4
    assert "1 stale on /a" in box.rejection_report() and "1 future on /a" in box.rejection_report()
    with pytest.raises(ValueError, match="dt_ns"):
        StepInbox(["/a"], dt_ns=0)


def test_default_peers_follow_the_section_4_table() -> None:
    assert default_wait_for_subscribers("uuv_controller") == [
        "/uuv/wrench uuv_plant", "/uuv/wrench uuv_observer", "/uuv/wrench uuv_recorder"]
    assert "/uuv/ground_truth uuv_recorder" in default_wait_for_subscribers("uuv_plant")
    assert not any("ground_truth" in e and ("observer" in e or "controller" in e)
                   for e in default_wait_for_subscribers("uuv_plant"))
    assert default_wait_for_subscribers("uuv_reference", recorder=False) == ["/uuv/reference uuv_controller"]


# -- nodes ------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def params_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from uuv_sim.ros_params import load_setup, node_parameters, write_params

    setup = load_setup(SCENARIO, {"sim.duration": 1.0})
    return write_params(tmp_path_factory.mktemp("lockstep") / "params.yaml", node_parameters(setup, recorder=False))


def _args(params: Path, **extra: object) -> list[str]:
    out = ["--ros-args", "--params-file", str(params)]
    for k, v in extra.items():
        out += ["-p", f"{k}:={v}"]
    return out


def test_reference_rejects_and_counts_out_of_step_clock_messages(ros_context: object, params_file: Path) -> None:
    from rclpy.node import Node

    from uuv_common.lockstep import make_executor
    from uuv_reference.node import ReferenceNode

    ref = ReferenceNode(context=ros_context, cli_args=_args(params_file, wait_for_peers="false"))
    probe = Node("probe", context=ros_context)
    got: list[bytes] = []
    probe.create_subscription(rc.message_class(rc.TOPIC_TYPES[rc.REFERENCE]), rc.REFERENCE, got.append,
                              rc.loop_qos(), raw=True)
    clock = probe.create_publisher(rc.message_class(rc.TOPIC_TYPES[rc.CLOCK]), rc.CLOCK, rc.loop_qos())
    ex = make_executor("events", ros_context)
    ex.add_node(ref)
    ex.add_node(probe)
    assert spin_until(ex, lambda: clock.get_subscription_count() >= 2, 10.0)  # ref's /clock + its TimeSource
    for t_ns in (0, 0, 3, 5 * DT, DT):  # step 0, step 0 again (stale: consumed), off-grid, far future, step 1
        clock.publish(rc.encode_clock(t_ns))
    assert spin_until(ex, lambda: len(got) >= 2 and ref.inbox.rejected_total >= 3, 10.0)
    time.sleep(0.1)
    ex.spin_once(timeout_sec=0.1)
    assert [rc.stamp_ns(m) for m in got] == [0, DT]
    assert dict(ref.inbox.rejected) == {(rc.CLOCK, "stale"): 1, (rc.CLOCK, "off-grid"): 1,
                                        (rc.CLOCK, "future"): 1}
    ex.shutdown()
    ref.destroy_node()
    probe.destroy_node()


def test_missing_input_times_out_naming_topic_and_publisher(ros_context: object, params_file: Path) -> None:
    """Plant and observer without a controller: both wait for /uuv/wrench; the observer reports it waits, the
    plant (the run owner) ends the run naming the topic, its publisher and that it sent no report, and the
    observer ends on the plant's announcement."""
    from uuv_common.lockstep import make_executor
    from uuv_observer.node import ObserverNode
    from uuv_plant.node import PlantNode

    kw = {"wait_for_peers": "false", "step_timeout_s": 0.5}
    obs = ObserverNode(context=ros_context, cli_args=_args(params_file, **kw))
    plant = PlantNode(context=ros_context, cli_args=_args(params_file, **kw))
    ex = make_executor("events", ros_context)
    ex.add_node(obs)
    ex.add_node(plant)
    assert spin_until(ex, lambda: obs.done.done() and plant.done.done(), 20.0)
    assert isinstance(plant.error, LockstepError) and plant.end_event == "failed"
    assert obs.error is None and obs.end_event == "ended"
    for text in (str(plant.error), obs.end_reason):
        assert "no /uuv/wrench (published by uuv_controller) for step 0 (t = 0.000000000 s)" in text
        assert "step_timeout_s = 0.5 s" in text
        assert "uuv_controller sent no report" in text
    assert obs.end_reason.startswith("the run was ended by uuv_plant (failed)")
    ex.shutdown()
    obs.destroy_node()
    plant.destroy_node()


def test_plant_waits_for_its_subscribers_and_names_the_missing_ones(ros_context: object, params_file: Path) -> None:
    from rclpy.node import Node

    from uuv_common.lockstep import make_executor
    from uuv_plant.node import PlantNode

    plant = PlantNode(context=ros_context, cli_args=_args(params_file, startup_timeout_s=1.0))
    probe = Node("probe2", context=ros_context)
    seen: list[bytes] = []
    probe.create_subscription(rc.message_class(rc.TOPIC_TYPES[rc.MEASURED_POSE]), rc.MEASURED_POSE, seen.append,
                              rc.loop_qos(), raw=True)
    ex = make_executor("events", ros_context)
    ex.add_node(plant)
    ex.add_node(probe)
    assert spin_until(ex, plant.done.done, 20.0)
    text = str(plant.error)
    assert "peers did not match within startup_timeout_s = 1 s" in text
    assert "/uuv/measured_pose: waiting for subscriber(s) uuv_controller, uuv_observer" in text
    assert "/uuv/wrench: waiting for publisher(s) uuv_controller" in text
    assert seen == []  # nothing was published before the peers matched
    ex.shutdown()
    plant.destroy_node()
    probe.destroy_node()


def test_node_without_parameters_names_what_is_missing(ros_context: object) -> None:
    from uuv_controller.node import ControllerNode

    with pytest.raises(LockstepError, match=r"parameter 'dt_ns' is not set .*--params-file"):
        ControllerNode(context=ros_context)


def test_params_file_gives_the_nodes_exactly_the_offline_parameters(ros_context: object, params_file: Path) -> None:
    from uuv_controller.node import ControllerNode
    from uuv_observer.node import ObserverNode
    from uuv_plant.node import PlantNode
    from uuv_reference.node import ReferenceNode
    from uuv_sim.ros_params import load_setup

    setup = load_setup(SCENARIO, {"sim.duration": 1.0})
    plant = PlantNode(context=ros_context, cli_args=_args(params_file))
    obs = ObserverNode(context=ros_context, cli_args=_args(params_file))
    ctl = ControllerNode(context=ros_context, cli_args=_args(params_file))
    ref = ReferenceNode(context=ros_context, cli_args=_args(params_file))
    try:
        assert plant.params.vehicle == setup.plant.vehicle != setup.nominal  # the TRUE, perturbed plant
        np.testing.assert_array_equal(plant.params.current_n, setup.plant.current_n)
        assert plant.params.pitch_guard == setup.plant.pitch_guard
        np.testing.assert_array_equal(plant.x, setup.x0)
        assert obs.params.vehicle == ctl.params.vehicle == setup.nominal  # NOMINAL for observer and controller
        for name in ("gamma1", "eps0", "eps1", "T0"):
            np.testing.assert_array_equal(getattr(obs.params, name), getattr(setup.observer, name))
        for name in ("kx", "ktheta", "kpsi", "A", "B", "D", "lam", "alpha", "eta_reach", "bound"):
            np.testing.assert_array_equal(getattr(ctl.params, name), getattr(setup.controller, name))
        assert ref.trajectory == setup.trajectory
        assert plant.dt_ns == setup.dt_ns and plant.dt == setup.dt and plant.n_steps == setup.n_steps
        assert plant.get_parameter("use_sim_time").value is True
        desc = plant.describe_parameter("vehicle.m11")
        assert desc.read_only and desc.description and desc.floating_point_range
    finally:
        for n in (plant, obs, ctl, ref):
            n.destroy_node()


def test_trajectory_text_round_trip() -> None:
    from uuv_reference.trajectory import Axis, Polynomial, Sinusoid, Trajectory, helix
    from uuv_reference.trajectory_text import axis_from_text, trajectory_from_text, trajectory_to_text

    for traj in (helix(), Trajectory(Axis((Polynomial((0.1, 1 / 3, -2e-7)), Sinusoid(np.pi, 0.1, 1e-300))),
                                     Axis((Sinusoid(1.0, 2.0, 3.0),)), Axis((Polynomial((5.0,)),)))):
        assert trajectory_from_text(*trajectory_to_text(traj)) == traj
    with pytest.raises(ValueError, match="sin takes"):
        axis_from_text("sin(1, 2)")
    with pytest.raises(ValueError, match="cannot read a term"):
        axis_from_text("cos(1, 2, 3)")
    with pytest.raises(ValueError, match="empty"):
        axis_from_text("")


def test_model_and_gains_are_read_only_and_timeouts_live(ros_context: object, params_file: Path) -> None:
    from rclpy.parameter import Parameter

    from uuv_controller.node import ControllerNode

    ctl = ControllerNode(context=ros_context, cli_args=_args(params_file))
    try:
        for name, value in (("kx", 1.0), ("vehicle.m11", 1.0), ("dt_ns", 5), ("A", [0.0, 0.0, 0.0])):
            assert not ctl.set_parameters([Parameter(name, value=value)])[0].successful, name
        assert ctl.set_parameters([Parameter("step_timeout_s", value=2.5)])[0].successful
        assert ctl.step_timeout == 2.5
        assert not ctl.set_parameters([Parameter("step_timeout_s", value=-1.0)])[0].successful  # range
        assert ctl.step_timeout == 2.5
    finally:
        ctl.destroy_node()


def test_a_node_rejects_a_bad_params_file_with_exit_code_2(tmp_path: Path, params_file: Path) -> None:
    """A params file that does not parse (its line is named) or a value out of range: the node never starts."""
    import os
    import subprocess
    import sys

    from ros_helpers import domain_id

    broken = tmp_path / "broken.yaml"
    broken.write_text("uuv_observer:\n  ros__parameters:\n    dt_ns: [1\n    n_steps: 2\n")
    zero = tmp_path / "zero.yaml"
    zero.write_text(params_file.read_text().replace("gamma1: [8.0,", "gamma1: [0.0,"))
    assert zero.read_text() != params_file.read_text()
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id(DOMAIN_OFFSET + 30))}
    for path, fragments in ((broken, ["cannot start", "line 3"]), (zero, ["parameters rejected", "'gamma1'"])):
        proc = subprocess.run([sys.executable, "-m", "uuv_observer", "--ros-args", "--params-file", str(path)],
                              capture_output=True, text=True, timeout=60, env=env, check=False)
        assert proc.returncode == 2, proc.stderr
        for fragment in fragments:
            assert fragment in proc.stderr, (fragment, proc.stderr)
