"""Equivalent-output-injection sliding-mode observer in the body frame, eqs. (28)-(29).

Observer state ``x_o = [eta_hat (5), nu_hat (5), gamma2_hat (5), z (5)]`` where ``z`` is the low-pass
filtered injection (gamma1 sgn(eta_tilde))_eq = J(eta) (nu_bar - nu_hat) of Remark 2:

    eta_hat'    = J(eta) nu_hat + gamma1 sgn(eta_tilde),               eta_tilde = eta - eta_hat (angles wrapped)
    M nu_hat'   = -C(nu_hat) nu_hat - D(nu_hat) nu_hat - g(eta) + tau + f,  f = J(eta)^-1 gamma2_hat sgn(z)
    gamma2_hat' = -eps0 gamma2_hat + eps1 |z|                         (adaptive law under (28))
    T0 z'       = -z + gamma1 sgn(eta_tilde)                          (first-order low-pass filter)

``f`` written out per component is exactly (29)'s f_u, f_v, f_w, f_q, f_r.
The observer uses only the nominal parameters, the measured pose eta and the applied input tau.

Without a measurement (a step whose pose is a no-fix: dropped, delayed, NaN or infinite), the observer
predicts without correction (:func:`predict`): eta_tilde is unknown, so there is no gamma1 sgn(eta_tilde)
injection, the low-pass state z and the adaptive gains gamma2_hat are held (z' = 0, gamma2_hat' = 0), and
the estimate's own pose eta_hat stands in for eta wherever the model needs a pose:

    eta_hat'    = J(eta_hat) nu_hat
    M nu_hat'   = -C(nu_hat) nu_hat - D(nu_hat) nu_hat - g(eta_hat) + tau + f,  f = J(eta_hat)^-1 gamma2_hat sgn(z)

f keeps acting: it is the observer's running estimate of the unmodelled force (from the held z and
gamma2_hat). The outputs of such a step are (eta_hat, nu_hat, f) with f evaluated at eta_hat.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uuv_common.angles import wrap
from uuv_common.integrators import Method, integrate
from uuv_common.model import (
    VehicleParams,
    body_to_ned,
    coriolis,
    damping,
    mass,
    ned_to_body,
    restoring,
    tau_5dof,
)

__all__ = [
    "ObserverParams",
    "derivatives",
    "eta_error",
    "initial_state",
    "injection",
    "outputs",
    "predict",
    "predict_derivatives",
    "step",
    "velocity_dynamics",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ObserverParams:
    """Gains of (28): gamma1 (5), eps0 (5), eps1 (5), low-pass time constants T0 (5); nominal vehicle."""

    vehicle: VehicleParams
    gamma1: Array
    eps0: Array
    eps1: Array
    T0: Array


def eta_error(eta: Array, eta_hat: Array) -> Array:
    """eta_tilde = eta - eta_hat with the pitch and yaw components wrapped to (-pi, pi]."""
    e = eta - eta_hat
    return np.concatenate([e[..., :3], wrap(e[..., 3:])], axis=-1)


def initial_state(eta0: Array, *, nu_hat0: Array, gamma2_hat0: Array) -> Array:
    """Observer initial state: eta_hat(0) = first measured pose, given nu_hat(0) and gamma2_hat(0), z(0) = 0."""
    return np.concatenate([eta0, nu_hat0, gamma2_hat0, np.zeros_like(eta0)], axis=-1)


def injection(x_o: Array, eta: Array) -> Array:
    """f = J(eta)^-1 gamma2_hat sgn(J(eta)(nu_bar - nu_hat)) = the vector [f_u, f_v, f_w, f_q, f_r] of (29)."""
    gamma2_hat, z = x_o[..., 10:15], x_o[..., 15:20]
    return ned_to_body(eta, gamma2_hat * np.sign(z))


def velocity_dynamics(x_o: Array, eta: Array, tau: Array, p: ObserverParams) -> Array:
    """nu_hat' of (28): M^-1 (-C(nu_hat) nu_hat - D(nu_hat) nu_hat - g(eta) + tau + f), f of (29) taken at eta."""
    nu_hat = x_o[..., 5:10]
    force = (
        -coriolis(nu_hat, p.vehicle)
        - damping(nu_hat, p.vehicle)
        - restoring(eta, p.vehicle)
        + tau_5dof(tau)
        + injection(x_o, eta)
    )
    return force / mass(p.vehicle)


def derivatives(t: float, x_o: Array, eta: Array, tau: Array, p: ObserverParams) -> Array:
    """Right-hand side of (28) with the low-pass injection and adaptive gains (see module docstring)."""
    eta_hat, nu_hat, gamma2_hat, z = x_o[..., :5], x_o[..., 5:10], x_o[..., 10:15], x_o[..., 15:20]
    s1 = p.gamma1 * np.sign(eta_error(eta, eta_hat))
    eta_hat_dot = body_to_ned(eta, nu_hat) + s1
    nu_hat_dot = velocity_dynamics(x_o, eta, tau, p)
    gamma2_dot = -p.eps0 * gamma2_hat + p.eps1 * np.abs(z)
    z_dot = (s1 - z) / p.T0
    return np.concatenate([eta_hat_dot, nu_hat_dot, gamma2_dot, z_dot], axis=-1)


def predict_derivatives(t: float, x_o: Array, tau: Array, p: ObserverParams) -> Array:
    """Right-hand side without a measurement: no gamma1 injection, z and gamma2_hat held, eta_hat for eta."""
    eta_hat, nu_hat = x_o[..., :5], x_o[..., 5:10]
    zero = np.zeros_like(eta_hat)
    return np.concatenate([body_to_ned(eta_hat, nu_hat), velocity_dynamics(x_o, eta_hat, tau, p), zero, zero], axis=-1)


def predict(
    x_o: Array, tau: Array, t: float, dt: float, p: ObserverParams, *, method: Method = "rk4", substeps: int = 1
) -> Array:
    """Advance the observer over [t, t + dt) without a measurement (see the module docstring)."""
    x_next = integrate(lambda ti, xi: predict_derivatives(ti, xi, tau, p), t, x_o, dt, method=method,
                       substeps=substeps)
    x_next[..., 3:5] = wrap(x_next[..., 3:5])
    return x_next


def step(
    x_o: Array, eta: Array, tau: Array, t: float, dt: float, p: ObserverParams, *, method: Method = "rk4",
    substeps: int = 1,
) -> Array:
    """Advance the observer over [t, t + dt) with the measured pose and the applied input held."""
    x_next = integrate(lambda ti, xi: derivatives(ti, xi, eta, tau, p), t, x_o, dt, method=method, substeps=substeps)
    # keep eta_hat's angles in (-pi, pi] so that they stay comparable with the measurement
    x_next[..., 3:5] = wrap(x_next[..., 3:5])
    return x_next


def outputs(x_o: Array, eta: Array | None) -> tuple[Array, Array, Array]:
    """What the observer publishes at a step: (eta_hat, nu_hat, f) with f from :func:`injection`.

    ``eta=None`` (no measurement this step): f is evaluated at the estimate's pose eta_hat."""
    return x_o[..., :5].copy(), x_o[..., 5:10].copy(), injection(x_o, x_o[..., :5] if eta is None else eta)
