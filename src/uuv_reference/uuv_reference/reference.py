"""Desired attitude (10), desired rates (14) and the feasibility condition (5) of a reference trajectory."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uuv_reference.trajectory import Trajectory

__all__ = ["Feasibility", "ReferenceState", "check_feasible", "reference_state"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ReferenceState:
    """What the controller needs at time t: p_R, theta_R, psi_R (10), u_R, q_R, r_R (14)."""

    p: Array
    theta: float
    psi: float
    u: float
    q: float
    r: float

    def as_array(self) -> Array:
        """``[x_R, y_R, z_R, theta_R, psi_R, u_R, q_R, r_R]``."""
        return np.array([*self.p, self.theta, self.psi, self.u, self.q, self.r])


def reference_state(traj: Trajectory, t: float) -> ReferenceState:
    """Evaluate eqs. (10) and (14) at time t.

    theta_R = -atan2(z', nu_t), psi_R = atan2(y', x') (eq. 10, atan2 for the full circle), with
    nu_t = sqrt(x'^2 + y'^2) and u_R = sqrt(x'^2 + y'^2 + z'^2);
    q_R = (z' nu_t' - z'' nu_t) / u_R^2 and r_R = (y'' x' - y' x'') / (nu_t u_R) (eq. 14).
    """
    p, dp, ddp = traj.derivatives(t, 2)
    xd, yd, zd = dp
    xdd, ydd, zdd = ddp
    nu_t = float(np.hypot(xd, yd))
    u_R = float(np.sqrt(xd * xd + yd * yd + zd * zd))
    if nu_t <= 1e-9:
        raise ValueError(f"reference has no horizontal speed at t = {t:.3f} s: psi_R of eq. (10) is undefined")
    nu_t_dot = (xd * xdd + yd * ydd) / nu_t
    return ReferenceState(
        p=p,
        theta=float(-np.arctan2(zd, nu_t)),
        psi=float(np.arctan2(yd, xd)),
        u=u_R,
        q=float((zd * nu_t_dot - zdd * nu_t) / u_R**2),
        r=float((ydd * xd - yd * xdd) / (nu_t * u_R)),
    )


@dataclass(frozen=True)
class Feasibility:
    """Outcome of :func:`check_feasible`: the first time (if any) condition (5) fails, and why."""

    ok: bool
    first_violation: float | None = None
    reason: str = ""


def check_feasible(
    traj: Trajectory, *, duration: float, min_turn_radius: float, max_pitch: float, dt: float = 0.1
) -> Feasibility:
    """Check condition (5) on a grid of step ``dt`` over [0, duration]: curvature K_R <= 1/xi_m and
    |z'| / sqrt(x'^2 + y'^2) <= tan(theta_max)."""
    for t in np.arange(0.0, duration + 0.5 * dt, dt):
        _, dp, ddp = traj.derivatives(float(t), 2)
        nu_t2 = dp[0] ** 2 + dp[1] ** 2
        if nu_t2 <= 1e-18:
            return Feasibility(False, float(t), "horizontal speed is zero: heading undefined")
        curvature = abs(dp[0] * ddp[1] - ddp[0] * dp[1]) / nu_t2**1.5
        if curvature > 1.0 / min_turn_radius * (1 + 1e-12):
            return Feasibility(
                False, float(t), f"curvature {curvature:.4g} 1/m exceeds 1/xi_m = {1.0 / min_turn_radius:.4g} 1/m"
            )
        slope = abs(dp[2]) / np.sqrt(nu_t2)
        if slope > np.tan(max_pitch) * (1 + 1e-12):
            return Feasibility(
                False,
                float(t),
                f"climb slope {np.rad2deg(np.arctan(slope)):.2f} deg exceeds "
                f"theta_max = {np.rad2deg(max_pitch):.2f} deg",
            )
    return Feasibility(True)
