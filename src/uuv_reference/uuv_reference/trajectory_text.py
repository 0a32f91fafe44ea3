"""A trajectory as three short strings (one per axis), exact in both directions.

Each axis is a sum of terms, written in order: ``poly(c0, c1, ...)`` is ``sum c_k t^k`` and
``sin(A, omega, phase)`` is ``A sin(omega t + phase)``; e.g. the helix (53) is
``x = "sin(100.0, 0.01, 0.0)"``, ``y = "sin(100.0, 0.01, 1.5707963267948966)"``, ``z = "poly(0.6, 0.1)"``.
Numbers are written with ``repr`` so that parsing gives back the same doubles: this is how the reference
node receives, as ROS parameters, exactly the trajectory the offline runner evaluates.
"""

from __future__ import annotations

import math
import re

from uuv_reference.trajectory import Axis, Polynomial, Sinusoid, Trajectory

__all__ = ["axis_from_text", "axis_to_text", "trajectory_from_text", "trajectory_to_text"]

_TERM = re.compile(r"\s*(poly|sin)\s*\(([^()]*)\)\s*(\+|$)")


def axis_to_text(axis: Axis) -> str:
    parts = []
    for term in axis.terms:
        if isinstance(term, Polynomial):
            parts.append("poly(" + ", ".join(repr(float(c)) for c in term.coeffs) + ")")
        else:
            parts.append(f"sin({float(term.amplitude)!r}, {float(term.omega)!r}, {float(term.phase)!r})")
    return " + ".join(parts)


def axis_from_text(text: str) -> Axis:
    terms: list[Polynomial | Sinusoid] = []
    pos = 0
    while pos < len(text):
        m = _TERM.match(text, pos)
        if m is None or m.end() == pos:
            raise ValueError(f"trajectory axis {text!r}: cannot read a term at character {pos}; expected "
                             "'poly(c0, c1, ...)' or 'sin(A, omega, phase)' joined by '+'")
        try:
            numbers = tuple(float(v) for v in m.group(2).split(","))
        except ValueError as err:
            raise ValueError(f"trajectory axis {text!r}: {m.group(0).strip()!r}: {err}") from err
        if not all(math.isfinite(v) for v in numbers):
            raise ValueError(f"trajectory axis {text!r}: {m.group(0).strip()!r}: expected finite numbers")
        if m.group(1) == "sin":
            if len(numbers) != 3:
                raise ValueError(f"trajectory axis {text!r}: sin takes (A, omega, phase), got {len(numbers)} numbers")
            terms.append(Sinusoid(*numbers))
        else:
            terms.append(Polynomial(numbers))
        pos = m.end()
        if m.group(3) == "" and pos < len(text):
            raise ValueError(f"trajectory axis {text!r}: unexpected text at character {pos}")
    if not terms:
        raise ValueError("trajectory axis is empty: expected at least one term")
    return Axis(tuple(terms))


def trajectory_to_text(traj: Trajectory) -> tuple[str, str, str]:
    return axis_to_text(traj.x), axis_to_text(traj.y), axis_to_text(traj.z)


def trajectory_from_text(x: str, y: str, z: str) -> Trajectory:
    return Trajectory(axis_from_text(x), axis_from_text(y), axis_from_text(z))
