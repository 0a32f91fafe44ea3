"""The plant node: publishes /clock, the measured pose and ground truth of step k, integrates on the wrench.

Lockstep (design section 4): once every expected subscriber is matched it publishes step 0; whenever the
wrench of step k arrives it integrates the true (perturbed) vehicle over [t_k, t_k+1) with it held and
publishes step k+1. The numbers are those of :func:`uuv_sim.simulate.simulate`.

With ``faults.*`` set, the measured pose goes through :class:`uuv_common.faults.MeasurementChannel` (the
offline runner's very channel): each step publishes exactly the messages it returns. A non-finite wrench is
rejected and counted, never integrated (the step then waits for a valid one, and the watchdog names it).
The pitch guard stops the run (exit code 3), announced on /uuv/status so that every node ends cleanly.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rclpy.parameter import Parameter

from uuv_common import ros_conversions as rc
from uuv_common.errors import SimulationError
from uuv_common.faults import FaultParams, MeasurementChannel
from uuv_common.lockstep import LockstepError, LockstepNode, describe, run
from uuv_plant.plant import PlantParams, step

__all__ = ["PlantNode", "main"]


class PlantNode(LockstepNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("uuv_plant", inputs=[rc.WRENCH], wait_for_publishers=["/uuv/wrench uuv_controller"],
                         **kwargs)
        self.params = PlantParams(
            vehicle=self.vehicle("true (perturbed)"),
            current_n=self.vector("current_n", 3, "Ocean current nu^n_c in {n} (m/s), eq. (52)", lo=-20, hi=20),
            pitch_guard=self.required("pitch_guard", Parameter.Type.DOUBLE, describe(
                "Stop the run when |pitch| reaches this (rad); T(Theta) of eq. (3) is singular at pi/2",
                read_only=True, lo=1e-12, hi=1.5707963267948966)),
        )
        self.method = self.param("integrator", "rk4", describe("Plant integrator: rk4 or euler", read_only=True))
        self.substeps = self.param("substeps", 1, describe("Integrator substeps per step", read_only=True,
                                                           lo=1, hi=1000, integer=True))
        if self.method not in ("rk4", "euler"):
            raise LockstepError(f"uuv_plant: integrator {self.method!r}: expected 'rk4' or 'euler'")
        eta0 = self.vector("initial.eta", 5, "Initial pose [x, y, z, theta, psi] (m, rad)")
        nu0 = self.vector("initial.nu", 5, "Initial body velocity [u, v, w, q, r] (m/s, rad/s)")
        self.x = np.concatenate([eta0, nu0])
        self.channel = self._channel()
        self.pub_clock = self.loop_publisher(rc.CLOCK)
        self.pub_pose = self.loop_publisher(rc.MEASURED_POSE)
        self.pub_truth = self.loop_publisher(rc.GROUND_TRUTH)

    def _channel(self) -> MeasurementChannel | None:
        """The measurement channel of ``faults.*`` (None when no fault is configured)."""
        text = "Measured-pose fault injection (uuv_common.faults; written by uuv_sim.ros_params from the scenario)"
        get = self.param
        values = {
            "seed": get("faults.seed", 0, describe(f"{text}: generator seed", read_only=True, lo=0, integer=True)),
            "pose_drop": get("faults.pose_drop", 0.0, describe(f"{text}: no-fix fraction", read_only=True,
                                                               lo=0.0, hi=1.0)),
            "pose_delay": get("faults.pose_delay", 0.0, describe(f"{text}: delayed fraction", read_only=True,
                                                                 lo=0.0, hi=1.0)),
            "delay_steps": get("faults.delay_steps", 10, describe(f"{text}: delay in steps", read_only=True,
                                                                  lo=1, integer=True)),
            "pose_duplicate": get("faults.pose_duplicate", 0.0, describe(f"{text}: duplicated fraction",
                                                                         read_only=True, lo=0.0, hi=1.0)),
            "noise_std": np.array(get("faults.noise_std", [0.0] * 5, describe(
                f"{text}: noise std of x, y, z (m), theta, psi (rad)", read_only=True)), dtype=np.float64),
            "start_step": get("faults.start_step", 0, describe(f"{text}: first faultable step", read_only=True,
                                                               lo=0, integer=True)),
        }
        try:
            params = FaultParams(**values)
        except ValueError as err:
            raise LockstepError(f"uuv_plant: {err}") from err
        return MeasurementChannel(params, n_steps=self.n_steps) if params.enabled else None

    def update_counters(self) -> None:
        if self.channel is not None:  # what the channel injected, named as the offline runner names it
            for name, n in self.channel.counts.items():
                self.counters[f"pose_{name}"] = int(n)

    def on_peers_matched(self) -> None:
        self.progress()
        self._publish_step()

    def _publish_step(self) -> None:
        t_ns, x = self.inbox.t_ns(), self.x
        self.publish(self.pub_clock, rc.encode_clock(t_ns))
        if self.channel is None:
            self.publish(self.pub_pose, rc.encode_pose(t_ns, x[:5]))
        else:
            for m in self.channel.emit(self.inbox.step, x[:5]):
                self.publish(self.pub_pose, rc.encode_pose(m.step * self.dt_ns, m.eta))
        self.publish(self.pub_truth, rc.encode_odometry(t_ns, x[:5], x[5:8], np.array([0.0, x[8], x[9]])))

    def waiting_for(self) -> list[str]:
        return self.inbox.missing([rc.WRENCH])

    def on_input(self, topic: str) -> None:
        while self.inbox.has(rc.WRENCH):
            w = rc.decode_wrench(self.inbox.get(rc.WRENCH))
            tau = np.array([w.force[0], w.torque[1], w.torque[2]])
            k = self.inbox.step
            if not np.all(np.isfinite(tau)):
                self.inbox.discard(rc.WRENCH, "non-finite")
                self.get_logger().error(f"rejected a non-finite {rc.WRENCH} {tau.tolist()} for step {k}: never "
                                        "integrated; waiting for a valid one")
                return
            try:
                self.x = step(self.x, tau, self.inbox.t_ns() * 1e-9, self.dt, self.params,
                              method=self.method, substeps=self.substeps)
            except SimulationError as err:
                self.stop(str(err))
                return
            self.inbox.advance()
            if self.is_last(k):
                self.finish()
                return
            self._publish_step()


def main(args: list[str] | None = None) -> int:
    return run(PlantNode, args)
