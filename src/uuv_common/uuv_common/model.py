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

from dataclasses import asdict, dataclass, fields, replace
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "COEFFICIENT_NAMES",
    "PERTURBED_NAMES",
    "VehicleParams",
    "coriolis",
    "current_body",
    "damping",
    "inverse_kinematics_matrix",
    "kinematics_matrix",
    "mass",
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
        for f in fields(self):
            value = getattr(self, f.name)
            if not np.isfinite(value):
                raise ValueError(f"VehicleParams.{f.name} = {value!r}: expected a finite number")
            if f.name in self.positive and value <= 0.0:
                raise ValueError(f"VehicleParams.{f.name} = {value!r}: expected a value > 0")

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}

    def perturbed(self, delta: dict[str, float]) -> VehicleParams:
        """Return the true plant's coefficients: nominal x (1 + d) for each name in ``delta``."""
        unknown = set(delta) - set(PERTURBED_NAMES)
        if unknown:
            raise ValueError(f"cannot perturb {sorted(unknown)}: perturbable names are {PERTURBED_NAMES}")
        return replace(self, **{k: getattr(self, k) * (1.0 + float(d)) for k, d in delta.items()})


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
    J = np.zeros(eta.shape[:-1] + (5, 5))
    J[..., :3, :3] = rotation(eta)
    J[..., 3, 3] = 1.0
    J[..., 4, 4] = 1.0 / np.cos(eta[..., 3])
    return J


def inverse_kinematics_matrix(eta: Array) -> Array:
    """J(eta)^-1 = blockdiag(R^T, diag(1, cos(theta))) (R is orthonormal), shape ``(..., 5, 5)``."""
    Jinv = np.zeros(eta.shape[:-1] + (5, 5))
    Jinv[..., :3, :3] = np.swapaxes(rotation(eta), -1, -2)
    Jinv[..., 3, 3] = 1.0
    Jinv[..., 4, 4] = np.cos(eta[..., 3])
    return Jinv


def mass(p: VehicleParams) -> Array:
    """Diagonal of M = diag(m11, m22, m33, m55, m66) of eq. (4)/(15)."""
    return np.array([p.m11, p.m22, p.m33, p.m55, p.m66])


def coriolis(nu: Array, p: VehicleParams) -> Array:
    """The Coriolis/centripetal force C(nu) nu of eq. (4) (C skew-symmetric, so nu . C(nu) nu = 0).

    With current, eq. (51), pass the relative velocity ``[u_r, v_r, w_r, q, r]``.
    """
    u, v, w, q, r = (nu[..., i] for i in range(5))
    return np.stack(
        [
            p.m33 * w * q - p.m22 * v * r,
            p.m11 * u * r,
            -p.m11 * u * q,
            (p.m11 - p.m33) * u * w,
            (p.m22 - p.m11) * u * v,
        ],
        axis=-1,
    )


def damping(nu: Array, p: VehicleParams) -> Array:
    """The drag force D(nu) nu of eq. (4): linear plus quadratic (|x| x) terms per DOF."""
    lin = np.array([p.Xu, p.Yv, p.Zw, p.Mq, p.Nr])
    quad = np.array([p.Xuu, p.Yvv, p.Zww, p.Mqq, p.Nrr])
    return (lin + quad * np.abs(nu)) * nu


def restoring(eta: Array, p: VehicleParams) -> Array:
    """The restoring force g(eta) = [0, 0, 0, (zG W - zB B) sin(theta), 0] of eq. (4)/(15)."""
    g = np.zeros(eta.shape)
    g[..., 3] = p.BGzW * np.sin(eta[..., 3])
    return g


def tau_5dof(tau: Array) -> Array:
    """Map the three actuated inputs [tau1, tau5, tau6] into the 5-DOF vector [tau1, 0, 0, tau5, tau6]."""
    out = np.zeros(tau.shape[:-1] + (5,))
    out[..., 0] = tau[..., 0]
    out[..., 3] = tau[..., 1]
    out[..., 4] = tau[..., 2]
    return out


def current_body(eta: Array, current_n: Array) -> Array:
    """nu^b_c = R(Theta)^-1 nu^n_c of eq. (52), returned as a 5-vector [u_c, v_c, w_c, 0, 0]."""
    R = rotation(eta)
    vc = np.einsum("...ji,...j->...i", R, np.broadcast_to(current_n, eta.shape[:-1] + (3,)))
    out = np.zeros(eta.shape[:-1] + (5,))
    out[..., :3] = vc
    return out
