"""Frame conventions and the pose <-> quaternion mapping (uuv_common.frames), checked against eq. (2)."""

from __future__ import annotations

import numpy as np
import pytest
from cores_helpers import R_eq2
from hypothesis import given
from hypothesis import strategies as st

from uuv_common.frames import BODY_FRAME, WORLD_FRAME, euler_from_quaternion, quaternion_from_euler, through_quaternion

pitch = st.floats(-1.5, 1.5)
yaw = st.floats(-np.pi, np.pi)


def matrix_of(q: tuple[float, float, float, float]) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w), the standard Hamilton formula."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_frame_names_follow_the_contract() -> None:
    assert (WORLD_FRAME, BODY_FRAME) == ("world_ned", "base_link_frd")


@given(pitch, yaw)
def test_quaternion_is_unit_and_rotates_as_eq2(theta: float, psi: float) -> None:
    q = quaternion_from_euler(theta, psi)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(matrix_of(q), R_eq2(theta, psi), atol=1e-12)


@given(pitch, yaw)
def test_quaternion_round_trip(theta: float, psi: float) -> None:
    th, ps = euler_from_quaternion(*quaternion_from_euler(theta, psi))
    assert th == pytest.approx(theta, abs=1e-9)
    assert abs(np.angle(np.exp(1j * (ps - psi)))) < 1e-9  # equal modulo 2 pi (psi = -pi comes back as pi)
    assert (th, ps) == through_quaternion(theta, psi)


def test_quaternion_of_known_attitudes() -> None:
    np.testing.assert_allclose(quaternion_from_euler(0.0, 0.0), (0, 0, 0, 1))
    s = np.sqrt(0.5)
    np.testing.assert_allclose(quaternion_from_euler(0.0, np.pi / 2), (0, 0, s, s), atol=1e-15)  # yaw about +z (down)
    np.testing.assert_allclose(quaternion_from_euler(np.pi / 2, 0.0), (0, s, 0, s), atol=1e-15)  # pitch about +y


def test_euler_from_a_slightly_denormalised_quaternion_stays_defined() -> None:
    th, _ = euler_from_quaternion(0.0, 0.7072, 0.0, 0.7072)  # 2 (w y - z x) = 1.0003: clipped, not NaN
    assert th == pytest.approx(np.pi / 2)
