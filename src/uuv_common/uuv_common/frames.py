"""Frame conventions of the ROS contract (design section 4) and the pose <-> quaternion mapping.

{n} is ``world_ned`` (north-east-down), {b} is ``base_link_frd`` (forward-right-down). The attitude of a
5-DOF pose is roll = 0, pitch theta, yaw psi, composed ZYX. Every pose that crosses a topic is carried
as a quaternion, so the offline runner passes attitudes through :func:`through_quaternion` too: that is
what makes the offline numbers bit-identical to the graph's.
"""

from __future__ import annotations

from typing import Any, overload

import numpy as np
from numpy.typing import NDArray

__all__ = ["BODY_FRAME", "WORLD_FRAME", "euler_from_quaternion", "quaternion_from_euler", "through_quaternion"]

WORLD_FRAME = "world_ned"
BODY_FRAME = "base_link_frd"

Array = NDArray[np.float64]


@overload
def quaternion_from_euler(theta: float, psi: float) -> tuple[float, float, float, float]: ...
@overload
def quaternion_from_euler(theta: Array, psi: Array) -> tuple[Array, Array, Array, Array]: ...
def quaternion_from_euler(theta: float | Array, psi: float | Array) -> tuple[Any, Any, Any, Any]:
    """Unit quaternion (x, y, z, w) of roll = 0, pitch theta, yaw psi (ZYX).

    Floats for scalar (or 0-d) input; for arrays (a batch of runs, a bag's column) arrays of their shape.
    """
    ct, st = np.cos(0.5 * theta), np.sin(0.5 * theta)
    cp, sp = np.cos(0.5 * psi), np.sin(0.5 * psi)
    return (_out(-sp * st), _out(cp * st), _out(sp * ct), _out(cp * ct))


@overload
def euler_from_quaternion(x: float, y: float, z: float, w: float) -> tuple[float, float]: ...
@overload
def euler_from_quaternion(x: Array, y: Array, z: Array, w: Array) -> tuple[Array, Array]: ...
def euler_from_quaternion(
    x: float | Array, y: float | Array, z: float | Array, w: float | Array
) -> tuple[Any, Any]:
    """(theta, psi) of a unit quaternion (x, y, z, w) in ZYX order; roll is discarded (5-DOF model)."""
    s = 2.0 * (w * y - z * x)
    theta = _out(np.arcsin(np.minimum(1.0, np.maximum(-1.0, s))))
    psi = _out(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
    return theta, psi


@overload
def through_quaternion(theta: float, psi: float) -> tuple[float, float]: ...
@overload
def through_quaternion(theta: Array, psi: Array) -> tuple[Array, Array]: ...
def through_quaternion(theta: float | Array, psi: float | Array) -> tuple[Any, Any]:
    """(theta, psi) after the encode/decode a topic applies (differs from the input by a few ulps)."""
    return euler_from_quaternion(*quaternion_from_euler(theta, psi))  # type: ignore[arg-type]


def _out(a: Any) -> Any:
    """A Python float for a scalar (or 0-d) result, else the array itself."""
    return float(a) if np.ndim(a) == 0 else a
