"""The controller node: once the pose, reference, estimate and injection of step k are in, it publishes
the wrench tau_k of (44) and advances its filter and integral states by one step.

It never subscribes to /uuv/ground_truth: it sees the vehicle through the measured pose and the observer.

A no-fix pose (NaN or infinite) is rejected and counted; the step then uses the estimate's pose eta_hat.
A non-finite reference, estimate or injection is rejected and counted, and the step waits for a valid one.
The divergence detector (``guards.*``, :class:`uuv_controller.controller.DivergenceGuard`) is checked on the
pose used before tau is computed: when it fires, no wrench goes out for that step and the run is stopped
(exit code 3, announced on /uuv/status so that every node ends and the recorder closes the bag).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uuv_common import ros_conversions as rc
from uuv_common.frames import WORLD_FRAME
from uuv_common.lockstep import LockstepNode, describe, run
from uuv_controller.controller import ControllerParams, DivergenceGuard, control, initial_state, step

__all__ = ["ControllerNode", "main"]

INPUTS = [rc.MEASURED_POSE, rc.REFERENCE, rc.ESTIMATE, rc.INJECTION]


class ControllerNode(LockstepNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("uuv_controller", inputs=INPUTS, **kwargs)
        self.params = ControllerParams(
            vehicle=self.vehicle("nominal"),
            kx=self.scalar("kx", "Surge virtual-law gain k_x of (32)", lo=1e-12),
            ktheta=self.scalar("ktheta", "Pitch virtual-law gain k_theta of (32)", lo=1e-12),
            kpsi=self.scalar("kpsi", "Yaw virtual-law gain k_psi of (32)", lo=1e-12),
            A=self.vector("A", 3, "Shunting-filter decay A of (35), (u, q, r)", lo=0.0),
            B=self.vector("B", 3, "Shunting-filter upper bound B of (35), (u, q, r) (> 0)", lo=1e-300),
            D=self.vector("D", 3, "Shunting-filter lower bound D of (35), (u, q, r) (> 0)", lo=1e-300),
            lam=self.vector("lambda", 3, "Integral sliding-surface gains lambda of (39), (u, q, r)", lo=1e-12),
            alpha=self.vector("alpha", 3, "Exponents alpha of sig^alpha in (39), (u, q, r)", lo=1e-12),
            eta_reach=self.vector("eta", 3, "Reaching gains eta of (43), (u, q, r)", lo=1e-12),
            bound=self.scalar("uncertainty_bound", "Relative parameter uncertainty bound of (43)", lo=0.0, hi=0.999),
        )
        bound = float(self.param("guards.max_position_error_m", 0.0, describe(
            "Divergence detector: stop the run when |p - p_R| exceeds this (m); 0 disables it", read_only=True,
            lo=0.0, hi=1e12)))
        grace = float(self.param("guards.grace_s", 0.0, describe(
            "Divergence detector: armed from this sim time on (s)", read_only=True, lo=0.0, hi=1e12)))
        self.guard = DivergenceGuard(bound, grace) if bound > 0 else None
        self.x_c = initial_state()
        self.pub = self.loop_publisher(rc.WRENCH)

    def waiting_for(self) -> list[str]:
        return self.inbox.missing(INPUTS)

    def on_input(self, topic: str) -> None:
        while self.inbox.has(*INPUTS):
            k = self.inbox.step
            t_ns, frame, eta = rc.decode_pose(self.inbox.get(rc.MEASURED_POSE))
            if frame != WORLD_FRAME:
                self.fail(f"{rc.MEASURED_POSE} is in frame {frame!r}; expected {WORLD_FRAME!r} (NED)")
                return
            r = rc.decode_odometry(self.inbox.get(rc.REFERENCE))
            ref = np.array([*r.eta, r.linear[0], r.angular[1], r.angular[2]])
            est = rc.decode_odometry(self.inbox.get(rc.ESTIMATE))
            nu_hat = est.nu
            w = rc.decode_wrench(self.inbox.get(rc.INJECTION))
            f = np.array([w.force[0], w.force[1], w.force[2], w.torque[1], w.torque[2]])
            bad = [name for name, v in ((rc.REFERENCE, ref), (rc.ESTIMATE, np.concatenate([est.eta, nu_hat])),
                                        (rc.INJECTION, f)) if not np.all(np.isfinite(v))]
            if bad:
                for name in bad:
                    self.inbox.discard(name, "non-finite")
                self.get_logger().error(f"rejected non-finite {', '.join(bad)} for step {k}: waiting for valid ones")
                return
            if not np.all(np.isfinite(eta)):  # no fix this step: the estimate's pose stands in
                self.inbox.count(rc.MEASURED_POSE, "no-fix")
                eta = est.eta
            if self.guard is not None:
                reason = self.guard.check(eta, ref, t_ns * 1e-9)
                if reason:
                    self.stop(reason)
                    return
            out = control(self.x_c, eta, nu_hat, f, ref, self.params)
            tau = out.tau
            self.publish(self.pub, rc.encode_wrench(t_ns, [tau[0], 0.0, 0.0], [0.0, tau[1], tau[2]]))
            self.x_c = step(self.x_c, out.x_c_dot, self.dt)
            self.inbox.advance()
            if self.is_last(k):
                self.finish()
                return


def main(args: list[str] | None = None) -> int:
    return run(ControllerNode, args)
