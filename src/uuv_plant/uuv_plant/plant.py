"""The true (perturbed) vehicle: kinematics (1)-(3), kinetics (4) and, with current, (51)-(52)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from uuv_common.errors import SimulationError
from uuv_common.integrators import Method, integrate
from uuv_common.model import (
    PERTURBED_NAMES,
    VehicleParams,
    body_to_ned,
    coriolis,
    current_body,
    damping,
    mass,
    restoring,
    tau_5dof,
)

__all__ = ["PlantParams", "advance", "derivatives", "draw_perturbation", "out_of_domain", "step", "stop_reason"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlantParams:
    """What the simulated vehicle is: true coefficients, ocean current in {n}, and the pitch guard.

    For a batch of runs (uuv_sim.batch) any field may carry one value per run along a leading axis:
    vehicle coefficients of shape (B,), ``current_n`` (B, 3), ``pitch_guard`` (B,).
    """

    vehicle: VehicleParams
    current_n: Array = field(default_factory=lambda: np.zeros(3))
    pitch_guard: float = np.deg2rad(85.0)

    @staticmethod
    def current_from(speed: float, direction: float) -> Array:
        """nu^n_c = [Vc cos(beta_c), Vc sin(beta_c), 0] of eq. (52); ``direction`` in radians."""
        return np.array([speed * np.cos(direction), speed * np.sin(direction), 0.0])


def derivatives(t: float, x: Array, tau: Array, p: PlantParams) -> Array:
    """State derivative of ``x = [eta, nu]`` (10,) under input ``tau = [tau1, tau5, tau6]``.

    eta' = J(eta) nu (eq. 1, absolute velocity); M nu' = -C(nu_r) nu_r - D(nu_r) nu_r - g(eta) + tau
    (eq. 51, relative velocity nu_r = nu - nu_c with nu_c from eq. 52; eq. 4 when the current is zero).
    """
    eta, nu = x[..., :5], x[..., 5:]
    nu_r = nu - current_body(eta, p.current_n)
    eta_dot = body_to_ned(eta, nu)
    force = -coriolis(nu_r, p.vehicle) - damping(nu_r, p.vehicle) - restoring(eta, p.vehicle) + tau_5dof(tau)
    return np.concatenate([eta_dot, force / mass(p.vehicle)], axis=-1)


def advance(
    x: Array, tau: Array, t: float, dt: float, p: PlantParams, *, method: Method = "rk4", substeps: int = 1
) -> Array:
    """Integrate the plant over ``[t, t + dt)`` with ``tau`` held, without the domain check of :func:`step`."""
    return integrate(lambda ti, xi: derivatives(ti, xi, tau, p), t, x, dt, method=method, substeps=substeps)


def out_of_domain(x: Array, pitch_guard: float | Array) -> NDArray[np.bool_]:
    """Per run (over the leading axes): True where the state is non-finite or |pitch| reached the guard."""
    bad: NDArray[np.bool_] = ~np.all(np.isfinite(x), axis=-1) | (np.abs(x[..., 3]) >= pitch_guard)
    return bad


def stop_reason(x: Array, t: float, pitch_guard: float | Array) -> str:
    """Why the state ``x`` reached at time ``t`` stops the run ("" if it does not): non-finite, or the pitch guard."""
    theta = x[..., 3]
    if not np.all(np.isfinite(x)):
        return f"plant state became non-finite at t = {t:.3f} s"
    if np.any(np.abs(theta) >= pitch_guard):
        return (
            f"pitch {np.rad2deg(np.max(np.abs(theta))):.1f} deg reached the guard "
            f"{np.rad2deg(pitch_guard):.1f} deg at t = {t:.3f} s: T(Theta) of eq. (3) is singular at 90 deg"
        )
    return ""


def step(
    x: Array, tau: Array, t: float, dt: float, p: PlantParams, *, method: Method = "rk4", substeps: int = 1
) -> Array:
    """Advance the plant over ``[t, t + dt)`` with ``tau`` held; stop if pitch nears the T(Theta) singularity."""
    x_next = advance(x, tau, t, dt, p, method=method, substeps=substeps)
    reason = stop_reason(x_next, t + dt, p.pitch_guard)
    if reason:
        raise SimulationError(reason)
    return x_next


def draw_perturbation(seed: int, bound: float) -> dict[str, float]:
    """A seeded uniform draw d in [-bound, bound] for every perturbed coefficient (true = nominal x (1 + d))."""
    rng = np.random.default_rng(seed)
    values = rng.uniform(-bound, bound, size=len(PERTURBED_NAMES))
    return {name: float(v) for name, v in zip(PERTURBED_NAMES, values, strict=True)}
