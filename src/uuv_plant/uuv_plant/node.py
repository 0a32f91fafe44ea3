"""The plant node: publishes /clock, the measured pose and ground truth of step k, integrates on the wrench.

Lockstep (design section 4): once every expected subscriber is matched it publishes step 0; whenever the
wrench of step k arrives it integrates the true (perturbed) vehicle over [t_k, t_k+1) with it held and
publishes step k+1. The numbers are those of :func:`uuv_sim.simulate.simulate`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rclpy.parameter import Parameter

from uuv_common import ros_conversions as rc
from uuv_common.errors import SimulationError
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
                read_only=True, lo=0.01, hi=1.5707963267948966)),
        )
        self.method = self.param("integrator", "rk4", describe("Plant integrator: rk4 or euler", read_only=True))
        self.substeps = self.param("substeps", 1, describe("Integrator substeps per step", read_only=True,
                                                           lo=1, hi=1000, integer=True))
        if self.method not in ("rk4", "euler"):
            raise LockstepError(f"uuv_plant: integrator {self.method!r}: expected 'rk4' or 'euler'")
        eta0 = self.vector("initial.eta", 5, "Initial pose [x, y, z, theta, psi] (m, rad)")
        nu0 = self.vector("initial.nu", 5, "Initial body velocity [u, v, w, q, r] (m/s, rad/s)")
        self.x = np.concatenate([eta0, nu0])
        self.pub_clock = self.loop_publisher(rc.CLOCK)
        self.pub_pose = self.loop_publisher(rc.MEASURED_POSE)
        self.pub_truth = self.loop_publisher(rc.GROUND_TRUTH)

    def on_peers_matched(self) -> None:
        self.progress()
        self._publish_step()

    def _publish_step(self) -> None:
        t_ns, x = self.inbox.t_ns(), self.x
        self.publish(self.pub_clock, rc.encode_clock(t_ns))
        self.publish(self.pub_pose, rc.encode_pose(t_ns, x[:5]))
        self.publish(self.pub_truth, rc.encode_odometry(t_ns, x[:5], x[5:8], np.array([0.0, x[8], x[9]])))

    def waiting_for(self) -> list[str]:
        return self.inbox.missing([rc.WRENCH])

    def on_input(self, topic: str) -> None:
        while self.inbox.has(rc.WRENCH):
            w = rc.decode_wrench(self.inbox.get(rc.WRENCH))
            tau = np.array([w.force[0], w.torque[1], w.torque[2]])
            k = self.inbox.step
            try:
                self.x = step(self.x, tau, self.inbox.t_ns() * 1e-9, self.dt, self.params,
                              method=self.method, substeps=self.substeps)
            except SimulationError as err:
                self.fail(str(err))
                return
            self.inbox.advance()
            if self.is_last(k):
                self.finish()
                return
            self._publish_step()


def main(args: list[str] | None = None) -> int:
    return run(PlantNode, args)
