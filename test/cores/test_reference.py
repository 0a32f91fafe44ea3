"""Reference trajectories and eqs. (5), (10), (14) (uuv_reference)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from cores_helpers import SCENARIO, VEHICLE, R_eq2

from uuv_common.angles import wrap
from uuv_common.config import load_scenario
from uuv_reference.reference import check_feasible, reference_state
from uuv_reference.trajectory import Axis, Polynomial, Sinusoid, Trajectory, helix, line
from uuv_sim.setup_run import trajectory_of

OMEGA = 0.01


def custom_wiggle() -> Trajectory:
    """A trajectory whose pitch and yaw both vary (yaw goes all the way round): an ellipse with a wavy dive."""
    return Trajectory(
        x=Axis((Sinusoid(40.0, 0.04),)),
        y=Axis((Sinusoid(25.0, 0.04, np.pi / 2),)),
        z=Axis((Sinusoid(3.0, 0.07), Polynomial((2.0, 0.05)))),
    )


# --- the helix (53) ----------------------------------------------------------------------------------


@pytest.mark.parametrize("t", [0.0, 13.7, 100 * np.pi, 400.0])
def test_helix_is_eq53_and_its_derivatives_equal_finite_differences(t: float) -> None:
    traj = helix()
    p, dp, ddp = traj.derivatives(t, 2)
    np.testing.assert_allclose(p, [100 * np.sin(OMEGA * t), 100 * np.cos(OMEGA * t), 0.1 * t + 0.6], atol=1e-12)
    h = 1e-3
    fd1 = (traj.derivatives(t + h, 0)[0] - traj.derivatives(t - h, 0)[0]) / (2 * h)
    fd2 = (traj.derivatives(t + h, 1)[1] - traj.derivatives(t - h, 1)[1]) / (2 * h)
    np.testing.assert_allclose(dp, fd1, atol=1e-7)
    np.testing.assert_allclose(ddp, fd2, atol=1e-9)
    np.testing.assert_allclose(dp, [np.cos(OMEGA * t), -np.sin(OMEGA * t), 0.1], atol=1e-12)


def test_helix_speed_pitch_and_rates() -> None:
    """u_R = sqrt(1 + 0.01) = 1.005 m/s; descending (z up in NED) means nose down: theta_R = -atan(0.1);
    psi_R' = -omega, so r_R = psi_R' cos(theta_R) (14) and q_R = 0."""
    for t in (0.0, 50.0, 777.0):
        ref = reference_state(helix(), t)
        assert ref.u == pytest.approx(np.sqrt(1.01)) and ref.u == pytest.approx(1.005, abs=5e-4)
        assert ref.theta == pytest.approx(-np.arctan(0.1))
        assert ref.theta < 0
        assert ref.q == pytest.approx(0.0, abs=1e-15)
        assert ref.r == pytest.approx(-OMEGA * np.cos(np.arctan(0.1)), rel=1e-12)


def test_helix_yaw_goes_round_the_full_circle() -> None:
    """psi_R = atan2(y', x') = -omega t (mod 2 pi): every quadrant, never the half-circle of arctan(y'/x')."""
    for t in np.linspace(0.0, 2 * np.pi / OMEGA, 401):
        psi = reference_state(helix(), float(t)).psi
        assert -np.pi <= psi <= np.pi
        assert abs(float(wrap(psi + OMEGA * t))) < 1e-9
    quadrants = {25 * np.pi: -np.pi / 4, 75 * np.pi: -3 * np.pi / 4, 125 * np.pi: 3 * np.pi / 4, 175 * np.pi: np.pi / 4}
    for t, expected in quadrants.items():
        assert reference_state(helix(), t).psi == pytest.approx(expected, abs=1e-9)
    assert abs(float(wrap(reference_state(helix(), 100 * np.pi).psi - np.pi))) < 1e-9


@pytest.mark.parametrize(
    ("vx", "vy", "psi"), [(1, 1, np.pi / 4), (-1, 1, 3 * np.pi / 4), (-1, -1, -3 * np.pi / 4), (1, -1, -np.pi / 4)]
)
def test_line_heading_in_each_quadrant(vx: float, vy: float, psi: float) -> None:
    ref = reference_state(line(start=(1.0, 2.0, 3.0), velocity=(vx, vy, -0.2)), 5.0)
    assert ref.psi == pytest.approx(psi)
    assert ref.theta == pytest.approx(np.arctan(0.2 / np.sqrt(2)))  # climbing (z' < 0): nose up
    assert ref.u == pytest.approx(np.sqrt(2.04))
    assert ref.q == 0.0 and ref.r == 0.0
    np.testing.assert_allclose(ref.p, [1 + 5 * vx, 2 + 5 * vy, 2.0])


@pytest.mark.parametrize("traj", [helix(), custom_wiggle(), line(start=(0, 0, 0), velocity=(0.3, -1.0, 0.4))])
def test_desired_attitude_points_the_nose_along_the_path(traj: Trajectory) -> None:
    """(10) with (2): R(theta_R, psi_R) e_1 is the unit tangent p_R' / u_R (zero sideslip and attack)."""
    for t in np.linspace(0, 300, 31):
        ref = reference_state(traj, float(t))
        tangent = traj.derivatives(float(t), 1)[1]
        np.testing.assert_allclose(R_eq2(ref.theta, ref.psi)[:, 0], tangent / ref.u, atol=1e-12)
        assert ref.u == pytest.approx(np.linalg.norm(tangent))


def test_desired_rates_eq14_equal_the_derivatives_of_eq10() -> None:
    """q_R = theta_R' and r_R = psi_R' cos(theta_R), by central differences of (10) (psi_R unwrapped)."""
    traj = custom_wiggle()
    h = 1e-4
    qs, rs = [], []
    for t in np.linspace(1.0, 300.0, 300):
        a, c, b = (reference_state(traj, float(t + d)) for d in (-h, 0.0, h))
        theta_dot = (b.theta - a.theta) / (2 * h)
        psi_dot = float(wrap(b.psi - a.psi)) / (2 * h)
        assert c.q == pytest.approx(theta_dot, abs=1e-7)
        assert c.r == pytest.approx(psi_dot * np.cos(c.theta), abs=1e-7)
        qs.append(c.q)
        rs.append(c.r)
    assert np.ptp(qs) > 1e-2 and np.ptp(rs) > 1e-2  # the case exercises both rates
    psis = [reference_state(traj, float(t)).psi for t in np.linspace(0, 2 * np.pi / 0.04, 100)]
    assert min(psis) < -3.0 and max(psis) > 3.0  # and yaw crosses +/-pi


def test_no_horizontal_speed_is_rejected() -> None:
    with pytest.raises(ValueError, match=r"no horizontal speed at t = 2\.000 s"):
        reference_state(line(start=(0, 0, 0), velocity=(0, 0, 1.0)), 2.0)


# --- trajectories from terms and from YAML -----------------------------------------------------------


def test_polynomial_and_sinusoid_derivatives() -> None:
    p = Polynomial((1.0, 2.0, 0.5, -0.1))
    t = 2.0
    assert [p.derivative(t, k) for k in range(5)] == pytest.approx(
        [1 + 2 * t + 0.5 * t**2 - 0.1 * t**3, 2 + t - 0.3 * t**2, 1 - 0.6 * t, -0.6, 0.0]
    )
    s = Sinusoid(3.0, 0.2, 0.1)
    a = 0.2 * t + 0.1
    assert [s.derivative(t, k) for k in range(4)] == pytest.approx(
        [3 * np.sin(a), 0.6 * np.cos(a), -0.12 * np.sin(a), -0.024 * np.cos(a)]
    )


def write_scenario(tmp_path: Path, **changes: object) -> Path:
    data = yaml.safe_load(SCENARIO.read_text())
    data["vehicle"]["file"] = str(VEHICLE)
    data.update(changes)
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_custom_trajectory_from_yaml(tmp_path: Path) -> None:
    reference = {
        "type": "custom",
        "x": [{"kind": "poly", "coeffs": [1.0, 2.0, 0.5]}],
        "y": [{"kind": "sin", "amplitude": 3.0, "omega": 0.2, "phase": 0.1}, {"kind": "poly", "coeffs": [0.0, 1.0]}],
        "z": [{"kind": "poly", "coeffs": [5.0]}],
    }
    traj = trajectory_of(load_scenario(write_scenario(tmp_path, reference=reference)))
    t = 2.0
    a = 0.2 * t + 0.1
    np.testing.assert_allclose(
        traj.derivatives(t, 2),
        [
            [1 + 2 * t + 0.5 * t**2, 3 * np.sin(a) + t, 5.0],
            [2 + t, 0.6 * np.cos(a) + 1, 0.0],
            [1.0, -0.12 * np.sin(a), 0.0],
        ],
        atol=1e-12,
    )


def test_line_and_helix_from_yaml(tmp_path: Path) -> None:
    traj = trajectory_of(load_scenario(write_scenario(tmp_path, reference={"type": "line", "start": [1, 2, 3],
                                                                          "velocity": [0.5, 0.0, 0.1]})))
    np.testing.assert_allclose(traj.derivatives(4.0, 1), [[3.0, 2.0, 3.4], [0.5, 0.0, 0.1]])
    traj = trajectory_of(load_scenario(SCENARIO))
    np.testing.assert_allclose(traj.derivatives(10.0, 2), helix().derivatives(10.0, 2))


# --- feasibility (5) ---------------------------------------------------------------------------------


def test_the_paper_helix_is_feasible() -> None:
    assert check_feasible(helix(), duration=1000.0, min_turn_radius=10.0, max_pitch=np.deg2rad(30.0)).ok


def circle(radius: float, speed: float = 1.0) -> Trajectory:
    w = speed / radius
    flat = Axis((Polynomial((0.0,)),))
    return Trajectory(Axis((Sinusoid(radius, w),)), Axis((Sinusoid(radius, w, np.pi / 2),)), flat)


def test_too_tight_a_circle_is_rejected() -> None:
    res = check_feasible(circle(5.0), duration=100.0, min_turn_radius=10.0, max_pitch=np.deg2rad(30.0))
    assert not res.ok and res.first_violation == 0.0
    assert "curvature 0.2 1/m exceeds 1/xi_m = 0.1 1/m" in res.reason
    assert check_feasible(circle(10.0), duration=100.0, min_turn_radius=10.0, max_pitch=np.deg2rad(30.0)).ok
    assert not check_feasible(circle(9.9), duration=100.0, min_turn_radius=10.0, max_pitch=np.deg2rad(30.0)).ok


def test_too_steep_a_line_is_rejected() -> None:
    res = check_feasible(line(start=(0, 0, 0), velocity=(1.0, 0.0, 1.0)), duration=10.0, min_turn_radius=10.0,
                         max_pitch=np.deg2rad(30.0))
    assert not res.ok and res.first_violation == 0.0
    assert "climb slope 45.00 deg exceeds theta_max = 30.00 deg" in res.reason
    ok = check_feasible(line(start=(0, 0, 0), velocity=(1.0, 0.0, -0.5)), duration=10.0, min_turn_radius=10.0,
                        max_pitch=np.deg2rad(30.0))
    assert ok.ok  # 26.6 deg, climbing


def test_first_violation_time_of_a_steepening_dive() -> None:
    """x = t, z = 0.01 t^2: slope 0.02 t exceeds tan(30 deg) after t = 28.87 s; first grid point 28.9 s."""
    traj = Trajectory(Axis((Polynomial((0.0, 1.0)),)), Axis((Polynomial((0.0,)),)), Axis((Polynomial((0, 0, 0.01)),)))
    res = check_feasible(traj, duration=100.0, min_turn_radius=10.0, max_pitch=np.deg2rad(30.0), dt=0.1)
    assert not res.ok
    assert res.first_violation == pytest.approx(28.9, abs=1e-9)
    assert "climb slope" in res.reason


def test_first_violation_time_of_a_tightening_turn() -> None:
    """x = t, y = c t^3: K = 6 c t / (1 + 9 c^2 t^4)^1.5, evaluated here in closed form on the same grid."""
    c, xi = 1e-3, 25.0
    traj = Trajectory(Axis((Polynomial((0.0, 1.0)),)), Axis((Polynomial((0, 0, 0, c)),)), Axis((Polynomial((0.0,)),)))
    grid = np.arange(0.0, 50.05, 0.1)
    K = 6 * c * grid / (1 + 9 * c**2 * grid**4) ** 1.5
    expected = grid[np.argmax(1 / xi < K)]
    assert 5.0 < expected < 20.0
    res = check_feasible(traj, duration=50.0, min_turn_radius=xi, max_pitch=np.deg2rad(30.0), dt=0.1)
    assert not res.ok and res.first_violation == pytest.approx(expected, abs=1e-9)
    assert "curvature" in res.reason


def test_vertical_motion_is_infeasible() -> None:
    res = check_feasible(line(start=(0, 0, 0), velocity=(0, 0, 1.0)), duration=1.0, min_turn_radius=10.0,
                         max_pitch=np.deg2rad(30.0))
    assert not res.ok and "horizontal speed is zero" in res.reason
