"""Shared pieces of the UUV SIL stack: the model terms of eq. (4), frames, angles, integrators, config."""

from uuv_common.angles import wrap
from uuv_common.errors import ConfigError, SimulationError, UUVError
from uuv_common.integrators import integrate
from uuv_common.model import (
    VehicleParams,
    coriolis,
    current_body,
    damping,
    inverse_kinematics_matrix,
    kinematics_matrix,
    mass,
    restoring,
    rotation,
    tau_5dof,
)

__all__ = [
    "ConfigError",
    "SimulationError",
    "UUVError",
    "VehicleParams",
    "coriolis",
    "current_body",
    "damping",
    "integrate",
    "inverse_kinematics_matrix",
    "kinematics_matrix",
    "mass",
    "restoring",
    "rotation",
    "tau_5dof",
    "wrap",
]
