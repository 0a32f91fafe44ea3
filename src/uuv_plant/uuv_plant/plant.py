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

__all__ = ["PlantParams", "derivatives", "draw_perturbation", "step"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlantParams:
    """What the simulated vehicle is: true coefficients, ocean current in {n}, and the pitch guard."""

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


def step(
    x: Array, tau: Array, t: float, dt: float, p: PlantParams, *, method: Method = "rk4", substeps: int = 1
) -> Array:
    """Advance the plant over ``[t, t + dt)`` with ``tau`` held; stop if pitch nears the T(Theta) singularity."""
    x_next = integrate(lambda ti, xi: derivatives(ti, xi, tau, p), t, x, dt, method=method, substeps=substeps)
    theta = x_next[..., 3]
    if not np.all(np.isfinite(x_next)):
        raise SimulationError(f"plant state became non-finite at t = {t + dt:.3f} s")
    if np.any(np.abs(theta) >= p.pitch_guard):
        raise SimulationError(
            f"pitch {np.rad2deg(np.max(np.abs(theta))):.1f} deg reached the guard "
            f"{np.rad2deg(p.pitch_guard):.1f} deg at t = {t + dt:.3f} s: T(Theta) of eq. (3) is singular at 90 deg"
        )
    return x_next


def draw_perturbation(seed: int, bound: float) -> dict[str, float]:
    """A seeded uniform draw d in [-bound, bound] for every perturbed coefficient (true = nominal x (1 + d))."""
    rng = np.random.default_rng(seed)
    values = rng.uniform(-bound, bound, size=len(PERTURBED_NAMES))
    return {name: float(v) for name, v in zip(PERTURBED_NAMES, values, strict=True)}
