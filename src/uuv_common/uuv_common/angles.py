"""Angle helpers: every angle error in the stack goes through :func:`wrap`."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["wrap"]


def wrap(angle: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles to (-pi, pi].

    The paper's yaw error plot jumps by 300 deg because psi - psi_R is not wrapped (design brief, section 3).
    """
    a = np.asarray(angle, dtype=np.float64)
    w = np.mod(a + np.pi, 2.0 * np.pi) - np.pi  # [-pi, pi)
    return np.where(w == -np.pi, np.pi, w)
