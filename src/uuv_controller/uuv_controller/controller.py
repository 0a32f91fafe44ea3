"""Bioinspired-filtered backstepping with integral sliding-mode control, eqs. (32), (35), (36), (39)-(44).

Controller state ``x_c = [delta_star (3), I (3)]``: the shunting-filter outputs (35) for u, q, r and the
integrals I = int sig^alpha(e) of the sliding surfaces (39). The controller is a discrete-time law: at
each step it computes tau and x_c' from the held inputs, and x_c advances by one explicit Euler step.

Where the printed paper has typos we derive from (38)-(40):

* tau6_eq of (41) prints ``- f_r lambda_r - m66 sig(r_e)``; solving S_r' = 0 along (38) gives
  ``- f_r - lambda_r m66 sig^alpha_r(r_e)``, as (44) prints.
* K_q of (43) prints ``(m~11 + m^33)|u w|``; the uncertain part of (m33 - m11) u w is bounded by
  ``(m~11 + m~33)|u w|``, the same pattern as K_u and K_r.

Here ``m~ = bound * m^`` (and likewise for drag): the controller knows the nominal values and the bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uuv_common.angles import wrap
from uuv_common.model import VehicleParams, ned_to_body

__all__ = [
    "ControlOutput",
    "ControllerParams",
    "DivergenceGuard",
    "control",
    "initial_state",
    "shunting_filter",
    "sig",
    "step",
    "tracking_errors",
    "virtual_control",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ControllerParams:
    """Gains of (32), (35), (39), (43). Vectors of 3 are ordered (u, q, r)."""

    vehicle: VehicleParams
    kx: float
    ktheta: float
    kpsi: float
    A: Array
    B: Array
    D: Array
    lam: Array
    alpha: Array
    eta_reach: Array
    bound: float = 0.2


@dataclass(frozen=True)
class ControlOutput:
    """tau = [tau1, tau5, tau6] of (44), the state derivative, and the intermediate signals for logging."""

    tau: Array
    x_c_dot: Array
    delta: Array
    delta_star: Array
    S: Array
    K: Array
    errors: Array  # [x_e, y_e, z_e, theta_e, psi_e]


def sig(x: Array, alpha: Array) -> Array:
    """sig^alpha(x) = |x|^alpha sgn(x) of (39)."""
    return np.abs(x) ** alpha * np.sign(x)


def tracking_errors(eta: Array, ref: Array) -> Array:
    """[x_e, y_e, z_e, theta_e, psi_e]: body-frame position error (8)-(9) and wrapped attitude errors (11)."""
    e = np.zeros(eta.shape)
    e[..., :3] = eta[..., :3] - ref[..., :3]
    e = ned_to_body(eta, e)  # p^b_e = R^-1 p^n_e (9); the angle slots are overwritten below
    e[..., 3:5] = wrap(eta[..., 3:5] - ref[..., 3:5])
    return e


def virtual_control(eta: Array, ref: Array, p: ControllerParams) -> tuple[Array, Array]:
    """The virtual laws delta_u, delta_q, delta_r of (32); returns (delta, errors)."""
    e = tracking_errors(eta, ref)
    xe, ye, ze, th_e, psi_e = (e[..., i] for i in range(5))
    theta = eta[..., 3]
    theta_R, u_R, q_R, r_R = ref[..., 3], ref[..., 5], ref[..., 6], ref[..., 7]
    d_u = u_R * (np.cos(psi_e) * np.cos(theta) * np.cos(theta_R) + np.sin(theta) * np.sin(theta_R)) - p.kx * xe
    d_q = q_R + u_R * ze * np.cos(psi_e) - p.ktheta * np.sin(th_e)
    d_r = (r_R / np.cos(theta_R) - u_R * ye * np.cos(theta_R) - p.kpsi * np.sin(psi_e)) * np.cos(theta)
    return np.stack([d_u, d_q, d_r], axis=-1), e


def shunting_filter(delta_star: Array, delta: Array, A: Array, B: Array, D: Array) -> Array:
    """delta*' = -A delta* + (B - delta*) f(delta) - (D + delta*) g(delta), f = max(x, 0), g = max(-x, 0) (35).

    For any input the output stays in [-D, B] when it starts there.
    """
    return -A * delta_star + (B - delta_star) * np.maximum(delta, 0.0) - (D + delta_star) * np.maximum(-delta, 0.0)


def initial_state(shape: tuple[int, ...] = ()) -> Array:
    """delta*(0) = 0 and I(0) = 0."""
    return np.zeros((*shape, 6))


def control(x_c: Array, eta: Array, nu_hat: Array, f: Array, ref: Array, p: ControllerParams) -> ControlOutput:
    """The control law (44) = equivalent part (41) + reaching part (42) with gains (43).

    ``eta`` is the measured pose, ``nu_hat`` and ``f`` come from the observer, ``ref`` is
    ``[x_R, y_R, z_R, theta_R, psi_R, u_R, q_R, r_R]``.
    """
    v = p.vehicle
    b = p.bound
    delta_star, integral = x_c[..., :3], x_c[..., 3:6]
    delta, errors = virtual_control(eta, ref, p)
    delta_star_dot = shunting_filter(delta_star, delta, p.A, p.B, p.D)

    u, vv, w, q, r = (nu_hat[..., i] for i in range(5))
    f_u, f_q, f_r = f[..., 0], f[..., 3], f[..., 4]
    theta = eta[..., 3]
    e = np.stack([u, q, r], axis=-1) - delta_star  # u^_e, q^_e, r^_e of (36)
    S = e + p.lam * integral  # (39)
    sig_e = sig(e, p.alpha)
    abs_e_alpha = np.abs(e) ** p.alpha
    dds_u, dds_q, dds_r = (delta_star_dot[..., i] for i in range(3))

    tau1_eq = (-v.m22 * vv * r + v.m33 * w * q + v.Xu * u + v.Xuu * u * np.abs(u) + v.m11 * dds_u - f_u
               - p.lam[..., 0] * v.m11 * sig_e[..., 0])
    tau5_eq = ((v.m11 - v.m33) * u * w + v.Mq * q + v.Mqq * q * np.abs(q) + v.BGzW * np.sin(theta)
               + v.m55 * dds_q - f_q - p.lam[..., 1] * v.m55 * sig_e[..., 1])
    tau6_eq = ((v.m22 - v.m11) * u * vv + v.Nr * r + v.Nrr * r * np.abs(r) + v.m66 * dds_r - f_r
               - p.lam[..., 2] * v.m66 * sig_e[..., 2])

    K_u = b * (v.m22 * np.abs(vv * r) + v.m33 * np.abs(w * q) + v.Xu * np.abs(u) + v.Xuu * u**2
               + v.m11 * np.abs(dds_u) + p.lam[..., 0] * v.m11 * abs_e_alpha[..., 0]) + p.eta_reach[..., 0]
    K_q = b * ((v.m11 + v.m33) * np.abs(u * w) + v.Mq * np.abs(q) + v.Mqq * q**2
               + v.m55 * np.abs(dds_q) + p.lam[..., 1] * v.m55 * abs_e_alpha[..., 1]) + p.eta_reach[..., 1]
    K_r = b * ((v.m11 + v.m22) * np.abs(u * vv) + v.Nr * np.abs(r) + v.Nrr * r**2
               + v.m66 * np.abs(dds_r) + p.lam[..., 2] * v.m66 * abs_e_alpha[..., 2]) + p.eta_reach[..., 2]
    K = np.stack([K_u, K_q, K_r], axis=-1)

    tau = np.stack([tau1_eq, tau5_eq, tau6_eq], axis=-1) - K * np.sign(S)  # (42), (44)
    x_c_dot = np.concatenate([delta_star_dot, sig_e], axis=-1)
    return ControlOutput(tau=tau, x_c_dot=x_c_dot, delta=delta, delta_star=delta_star, S=S, K=K, errors=errors)


def step(x_c: Array, x_c_dot: Array, dt: float) -> Array:
    """One explicit Euler step of the controller state (the controller is a discrete-time law)."""
    return x_c + dt * x_c_dot


@dataclass(frozen=True)
class DivergenceGuard:
    """The divergence detector: a run whose position error |p - p_R| in {n} exceeds ``max_error`` (m) at a
    step with t >= ``grace_s`` has clearly failed. The controller checks it on the pose it uses (measured,
    or the estimate's when the measurement is missing) before computing tau; offline runner and node alike."""

    max_error: float
    grace_s: float = 0.0

    def __post_init__(self) -> None:
        if not (self.max_error > 0 and np.isfinite(self.max_error) and self.grace_s >= 0):
            raise ValueError(f"DivergenceGuard: max_error = {self.max_error!r} (finite, > 0), grace_s = "
                             f"{self.grace_s!r} (>= 0)")

    def check(self, eta: Array, ref: Array, t: float) -> str:
        """Why the run stops at time ``t`` ("" if it goes on)."""
        if t < self.grace_s:
            return ""
        dx, dy, dz = float(eta[0] - ref[0]), float(eta[1] - ref[1]), float(eta[2] - ref[2])
        err2 = dx * dx + dy * dy + dz * dz
        if err2 <= self.max_error * self.max_error:  # NaN compares False: a non-finite pose stops the run too
            return ""
        return (f"divergence: position error {np.sqrt(err2):.3f} m exceeds guards.max_position_error_m = "
                f"{self.max_error:g} m at t = {t:.3f} s (armed from guards.grace_s = {self.grace_s:g} s)")
