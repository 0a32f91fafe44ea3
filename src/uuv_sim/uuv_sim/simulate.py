"""The closed loop in one process: plant, reference, observer and controller composed step by step.

The step order is the lockstep contract of design section 4, so the ROS graph reproduces these numbers:
at step k (time t_k) the plant outputs eta_k; the reference gives r_k; the observer outputs its state
(eta_hat_k, nu_hat_k) and injection f_k; the controller computes tau_k; then plant, observer and controller
advance over [t_k, t_k+1) with tau_k (and, for the observer, eta_k) held.

Faults and guards (the same rules as the nodes'): with ``faults`` configured, the pose of step k is what
:class:`uuv_common.faults.MeasurementChannel` publishes and :func:`uuv_common.faults.receive` accepts; a
no-fix step is recorded with a NaN pose, the observer predicts without correction
(:func:`uuv_observer.observer.predict`) and the controller uses the estimate's pose (through the
quaternion of /uuv/estimate, as the controller node receives it). The divergence detector
(``guards``) is checked on the controller's pose before tau_k is computed: when it fires, step k is recorded
without a wrench and the run stops, as the graph does. A non-finite tau_k is recorded but never integrated.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uuv_common.errors import SimulationError
from uuv_common.faults import MeasurementChannel, receive
from uuv_common.frames import euler_from_quaternion, quaternion_from_euler, through_quaternion
from uuv_controller import controller as ctl
from uuv_observer import observer as obs
from uuv_plant import plant
from uuv_reference.reference import reference_state
from uuv_sim.record import RunRecord
from uuv_sim.setup_run import RunSetup, divergence_guard_of, faults_of

__all__ = ["SimResult", "carried", "measured", "simulate"]


def carried(eta: np.ndarray) -> tuple[np.ndarray, tuple[Any, Any, Any, Any]]:
    """A pose ``eta`` as a subscriber receives it (its attitude decoded from the quaternion the message
    carries), and that quaternion (x, y, z, w): floats for one pose, arrays over the leading axes of a batch."""
    q = quaternion_from_euler(eta[..., 3], eta[..., 4])
    out = eta[..., :5].copy()
    out[..., 3], out[..., 4] = euler_from_quaternion(*q)
    return out, q


def measured(x: np.ndarray) -> np.ndarray:
    """The pose the plant publishes: eta of the state, its attitude carried through a quaternion.

    Broadcasts over leading axes (a batch of runs, uuv_sim.batch)."""
    return carried(x[..., :5])[0]


@dataclass
class SimResult:
    record: RunRecord
    completed: bool
    stop_reason: str
    #: What the measurement channel injected and the consumers rejected (empty without faults): see
    #: :func:`simulate`.
    counters: dict[str, int] = field(default_factory=dict)


def simulate(
    setup: RunSetup, *, n_steps: int | None = None, progress: Callable[[int], None] | None = None
) -> SimResult:
    """Run the closed loop for ``n_steps`` (default: the scenario's duration) and return the record."""
    n = setup.n_steps if n_steps is None else n_steps
    sc = setup.scenario.sim
    rec = RunRecord.empty(n)
    x = setup.x0.copy()
    o0 = setup.scenario.observer
    x_o: np.ndarray | None = None  # initialized from the first pose the observer receives
    x_c = ctl.initial_state()
    dt = setup.dt
    fault_params = faults_of(setup.scenario)
    channel = MeasurementChannel(fault_params, n_steps=n) if fault_params is not None else None
    guard = divergence_guard_of(setup.scenario)
    rejected = {"rejected_out_of_step": 0, "rejected_no_fix": 0}
    stop_reason = ""
    k = 0
    try:
        for k in range(n):
            t_ns = k * setup.dt_ns
            t = t_ns * 1e-9
            truth, q_true = carried(x[:5])  # ground truth carries the same quaternion-encoded attitude
            eta: np.ndarray | None = truth
            q_eta = q_true
            if channel is not None:
                got = receive(k, channel.emit(k, x[:5]))
                rejected["rejected_out_of_step"] += got.out_of_step
                rejected["rejected_no_fix"] += got.no_fix
                eta, q_eta = (None, q_eta) if got.eta is None else carried(got.eta)
            ref = reference_state(setup.trajectory, t).as_array()
            ref[:5], q_ref = carried(ref[:5])
            if x_o is None:
                if eta is None:
                    raise SimulationError("no pose fix at step 0: the observer starts from the first fix")
                x_o = obs.initial_state(eta, nu_hat0=np.array(o0.nu_hat0), gamma2_hat0=np.array(o0.gamma2_hat0))
            eta_hat, nu_hat, f = obs.outputs(x_o, eta)
            if eta is None:  # the controller uses the estimate's pose, as /uuv/estimate carries it
                eta_c = eta_hat.copy()
                eta_c[3], eta_c[4] = through_quaternion(eta_c[3], eta_c[4])
            else:
                eta_c = eta
            rec.t_ns[k] = t_ns
            if eta is not None:
                rec.eta[k] = eta
                rec.q_eta[k] = q_eta  # type: ignore[index]
            rec.eta_true[k] = truth
            rec.q_true[k] = q_true  # type: ignore[index]
            rec.q_ref[k] = q_ref  # type: ignore[index]
            rec.nu_true[k] = x[5:]
            rec.ref[k] = ref
            rec.eta_hat[k] = eta_hat
            rec.nu_hat[k] = nu_hat
            rec.f[k] = f
            if guard is not None:
                stop = guard.check(eta_c, ref, t)
                if stop:
                    raise SimulationError(stop)  # step k is recorded without a wrench
            out = ctl.control(x_c, eta_c, nu_hat, f, ref, setup.controller)
            rec.tau[k] = out.tau
            if not np.all(np.isfinite(out.tau)):
                raise SimulationError(f"non-finite command tau = {out.tau.tolist()} at t = {t:.3f} s: rejected, "
                                      "never integrated")
            x = plant.step(x, out.tau, t, dt, setup.plant, method=sc.integrator, substeps=sc.substeps)
            if eta is not None:
                x_o = obs.step(x_o, eta, out.tau, t, dt, setup.observer, method=sc.observer_integrator,
                               substeps=sc.observer_substeps)
            else:
                x_o = obs.predict(x_o, out.tau, t, dt, setup.observer, method=sc.observer_integrator,
                                  substeps=sc.observer_substeps)
            x_c = ctl.step(x_c, out.x_c_dot, dt)
            if progress is not None:
                progress(k)
        k = n
    except SimulationError as err:
        stop_reason = str(err)
        k += 1
    counters: dict[str, int] = {}
    if channel is not None:
        counters = {**{f"pose_{name}": int(v) for name, v in sorted(channel.counts.items())}, **rejected}
    return SimResult(record=rec.truncated(k) if k < n else rec, completed=not stop_reason, stop_reason=stop_reason,
                     counters=counters)
