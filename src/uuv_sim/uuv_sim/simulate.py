"""The closed loop in one process: plant, reference, observer and controller composed step by step.

The step order is the lockstep contract of design section 4, so the ROS graph reproduces these numbers:
at step k (time t_k) the plant outputs eta_k; the reference gives r_k; the observer outputs its state
(eta_hat_k, nu_hat_k) and injection f_k; the controller computes tau_k; then plant, observer and controller
advance over [t_k, t_k+1) with tau_k (and, for the observer, eta_k) held.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uuv_common.errors import SimulationError
from uuv_common.frames import through_quaternion
from uuv_controller import controller as ctl
from uuv_observer import observer as obs
from uuv_plant import plant
from uuv_reference.reference import reference_state
from uuv_sim.record import RunRecord
from uuv_sim.setup_run import RunSetup

__all__ = ["SimResult", "measured", "simulate"]


def measured(x: np.ndarray) -> np.ndarray:
    """The pose the plant publishes: eta of the state, its attitude carried through a quaternion.

    Broadcasts over leading axes (a batch of runs, uuv_sim.batch)."""
    eta = x[..., :5].copy()
    eta[..., 3], eta[..., 4] = through_quaternion(eta[..., 3], eta[..., 4])
    return eta


@dataclass
class SimResult:
    record: RunRecord
    completed: bool
    stop_reason: str


def simulate(
    setup: RunSetup, *, n_steps: int | None = None, progress: Callable[[int], None] | None = None
) -> SimResult:
    """Run the closed loop for ``n_steps`` (default: the scenario's duration) and return the record."""
    n = setup.n_steps if n_steps is None else n_steps
    sc = setup.scenario.sim
    rec = RunRecord.empty(n)
    x = setup.x0.copy()
    o0 = setup.scenario.observer
    x_o = obs.initial_state(measured(x), nu_hat0=np.array(o0.nu_hat0), gamma2_hat0=np.array(o0.gamma2_hat0))
    x_c = ctl.initial_state()
    dt = setup.dt
    stop_reason = ""
    k = 0
    try:
        for k in range(n):
            t_ns = k * setup.dt_ns
            t = t_ns * 1e-9
            eta = measured(x)
            ref = reference_state(setup.trajectory, t).as_array()
            ref[3:5] = through_quaternion(ref[3], ref[4])
            eta_hat, nu_hat, f = obs.outputs(x_o, eta)
            out = ctl.control(x_c, eta, nu_hat, f, ref, setup.controller)
            rec.t_ns[k] = t_ns
            rec.eta[k] = eta
            rec.eta_true[k] = eta  # ground truth carries the same quaternion-encoded attitude
            rec.nu_true[k] = x[5:]
            rec.ref[k] = ref
            rec.eta_hat[k] = eta_hat
            rec.nu_hat[k] = nu_hat
            rec.f[k] = f
            rec.tau[k] = out.tau
            x = plant.step(x, out.tau, t, dt, setup.plant, method=sc.integrator, substeps=sc.substeps)
            x_o = obs.step(x_o, eta, out.tau, t, dt, setup.observer, method=sc.observer_integrator,
                           substeps=sc.observer_substeps)
            x_c = ctl.step(x_c, out.x_c_dot, dt)
            if progress is not None:
                progress(k)
        k = n
    except SimulationError as err:
        stop_reason = str(err)
        k += 1
    return SimResult(record=rec.truncated(k) if k < n else rec, completed=not stop_reason, stop_reason=stop_reason)
