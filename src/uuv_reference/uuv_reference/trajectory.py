"""Smooth reference trajectories p_R(t) with exact derivatives.

Each axis is a sum of terms: polynomials ``sum c_k t^k`` and sinusoids ``A sin(omega t + phase)``.
The helix (53) and a straight line are such sums, and so is any trajectory a user writes in YAML,
so new trajectories need no code. Derivatives are computed in closed form, never by differences.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["Axis", "Polynomial", "Sinusoid", "Trajectory", "helix", "line"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Polynomial:
    """``sum_k coeffs[k] t^k``."""

    coeffs: tuple[float, ...]

    def derivative(self, t: float, order: int) -> float:
        c = np.array(self.coeffs, dtype=np.float64)
        for _ in range(order):
            c = c[1:] * np.arange(1, len(c)) if len(c) > 1 else np.zeros(1)
        return float(np.polynomial.polynomial.polyval(t, c))


@dataclass(frozen=True)
class Sinusoid:
    """``amplitude sin(omega t + phase)``."""

    amplitude: float
    omega: float
    phase: float = 0.0

    def derivative(self, t: float, order: int) -> float:
        return float(self.amplitude * self.omega**order * np.sin(self.omega * t + self.phase + order * np.pi / 2))


Term = Polynomial | Sinusoid


@dataclass(frozen=True)
class Axis:
    """One coordinate of p_R(t) as a sum of terms."""

    terms: tuple[Term, ...]

    def derivative(self, t: float, order: int) -> float:
        return float(sum(term.derivative(t, order) for term in self.terms))


@dataclass(frozen=True)
class Trajectory:
    """p_R(t) = [x_R, y_R, z_R](t) in {n} (NED)."""

    x: Axis
    y: Axis
    z: Axis

    def derivatives(self, t: float, order: int = 2) -> Array:
        """Rows 0..order: p_R, p_R', p_R'', ... at time t, shape ``(order + 1, 3)``."""
        return np.array([[a.derivative(t, k) for a in (self.x, self.y, self.z)] for k in range(order + 1)])


def helix(*, radius: float = 100.0, omega: float = 0.01, climb: float = 0.1, z0: float = 0.6) -> Trajectory:
    """The helix of eq. (53): x = R sin(w t), y = R cos(w t), z = climb t + z0."""
    return Trajectory(
        x=Axis((Sinusoid(radius, omega, 0.0),)),
        y=Axis((Sinusoid(radius, omega, np.pi / 2),)),
        z=Axis((Polynomial((z0, climb)),)),
    )


def line(*, start: tuple[float, float, float], velocity: tuple[float, float, float]) -> Trajectory:
    """A straight line p_R(t) = start + velocity t (e.g. a steady descent)."""
    return Trajectory(*(Axis((Polynomial((s, v)),)) for s, v in zip(start, velocity, strict=True)))
