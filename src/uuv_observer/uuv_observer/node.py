"""The observer node: the sliding-mode observer (28)-(29) on the measured pose and the applied wrench.

Step k: on the measured pose eta_k it publishes (eta_hat_k, nu_hat_k) and the injection f_k; on the
wrench tau_k it integrates over [t_k, t_k+1) with eta_k and tau_k held. Its state starts from the first
measured pose. It never subscribes to /uuv/ground_truth: the pose is its only measurement.

A pose with a NaN or infinite component (a no-fix: the sensor's "no measurement this step", e.g. a dropped
or delayed message) is rejected and counted, never integrated: the step's outputs use the estimate's own
pose and the observer predicts without correction (:func:`uuv_observer.observer.predict`). A pose stamped
out of step (late, duplicate) is rejected by the inbox. A non-finite wrench is rejected and counted, and
the step waits for a valid one.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from uuv_common import ros_conversions as rc
from uuv_common.frames import WORLD_FRAME
from uuv_common.lockstep import LockstepError, LockstepNode, describe, run
from uuv_observer.observer import ObserverParams, initial_state, outputs, predict, step

__all__ = ["ObserverNode", "main"]


class ObserverNode(LockstepNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("uuv_observer", inputs=[rc.MEASURED_POSE, rc.WRENCH], **kwargs)
        self.params = ObserverParams(
            vehicle=self.vehicle("nominal"),
            gamma1=self.vector("gamma1", 5, "Sliding gains gamma1 of (28), per DOF (> 0)", lo=1e-300),
            eps0=self.vector("eps0", 5, "Adaptive-law leakage eps0 of (28) (> 0)", lo=1e-300),
            eps1=self.vector("eps1", 5, "Adaptive-law gain eps1 of (28) (> 0)", lo=1e-300),
            T0=self.vector("T0", 5, "Low-pass time constant T0 (s) of the equivalent injection", lo=1e-9),
        )
        self.nu_hat0 = self.vector("nu_hat0", 5, "Initial velocity estimate nu_hat(0)")
        self.gamma2_hat0 = self.vector("gamma2_hat0", 5, "Initial adaptive gains gamma2_hat(0)", lo=0.0)
        self.method = self.param("integrator", "rk4", describe("Observer integrator: rk4 or euler", read_only=True))
        self.substeps = self.param("substeps", 1, describe("Integrator substeps per step", read_only=True,
                                                           lo=1, hi=1000, integer=True))
        if self.method not in ("rk4", "euler"):
            raise LockstepError(f"uuv_observer: integrator {self.method!r}: expected 'rk4' or 'euler'")
        self.x_o: NDArray[np.float64] | None = None
        self.have_pose = False  # the expected step's pose is in and its outputs are published
        self.eta: NDArray[np.float64] | None = None  # that pose, None for a no-fix
        self.pub_estimate = self.loop_publisher(rc.ESTIMATE)
        self.pub_injection = self.loop_publisher(rc.INJECTION)

    def waiting_for(self) -> list[str]:
        return self.inbox.missing([rc.WRENCH] if self.have_pose else [rc.MEASURED_POSE])

    def on_input(self, topic: str) -> None:
        while True:
            if not self.have_pose:
                if not self.inbox.has(rc.MEASURED_POSE):
                    return
                t_ns, frame, eta = rc.decode_pose(self.inbox.get(rc.MEASURED_POSE))
                if frame != WORLD_FRAME:
                    self.fail(f"{rc.MEASURED_POSE} is in frame {frame!r}; expected {WORLD_FRAME!r} (NED)")
                    return
                fix: NDArray[np.float64] | None = eta
                if not np.all(np.isfinite(eta)):
                    self.inbox.count(rc.MEASURED_POSE, "no-fix")
                    fix = None
                if self.x_o is None:
                    if fix is None:
                        self.fail(f"no pose fix at step {self.inbox.step}: the observer starts from the first fix")
                        return
                    self.x_o = initial_state(fix, nu_hat0=self.nu_hat0, gamma2_hat0=self.gamma2_hat0)
                eta_hat, nu_hat, f = outputs(self.x_o, fix)
                self.publish(self.pub_estimate,
                             rc.encode_odometry(t_ns, eta_hat, nu_hat[:3], [0.0, nu_hat[3], nu_hat[4]]))
                self.publish(self.pub_injection, rc.encode_wrench(t_ns, f[:3], [0.0, f[3], f[4]]))
                self.eta, self.have_pose = fix, True
                if self.is_last(self.inbox.step):
                    self.inbox.advance()
                    self.finish()
                    return
            if not self.inbox.has(rc.WRENCH):
                return
            w = rc.decode_wrench(self.inbox.get(rc.WRENCH))
            tau = np.array([w.force[0], w.torque[1], w.torque[2]])
            if not np.all(np.isfinite(tau)):
                self.inbox.discard(rc.WRENCH, "non-finite")
                return
            assert self.x_o is not None
            t = self.inbox.t_ns() * 1e-9
            if self.eta is None:
                self.x_o = predict(self.x_o, tau, t, self.dt, self.params, method=self.method, substeps=self.substeps)
            else:
                self.x_o = step(self.x_o, self.eta, tau, t, self.dt, self.params, method=self.method,
                                substeps=self.substeps)
            self.eta, self.have_pose = None, False
            self.inbox.advance()


def main(args: list[str] | None = None) -> int:
    return run(ObserverNode, args)
