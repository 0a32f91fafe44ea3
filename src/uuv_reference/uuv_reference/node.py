"""The reference node: on /clock of step k it publishes the reference state of eqs. (10), (14) at t_k."""

from __future__ import annotations

from typing import Any

from rclpy.parameter import Parameter

from uuv_common import ros_conversions as rc
from uuv_common.lockstep import LockstepError, LockstepNode, describe, run
from uuv_reference.reference import reference_state
from uuv_reference.trajectory_text import trajectory_from_text

__all__ = ["ReferenceNode", "main"]


class ReferenceNode(LockstepNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("uuv_reference", inputs=[rc.CLOCK], **kwargs)
        axes = {}
        for a in "xyz":
            axes[a] = self.required(f"trajectory.{a}", Parameter.Type.STRING, describe(
                f"p_R {a}(t) in {{n}} (m) as a sum of terms 'poly(c0, c1, ...)' (sum c_k t^k) and "
                "'sin(A, omega, phase)' (A sin(omega t + phase)), e.g. 'sin(100.0, 0.01, 0.0)'", read_only=True))
        try:
            self.trajectory = trajectory_from_text(axes["x"], axes["y"], axes["z"])
        except ValueError as err:
            raise LockstepError(f"uuv_reference: {err}") from err
        self.pub = self.loop_publisher(rc.REFERENCE)

    def waiting_for(self) -> list[str]:
        return self.inbox.missing([rc.CLOCK])

    def on_input(self, topic: str) -> None:
        while self.inbox.has(rc.CLOCK):
            k, t_ns = self.inbox.step, self.inbox.t_ns()
            try:
                r = reference_state(self.trajectory, t_ns * 1e-9)
            except ValueError as err:
                self.fail(str(err))
                return
            eta = [float(r.p[0]), float(r.p[1]), float(r.p[2]), r.theta, r.psi]
            self.publish(self.pub, rc.encode_odometry(t_ns, eta, [r.u, 0.0, 0.0], [0.0, r.q, r.r]))
            self.inbox.advance()
            if self.is_last(k):
                self.finish()
                return


def main(args: list[str] | None = None) -> int:
    return run(ReferenceNode, args)
