"""Helpers shared by the core tests (imported by name; kept out of conftest.py so nothing collides with it)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "config" / "scenarios" / "paper_helix.yaml"
VEHICLE = REPO / "config" / "vehicles" / "do_pan_jiang_2004.yaml"

# The cores are plain Python packages under src/; if they are not installed (pip or colcon), put their
# source folders on sys.path so that `pytest test/cores` also works from a bare checkout.
# (A namespace "package" such as a test/uuv_sim/ folder on sys.path does not count as installed.)
for _pkg in ("uuv_common", "uuv_plant", "uuv_observer", "uuv_controller", "uuv_reference", "uuv_sim"):
    _spec = importlib.util.find_spec(_pkg)
    if _spec is None or _spec.origin is None:
        sys.modules.pop(_pkg, None)
        sys.path.insert(0, str(REPO / "src" / _pkg))

from uuv_common.model import VehicleParams  # noqa: E402

#: The design brief's nominal set (Do, Pan & Jiang 2004), written out here independently of config/.
NOMINAL = {
    "m11": 215.0, "m22": 265.0, "m33": 265.0, "m55": 80.0, "m66": 80.0,
    "Xu": 70.0, "Yv": 100.0, "Zw": 100.0, "Mq": 50.0, "Nr": 50.0,
    "Xuu": 100.0, "Yvv": 200.0, "Zww": 200.0, "Mqq": 100.0, "Nrr": 100.0,
    "BGzW": 36.3,
}


def random_params(rng: np.random.Generator) -> VehicleParams:
    """A parameter set whose coefficients all differ, so that a swapped index changes the result."""
    return VehicleParams(**{k: float(v * rng.uniform(0.3, 3.0)) for k, v in NOMINAL.items()})


def R_eq2(theta: float, psi: float) -> np.ndarray:
    """R^n_b of eq. (2), typed in from the paper."""
    ct, st, cp, sp = np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    return np.array([[cp * ct, -sp, cp * st], [sp * ct, cp, sp * st], [-st, 0.0, ct]])


def random_eta(rng: np.random.Generator, max_pitch: float = 1.3) -> np.ndarray:
    return np.array([*rng.uniform(-50, 50, 3), rng.uniform(-max_pitch, max_pitch), rng.uniform(-np.pi, np.pi)])


def random_nu(rng: np.random.Generator, scale: float = 1.5) -> np.ndarray:
    return rng.uniform(-scale, scale, 5) * np.array([1.0, 1.0, 1.0, 0.3, 0.3])
