"""Model terms of eqs. (1)-(4) and (52) (uuv_common.model) and angle wrapping (uuv_common.angles)."""

from __future__ import annotations

import numpy as np
import pytest
from cores_helpers import NOMINAL, R_eq2, random_eta, random_nu, random_params
from hypothesis import given, settings
from hypothesis import strategies as st

from uuv_common.angles import wrap
from uuv_common.model import (
    PERTURBED_NAMES,
    VehicleParams,
    body_to_ned,
    coriolis,
    current_body,
    damping,
    inverse_kinematics_matrix,
    kinematics_matrix,
    mass,
    ned_to_body,
    restoring,
    rotation,
    tau_5dof,
)

pitch = st.floats(-1.5, 1.5)
yaw = st.floats(-4 * np.pi, 4 * np.pi)
speed = st.floats(-3.0, 3.0)


def eta_of(theta: float, psi: float) -> np.ndarray:
    return np.array([1.0, -2.0, 3.0, theta, psi])


# --- R(Theta), eq. (2) --------------------------------------------------------------------------------


@given(pitch, yaw)
def test_rotation_is_orthonormal_with_det_one(theta: float, psi: float) -> None:
    R = rotation(eta_of(theta, psi))
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize(
    ("theta", "psi"), [(0.0, 0.0), (0.3, 0.0), (0.0, 0.7), (-0.4, 2.5), (1.2, -2.0), (-1.0, np.pi)]
)
def test_rotation_matches_eq2_entry_by_entry(theta: float, psi: float) -> None:
    np.testing.assert_allclose(rotation(eta_of(theta, psi)), R_eq2(theta, psi), atol=1e-15)


@given(pitch, yaw)
def test_rotation_is_yaw_then_pitch(theta: float, psi: float) -> None:
    """Independent of (2) as typed: R = Rz(psi) Ry(theta), the ZYX composition with roll = 0."""
    cz, sz, cy, sy = np.cos(psi), np.sin(psi), np.cos(theta), np.sin(theta)
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    np.testing.assert_allclose(rotation(eta_of(theta, psi)), Rz @ Ry, atol=1e-12)


def test_rotation_physical_directions() -> None:
    """NED/FRD: heading east (psi = 90 deg) the nose points east; nose up (theta > 0) it points up (-z)."""
    np.testing.assert_allclose(rotation(eta_of(0.0, np.pi / 2)) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(rotation(eta_of(0.0, np.pi / 2)) @ [0, 1, 0], [-1, 0, 0], atol=1e-15)
    nose = rotation(eta_of(0.2, 0.0)) @ [1, 0, 0]
    assert nose[2] < 0 and nose[0] > 0


def test_rotation_broadcasts_over_batches(rng: np.random.Generator) -> None:
    etas = np.stack([random_eta(rng) for _ in range(7)])
    Rs = rotation(etas)
    assert Rs.shape == (7, 3, 3)
    for e, R in zip(etas, Rs, strict=True):
        np.testing.assert_allclose(R, R_eq2(e[3], e[4]), atol=1e-15)


# --- J(eta), eqs. (1), (3), (16) ----------------------------------------------------------------------


@given(pitch, yaw)
def test_J_and_its_inverse_invert_each_other(theta: float, psi: float) -> None:
    eta = eta_of(theta, psi)
    J, Jinv = kinematics_matrix(eta), inverse_kinematics_matrix(eta)
    np.testing.assert_allclose(J @ Jinv, np.eye(5), atol=1e-9)
    np.testing.assert_allclose(Jinv @ J, np.eye(5), atol=1e-9)
    np.testing.assert_allclose(Jinv, np.linalg.inv(J), atol=1e-9 / np.cos(theta))


@given(pitch, yaw)
def test_J_is_blockdiag_R_T(theta: float, psi: float) -> None:
    """Eqs. (1), (3): J = blockdiag(R, diag(1, 1/cos theta)), no coupling between the blocks."""
    J = kinematics_matrix(eta_of(theta, psi))
    expected = np.zeros((5, 5))
    expected[:3, :3] = R_eq2(theta, psi)
    expected[3, 3] = 1.0
    expected[4, 4] = 1.0 / np.cos(theta)
    np.testing.assert_allclose(J, expected, atol=1e-12)


def test_componentwise_transforms_equal_the_matrices(rng: np.random.Generator) -> None:
    """body_to_ned / ned_to_body (no matrix formed) are J nu and J^-1 y, also over a batch."""
    etas = np.stack([random_eta(rng) for _ in range(6)])
    nus = np.stack([random_nu(rng) for _ in range(6)])
    np.testing.assert_allclose(
        body_to_ned(etas, nus), np.einsum("kij,kj->ki", kinematics_matrix(etas), nus), atol=1e-12
    )
    np.testing.assert_allclose(
        ned_to_body(etas, nus), np.einsum("kij,kj->ki", inverse_kinematics_matrix(etas), nus), atol=1e-12
    )
    np.testing.assert_allclose(ned_to_body(etas, body_to_ned(etas, nus)), nus, atol=1e-12)


def test_J_gives_the_euler_rate_kinematics() -> None:
    """theta' = q and psi' = r / cos(theta) (eq. 3); p' = R nu (eq. 1) written out."""
    theta, psi = 0.4, -1.1
    u, v, w, q, r = 1.2, -0.3, 0.2, 0.05, 0.07
    eta_dot = kinematics_matrix(eta_of(theta, psi)) @ np.array([u, v, w, q, r])
    ct, s_t, cp, sp = np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    x_dot = u * cp * ct - v * sp + w * cp * s_t
    y_dot = u * sp * ct + v * cp + w * sp * s_t
    z_dot = -u * s_t + w * ct
    np.testing.assert_allclose(eta_dot, [x_dot, y_dot, z_dot, q, r / ct], atol=1e-15)


# --- C(nu) nu, eq. (4) --------------------------------------------------------------------------------


@settings(max_examples=200)
@given(speed, speed, speed, speed, speed, st.integers(0, 2**32 - 1))
def test_coriolis_is_power_neutral(u: float, v: float, w: float, q: float, r: float, seed: int) -> None:
    p = random_params(np.random.default_rng(seed))
    nu = np.array([u, v, w, q, r])
    c = coriolis(nu, p)
    scale = max(1.0, float(np.max(np.abs(c)) * np.max(np.abs(nu))))
    assert abs(float(nu @ c)) <= 1e-12 * scale


def test_coriolis_components_match_eq4(rng: np.random.Generator) -> None:
    """M nu' = -C(nu) nu + ...: the negated coriolis term is the right-hand side of (4) written out."""
    for _ in range(20):
        p = random_params(rng)
        u, v, w, q, r = nu = random_nu(rng)
        rhs = np.array(
            [
                p.m22 * v * r - p.m33 * w * q,  # m11 u'
                -p.m11 * u * r,  # m22 v'
                p.m11 * u * q,  # m33 w'
                (p.m33 - p.m11) * u * w,  # m55 q'
                (p.m11 - p.m22) * u * v,  # m66 r'
            ]
        )
        np.testing.assert_allclose(-coriolis(nu, p), rhs, rtol=1e-12, atol=1e-12)


def test_coriolis_is_a_skew_symmetric_matrix_times_nu(rng: np.random.Generator) -> None:
    """One skew-symmetric C(nu) (in m_ii form) reproduces the term: the structure the observer proof uses."""
    p = random_params(rng)
    u, v, w, _, _ = nu = random_nu(rng)
    C = np.array(
        [
            [0, 0, 0, p.m33 * w, -p.m22 * v],
            [0, 0, 0, 0, p.m11 * u],
            [0, 0, 0, -p.m11 * u, 0],
            [-p.m33 * w, 0, p.m11 * u, 0, 0],
            [p.m22 * v, -p.m11 * u, 0, 0, 0],
        ]
    )
    np.testing.assert_allclose(C, -C.T)
    np.testing.assert_allclose(coriolis(nu, p), C @ nu, rtol=1e-12, atol=1e-12)


# --- D(nu) nu, g(eta), M, tau -------------------------------------------------------------------------


def test_damping_matches_eq4(rng: np.random.Generator) -> None:
    for _ in range(20):
        p = random_params(rng)
        u, v, w, q, r = nu = random_nu(rng)
        expected = [
            p.Xu * u + p.Xuu * u * abs(u),
            p.Yv * v + p.Yvv * v * abs(v),
            p.Zw * w + p.Zww * w * abs(w),
            p.Mq * q + p.Mqq * q * abs(q),
            p.Nr * r + p.Nrr * r * abs(r),
        ]
        np.testing.assert_allclose(damping(nu, p), expected, rtol=1e-12)


@given(speed, speed, speed, speed, speed)
def test_damping_is_odd_and_dissipative(u: float, v: float, w: float, q: float, r: float) -> None:
    p = VehicleParams(**NOMINAL)
    nu = np.array([u, v, w, q, r])
    d = damping(nu, p)
    np.testing.assert_allclose(damping(-nu, p), -d)
    assert np.all(d * nu >= 0.0)  # every DOF: the drag opposes the motion (|x| x, not x^2)


def test_restoring_torque_opposes_pitch() -> None:
    """(4): m55 q' = ... - (zG W - zB B) sin(theta): nose up (theta > 0) gives a nose-down torque."""
    p = VehicleParams(**NOMINAL)
    for theta in (0.3, -0.3):
        g = restoring(eta_of(theta, 1.0), p)
        np.testing.assert_allclose(g, [0, 0, 0, 36.3 * np.sin(theta), 0])
        torque_on_vehicle = -g[3]  # the term enters M nu' with a minus sign
        assert np.sign(torque_on_vehicle) == -np.sign(theta)


def test_mass_and_tau_layout() -> None:
    p = VehicleParams(**NOMINAL)
    np.testing.assert_array_equal(mass(p), [215, 265, 265, 80, 80])
    np.testing.assert_array_equal(tau_5dof(np.array([1.0, 5.0, 6.0])), [1, 0, 0, 5, 6])
    np.testing.assert_array_equal(tau_5dof(np.array([[1.0, 5.0, 6.0]] * 2)), [[1, 0, 0, 5, 6]] * 2)


# --- current, eq. (52) --------------------------------------------------------------------------------


@given(pitch, yaw)
def test_current_body_is_R_transpose_times_current(theta: float, psi: float) -> None:
    vc_n = np.array([0.375, 0.6495, 0.1])
    nu_c = current_body(eta_of(theta, psi), vc_n)
    np.testing.assert_allclose(nu_c[:3], R_eq2(theta, psi).T @ vc_n, atol=1e-12)
    np.testing.assert_array_equal(nu_c[3:], [0.0, 0.0])


def test_current_body_directions() -> None:
    """Heading along the current it is all surge; heading east, a north current is on the port side (-y)."""
    vc_n = 0.75 * np.array([np.cos(np.pi / 3), np.sin(np.pi / 3), 0.0])
    np.testing.assert_allclose(current_body(eta_of(0.0, np.pi / 3), vc_n), [0.75, 0, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(
        current_body(eta_of(0.0, np.pi / 2), np.array([0.5, 0, 0])), [0, -0.5, 0, 0, 0], atol=1e-15
    )


# --- parameters --------------------------------------------------------------------------------------


def test_vehicle_params_validate() -> None:
    with pytest.raises(ValueError, match=r"m11 = -1\.0"):
        VehicleParams(**{**NOMINAL, "m11": -1.0})
    with pytest.raises(ValueError, match="Nrr = nan"):
        VehicleParams(**{**NOMINAL, "Nrr": float("nan")})
    VehicleParams(**{**NOMINAL, "BGzW": -1.0})  # sign of zG W - zB B is not constrained


def test_perturbed_scales_only_the_named_coefficients() -> None:
    p = VehicleParams(**NOMINAL)
    t = p.perturbed({"m11": 0.2, "Yvv": -0.1})
    assert t.m11 == pytest.approx(215 * 1.2) and t.Yvv == pytest.approx(200 * 0.9)
    assert {k: v for k, v in t.as_dict().items() if k not in ("m11", "Yvv")} == {
        k: v for k, v in p.as_dict().items() if k not in ("m11", "Yvv")
    }
    assert "BGzW" not in PERTURBED_NAMES and len(PERTURBED_NAMES) == 15
    with pytest.raises(ValueError, match="BGzW"):
        p.perturbed({"BGzW": 0.1})
    mass(p), damping(np.ones(5), p)  # fill any per-instance caches of the nominal set first
    np.testing.assert_allclose(mass(t), [215 * 1.2, 265, 265, 80, 80])  # no stale cache after perturbing
    np.testing.assert_allclose(damping(np.ones(5), t), [170, 100 + 180, 300, 150, 150])


# --- wrap --------------------------------------------------------------------------------------------


@given(st.floats(-1e4, 1e4))
def test_wrap_range_and_equivalence(a: float) -> None:
    w = float(wrap(a))
    assert -np.pi < w <= np.pi
    k = (a - w) / (2 * np.pi)
    assert abs(k - round(k)) < 1e-9


@pytest.mark.parametrize(
    ("a", "expected"),
    [(np.pi, np.pi), (-np.pi, np.pi), (3 * np.pi, np.pi), (-3 * np.pi, np.pi), (0.0, 0.0), (6.2, 6.2 - 2 * np.pi),
     (-6.2, 2 * np.pi - 6.2), (1.0, 1.0)],
)
def test_wrap_edges(a: float, expected: float) -> None:
    assert float(wrap(a)) == pytest.approx(expected, abs=1e-12)
