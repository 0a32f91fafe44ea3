"""Reference generator: trajectories with exact derivatives, eqs. (5), (10), (14)."""

from uuv_reference.reference import Feasibility, ReferenceState, check_feasible, reference_state
from uuv_reference.trajectory import Axis, Polynomial, Sinusoid, Trajectory, helix, line

__all__ = [
    "Axis",
    "Feasibility",
    "Polynomial",
    "ReferenceState",
    "Sinusoid",
    "Trajectory",
    "check_feasible",
    "helix",
    "line",
    "reference_state",
]
