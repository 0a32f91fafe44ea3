"""Fixed-step integrators used by the plant and the observer (inputs held over the step, zero-order hold)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np
from numpy.typing import NDArray

__all__ = ["METHODS", "Method", "integrate"]

Array = NDArray[np.float64]
Method = Literal["rk4", "euler"]
METHODS: tuple[str, ...] = ("rk4", "euler")


def integrate(
    f: Callable[[float, Array], Array], t: float, x: Array, dt: float, *, method: Method = "rk4", substeps: int = 1
) -> Array:
    """Advance ``x' = f(t, x)`` over ``[t, t + dt)`` with ``substeps`` equal steps of RK4 or explicit Euler."""
    h = dt / substeps
    for i in range(substeps):
        ti = t + i * h
        if method == "rk4":
            k1 = f(ti, x)
            k2 = f(ti + 0.5 * h, x + 0.5 * h * k1)
            k3 = f(ti + 0.5 * h, x + 0.5 * h * k2)
            k4 = f(ti + h, x + h * k3)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        elif method == "euler":
            x = x + h * f(ti, x)
        else:
            raise ValueError(f"integration method {method!r}: expected one of {METHODS}")
    return x
