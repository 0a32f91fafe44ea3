"""The 5-DOF underactuated UUV model of the paper, split into small named terms.

State conventions (paper section II-A):

* ``eta = [x, y, z, theta, psi]``: position in {n} (NED) and pitch/yaw (roll neglected).
* ``nu = [u, v, w, q, r]``: body-frame (FRD) linear and angular velocity.
* ``tau = [tau1, tau5, tau6]``: surge force, pitch torque, yaw torque (the only actuated DOFs).

Every function broadcasts over leading axes (``eta[..., 4]``), so the same definitions serve a single run
and a batch of runs. The plant (true parameters) and the observer and controller (nominal parameters)
all call these: one definition, three users.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from functools import cached_property
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "COEFFICIENT_NAMES",
    "PERTURBED_NAMES",
    "VehicleParams",
    "body_to_ned",
    "coriolis",
    "current_body",
    "damping",
    "inverse_kinematics_matrix",
    "kinematics_matrix",
    "mass",
    "ned_to_body",
    "restoring",
    "rotation",
    "tau_5dof",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class VehicleParams:
    """Inertia (added mass included), drag and restoring coefficients of eq. (4).

    Units: kg, kg m^2, kg/s, kg m^2/s, kg/m, kg m^2, N m. ``BGzW`` is zG W - zB B.
    """

    m11: float
    m22: float
    m33: float
    m55: float
    m66: float
    Xu: float
    Yv: float
    Zw: float
    Mq: float
    Nr: float
    Xuu: float
    Yvv: float
    Zww: float
    Mqq: float
    Nrr: float
    BGzW: float

    positive: ClassVar[tuple[str, ...]] = (
        "m11", "m22", "m33", "m55", "m66", "Xu", "Yv", "Zw", "Mq", "Nr", "Xuu", "Yvv", "Zww", "Mqq", "Nrr",
    )

    def __post_init__(self) -> None:
        # A field may also be an array of values, one per run of a batch (uuv_sim.batch): every element is checked.
        for f in fields(self):
            value = getattr(self, f.name)
            if np.any(~np.isfinite(value)):
                raise ValueError(f"VehicleParams.{f.name} = {value!r}: expected a finite number")
            if f.name in self.positive and np.any(np.asarray(value) <= 0.0):
                raise ValueError(f"VehicleParams.{f.name} = {value!r}: expected a value > 0")

    @cached_property
    def mass_diag(self) -> Array:
        """``[m11, m22, m33, m55, m66]``, shape ``(..., 5)`` (``(5,)`` for scalar fields)."""
        return _last_axis(self.m11, self.m22, self.m33, self.m55, self.m66)

    @cached_property
    def linear_drag(self) -> Array:
        return _last_axis(self.Xu, self.Yv, self.Zw, self.Mq, self.Nr)

    @cached_property
    def quadratic_drag(self) -> Array:
        return _last_axis(self.Xuu, self.Yvv, self.Zww, self.Mqq, self.Nrr)

    def as_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}

    def perturbed(self, delta: dict[str, float]) -> VehicleParams:
        """Return the true plant's coefficients: nominal x (1 + d) for each name in ``delta``."""
        unknown = set(delta) - set(PERTURBED_NAMES)
        if unknown:
            raise ValueError(f"cannot perturb {sorted(unknown)}: perturbable names are {PERTURBED_NAMES}")
        return replace(self, **{k: getattr(self, k) * (1.0 + float(d)) for k, d in delta.items()})


def _last_axis(*values: float | Array) -> Array:
    """Stack scalars (or equally broadcastable per-run arrays) along a new last axis, as float64."""
    return np.stack(np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in values)), axis=-1)


COEFFICIENT_NAMES: tuple[str, ...] = tuple(f.name for f in fields(VehicleParams))
#: The coefficients the +/-20% perturbation applies to: every inertia and hydrodynamic coefficient.
#: BGzW (a hydrostatic quantity, weight times metacentric height) is not a hydrodynamic coefficient.
PERTURBED_NAMES: tuple[str, ...] = VehicleParams.positive


def rotation(eta: Array) -> Array:
    """R^n_b(Theta) of eq. (2) (roll = 0), shape ``(..., 3, 3)``."""
    theta, psi = eta[..., 3], eta[..., 4]
    ct, st, cp, sp = np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    zero = np.zeros_like(theta)
    return np.stack(
        [
            np.stack([cp * ct, -sp, cp * st], axis=-1),
            np.stack([sp * ct, cp, sp * st], axis=-1),
            np.stack([-st, zero, ct], axis=-1),
        ],
        axis=-2,
    )


def kinematics_matrix(eta: Array) -> Array:
    """J(eta) = blockdiag(R(Theta), T(Theta)) of eqs. (1)-(3) and (16), shape ``(..., 5, 5)``.

    T(Theta) = diag(1, 1/cos(theta)); the caller guards theta = +/-90 deg.
    """
    J = np.zeros((*eta.shape[:-1], 5, 5))
    J[..., :3, :3] = rotation(eta)
    J[..., 3, 3] = 1.0
    J[..., 4, 4] = 1.0 / np.cos(eta[..., 3])
    return J


def body_to_ned(eta: Array, nu: Array) -> Array:
    """J(eta) nu of eq. (1), computed component-wise (no matrix is formed)."""
    ct, st = np.cos(eta[..., 3]), np.sin(eta[..., 3])
    cp, sp = np.cos(eta[..., 4]), np.sin(eta[..., 4])
    u, v, w = nu[..., 0], nu[..., 1], nu[..., 2]
    out = np.empty(nu.shape)
    out[..., 0] = cp * ct * u - sp * v + cp * st * w
    out[..., 1] = sp * ct * u + cp * v + sp * st * w
    out[..., 2] = -st * u + ct * w
    out[..., 3] = nu[..., 3]
    out[..., 4] = nu[..., 4] / ct
    return out


def ned_to_body(eta: Array, y: Array) -> Array:
    """J(eta)^-1 y = [R^T y_lin, y_q, cos(theta) y_r], computed component-wise."""
    ct, st = np.cos(eta[..., 3]), np.sin(eta[..., 3])
    cp, sp = np.cos(eta[..., 4]), np.sin(eta[..., 4])
    y1, y2, y3 = y[..., 0], y[..., 1], y[..., 2]
    out = np.empty(y.shape)
    out[..., 0] = cp * ct * y1 + sp * ct * y2 - st * y3
    out[..., 1] = -sp * y1 + cp * y2
    out[..., 2] = cp * st * y1 + sp * st * y2 + ct * y3
    out[..., 3] = y[..., 3]
    out[..., 4] = ct * y[..., 4]
    return out


def inverse_kinematics_matrix(eta: Array) -> Array:
    """J(eta)^-1 = blockdiag(R^T, diag(1, cos(theta))) (R is orthonormal), shape ``(..., 5, 5)``."""
    Jinv = np.zeros((*eta.shape[:-1], 5, 5))
    Jinv[..., :3, :3] = np.swapaxes(rotation(eta), -1, -2)
    Jinv[..., 3, 3] = 1.0
    Jinv[..., 4, 4] = np.cos(eta[..., 3])
    return Jinv


def mass(p: VehicleParams) -> Array:
    """Diagonal of M = diag(m11, m22, m33, m55, m66) of eq. (4)/(15)."""
    return p.mass_diag


def coriolis(nu: Array, p: VehicleParams) -> Array:
    """The Coriolis/centripetal force C(nu) nu of eq. (4) (C skew-symmetric, so nu . C(nu) nu = 0).

    With current, eq. (51), pass the relative velocity ``[u_r, v_r, w_r, q, r]``.
    """
    u, v, w, q, r = nu[..., 0], nu[..., 1], nu[..., 2], nu[..., 3], nu[..., 4]
    out = np.empty(nu.shape)
    out[..., 0] = p.m33 * w * q - p.m22 * v * r
    out[..., 1] = p.m11 * u * r
    out[..., 2] = -p.m11 * u * q
    out[..., 3] = (p.m11 - p.m33) * u * w
    out[..., 4] = (p.m22 - p.m11) * u * v
    return out


def damping(nu: Array, p: VehicleParams) -> Array:
    """The drag force D(nu) nu of eq. (4): linear plus quadratic (|x| x) terms per DOF."""
    return (p.linear_drag + p.quadratic_drag * np.abs(nu)) * nu


def restoring(eta: Array, p: VehicleParams) -> Array:
    """The restoring force g(eta) = [0, 0, 0, (zG W - zB B) sin(theta), 0] of eq. (4)/(15)."""
    g = np.zeros(eta.shape)
    g[..., 3] = p.BGzW * np.sin(eta[..., 3])
    return g


def tau_5dof(tau: Array) -> Array:
    """Map the three actuated inputs [tau1, tau5, tau6] into the 5-DOF vector [tau1, 0, 0, tau5, tau6]."""
    out = np.zeros((*tau.shape[:-1], 5))
    out[..., 0] = tau[..., 0]
    out[..., 3] = tau[..., 1]
    out[..., 4] = tau[..., 2]
    return out


def current_body(eta: Array, current_n: Array) -> Array:
    """nu^b_c = R(Theta)^-1 nu^n_c of eq. (52), returned as a 5-vector [u_c, v_c, w_c, 0, 0]."""
    y = np.zeros(eta.shape)
    y[..., :3] = current_n
    out = ned_to_body(eta, y)
    out[..., 3:] = 0.0
    return out
