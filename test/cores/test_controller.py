"""Bioinspired backstepping + integral SMC, eqs. (9), (11), (32), (35), (36), (39)-(44) (uuv_controller)."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest
from cores_helpers import NOMINAL, SCENARIO, R_eq2, random_eta, random_nu
from hypothesis import given, settings
from hypothesis import strategies as st

from uuv_common.angles import wrap
from uuv_common.config import load_scenario
from uuv_common.model import VehicleParams, coriolis, damping, mass, restoring, tau_5dof
from uuv_controller.controller import (
    ControllerParams,
    control,
    initial_state,
    shunting_filter,
    sig,
    step,
    tracking_errors,
    virtual_control,
)
from uuv_plant import plant
from uuv_reference.reference import reference_state
from uuv_reference.trajectory import helix
from uuv_sim.setup_run import build_setup

nonneg = st.floats(0.0, 5.0)
inputs = st.floats(-100.0, 100.0)


def params(bound: float = 0.2, **kw: object) -> ControllerParams:
    base: dict[str, object] = {
        "vehicle": VehicleParams(**NOMINAL), "kx": 0.6, "ktheta": 4.9, "kpsi": 3.9, "A": np.array([1.0, 1.0, 1.0]),
        "B": np.array([2.005, 1.0, 1.0]), "D": np.array([1.0, 1.0, 1.0]), "lam": np.array([0.8, 0.7, 0.6]),
        "alpha": np.array([0.1, 0.12, 0.2]), "eta_reach": np.array([0.1, 0.8, 0.5]), "bound": bound,
    }
    base.update(kw)
    return ControllerParams(**base)  # type: ignore[arg-type]


def random_ref(rng: np.random.Generator, eta: np.ndarray) -> np.ndarray:
    return np.array([*(eta[:3] + rng.uniform(-5, 5, 3)), rng.uniform(-0.5, 0.5), rng.uniform(-np.pi, np.pi),
                     rng.uniform(0.5, 2.0), rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1)])


# --- the shunting filter (35) ------------------------------------------------------------------------


@given(inputs, nonneg, nonneg, nonneg)
def test_filter_points_inward_at_its_bounds(delta: float, A: float, B: float, D: float) -> None:
    """At delta* = B the rate is <= 0 and at delta* = -D it is >= 0, for any input: [-D, B] is invariant."""
    a, b, d = np.array([A]), np.array([B]), np.array([D])
    assert shunting_filter(b, np.array([delta]), a, b, d)[0] <= 1e-12
    assert shunting_filter(-d, np.array([delta]), a, b, d)[0] >= -1e-12


@settings(max_examples=100)
@given(st.lists(inputs, min_size=1, max_size=300), st.floats(0.0, 2.0), nonneg, nonneg, st.floats(0.0, 1.0))
def test_filter_output_stays_in_bounds_for_any_input_sequence(
    seq: list[float], A: float, B: float, D: float, start: float
) -> None:
    dt = 0.005  # Euler keeps the bounds while dt (A + |delta|) <= 1
    a, b, d = np.array([A]), np.array([B]), np.array([D])
    x = -d + start * (b + d)
    for delta in seq:
        for _ in range(3):  # hold each input a few steps
            x = x + dt * shunting_filter(x, np.array([delta]), a, b, d)
            assert -D - 1e-12 <= x[0] <= B + 1e-12


def test_filter_is_eq35_written_out(rng: np.random.Generator) -> None:
    for _ in range(50):
        A, B, D = rng.uniform(0, 3, (3, 3))
        ds, dl = rng.uniform(-2, 2, 3), rng.uniform(-5, 5, 3)
        f, g = np.maximum(dl, 0), np.maximum(-dl, 0)
        np.testing.assert_allclose(shunting_filter(ds, dl, A, B, D), -A * ds + (B - ds) * f - (D + ds) * g)


@given(inputs, st.floats(-3.0, 3.0), nonneg, nonneg)
def test_filter_with_B_equal_D_reduces_to_eq47(delta: float, ds: float, A: float, B: float) -> None:
    got = shunting_filter(np.array([ds]), np.array([delta]), np.array([A]), np.array([B]), np.array([B]))[0]
    assert got == pytest.approx(-(A + abs(delta)) * ds + B * delta, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("delta", [1.005, 0.3, -0.4, 5.0])
def test_filter_steady_state(delta: float) -> None:
    """Constant input: delta* -> B delta / (A + delta) (delta > 0), -D |delta| / (A + |delta|) (delta < 0)."""
    A, B, D = np.array([1.0]), np.array([2.005]), np.array([0.7])
    x = np.zeros(1)
    for _ in range(20000):
        x = x + 0.005 * shunting_filter(x, np.array([delta]), A, B, D)
    expected = B[0] * delta / (A[0] + delta) if delta > 0 else -D[0] * abs(delta) / (A[0] + abs(delta))
    assert x[0] == pytest.approx(expected, rel=1e-9)


def test_printed_filter_gains_cap_the_surge_command_below_the_helix_speed() -> None:
    """Printed A = 0.08, B = 0.5: whatever delta_u, delta*_u < B = 0.5 m/s < u_R = 1.005 m/s."""
    x = np.zeros(1)
    for _ in range(5000):
        x = x + 0.01 * shunting_filter(x, np.array([50.0]), np.array([0.08]), np.array([0.5]), np.array([0.3]))
    assert 0.49 < x[0] <= 0.5


# --- sig, errors (9), (11), virtual laws (32) --------------------------------------------------------


def test_sig() -> None:
    np.testing.assert_allclose(sig(np.array([-4.0, 0.0, 9.0]), np.array([0.5, 0.5, 0.5])), [-2.0, 0.0, 3.0])
    np.testing.assert_allclose(sig(np.array([-0.3, 0.2]), np.array([1.0, 1.0])), [-0.3, 0.2])
    np.testing.assert_allclose(sig(np.array([-0.5, 0.5]), np.array([1.5, 1.5])), [-(0.5**1.5), 0.5**1.5])


def test_tracking_errors_are_body_frame_and_wrapped() -> None:
    """Heading east with the reference 1 m north: the reference is to port, so p_e^b = p - p_R = (0, +1, 0)."""
    eta = np.array([0.0, 0.0, 5.0, 0.0, np.pi / 2])
    ref = np.array([1.0, 0.0, 5.0, 0.0, np.pi / 2, 1.0, 0.0, 0.0])
    np.testing.assert_allclose(tracking_errors(eta, ref), [0, 1, 0, 0, 0], atol=1e-15)
    eta = np.array([0.0, 0.0, 5.0, 0.1, 3.1])
    ref = np.array([0.0, 0.0, 5.0, -0.1, -3.1, 1.0, 0.0, 0.0])
    np.testing.assert_allclose(tracking_errors(eta, ref)[3:], [0.2, 6.2 - 2 * np.pi], atol=1e-12)


def test_tracking_errors_written_out(rng: np.random.Generator) -> None:
    for _ in range(50):
        eta = random_eta(rng)
        ref = random_ref(rng, eta)
        e = tracking_errors(eta, ref)
        np.testing.assert_allclose(e[:3], R_eq2(eta[3], eta[4]).T @ (eta[:3] - ref[:3]), atol=1e-12)
        np.testing.assert_allclose(e[3:], wrap(eta[3:5] - ref[3:5]), atol=1e-15)
        assert np.linalg.norm(e[:3]) == pytest.approx(np.linalg.norm(eta[:3] - ref[:3]))  # (9) is orthogonal


def test_error_dynamics_eq12_13_hold_for_the_errors_of_eq9_11(rng: np.random.Generator) -> None:
    """The derivative of tracking_errors along the kinematics (1) and the reference is (12)-(13), on which
    (31)-(32) are built: central differences of the body-frame errors against the paper's right-hand sides."""
    traj_t = 37.0
    traj = helix()
    for _ in range(20):
        eta0 = random_eta(rng, max_pitch=0.8)
        nu = random_nu(rng)
        eta_dot = R_eq2(eta0[3], eta0[4]) @ nu[:3]
        eta_dot = np.array([*eta_dot, nu[3], nu[4] / np.cos(eta0[3])])
        h = 1e-5

        def errors_at(s: float, eta0: np.ndarray = eta0, eta_dot: np.ndarray = eta_dot) -> np.ndarray:
            return tracking_errors(eta0 + s * eta_dot, reference_state(traj, traj_t + s).as_array())

        fd = (errors_at(h) - errors_at(-h)) / (2 * h)
        fd[3:] = wrap(errors_at(h)[3:] - errors_at(-h)[3:]) / (2 * h)
        ref = reference_state(traj, traj_t)
        xe, ye, ze, _, psi_e = errors_at(0.0)
        u, v, w, q, r = nu
        th, th_R, u_R = eta0[3], ref.theta, ref.u
        rhs = [
            u - u_R * (np.cos(psi_e) * np.cos(th) * np.cos(th_R) + np.sin(th) * np.sin(th_R)) + r * ye - q * ze,
            v + u_R * np.sin(psi_e) * np.cos(th_R) - r * (xe + ze * np.tan(th)),
            w - u_R * (np.cos(psi_e) * np.sin(th) * np.cos(th_R) - np.cos(th) * np.sin(th_R)) + q * xe
            + r * ye * np.tan(th),
            q - ref.q,
            r / np.cos(th) - ref.r / np.cos(th_R),
        ]
        np.testing.assert_allclose(fd, rhs, atol=1e-6)


def test_virtual_laws_are_eq32_written_out(rng: np.random.Generator) -> None:
    p = params()
    for _ in range(50):
        eta = random_eta(rng)
        ref = random_ref(rng, eta)
        xe, ye, ze = R_eq2(eta[3], eta[4]).T @ (eta[:3] - ref[:3])
        th_e, psi_e = wrap(eta[3] - ref[3]), wrap(eta[4] - ref[4])
        th, th_R, u_R, q_R, r_R = eta[3], ref[3], ref[5], ref[6], ref[7]
        d_u = u_R * (np.cos(psi_e) * np.cos(th) * np.cos(th_R) + np.sin(th) * np.sin(th_R)) - 0.6 * xe
        d_q = q_R + u_R * ze * np.cos(psi_e) - 4.9 * np.sin(th_e)
        d_r = (r_R / np.cos(th_R) - u_R * ye * np.cos(th_R) - 3.9 * np.sin(psi_e)) * np.cos(th)
        delta, _ = virtual_control(eta, ref, p)
        np.testing.assert_allclose(delta, [d_u, d_q, d_r], rtol=1e-12, atol=1e-12)


def test_virtual_laws_on_the_reference_give_the_reference_rates() -> None:
    eta = np.array([3.0, 4.0, 5.0, -0.1, 0.7])
    ref = np.array([3.0, 4.0, 5.0, -0.1, 0.7, 1.005, 0.02, -0.01])
    delta, e = virtual_control(eta, ref, params())
    np.testing.assert_allclose(e, 0.0, atol=1e-15)
    np.testing.assert_allclose(delta, [1.005, 0.02, -0.01], rtol=1e-12)  # u_R, q_R, (r_R / cos th_R) cos th


# --- the control law (44) ---------------------------------------------------------------------------


def random_case(rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    eta = random_eta(rng)
    return (np.concatenate([rng.uniform(-1, 1.5, 3), rng.uniform(-2, 2, 3)]), eta, random_nu(rng),
            rng.uniform(-20, 20, 5), random_ref(rng, eta))


def test_tau_is_eq44_written_out(rng: np.random.Generator) -> None:
    """(44) with K of (43), m~ = bound m^ (K_q with (m~11 + m~33), the typo of (43) corrected)."""
    p = params()
    m = p.vehicle
    b = p.bound
    lu, lq, lr = p.lam
    au, aq, ar = p.alpha
    for _ in range(50):
        x_c, eta, nu_hat, f, ref = random_case(rng)
        u, v, w, q, r = nu_hat
        th = eta[3]
        ds = x_c[:3]
        delta, _ = virtual_control(eta, ref, p)
        dds = shunting_filter(ds, delta, p.A, p.B, p.D)
        ue, qe, re = u - ds[0], q - ds[1], r - ds[2]  # (36)
        Su, Sq, Sr = ue + lu * x_c[3], qe + lq * x_c[4], re + lr * x_c[5]  # (39)
        Ku = b * (m.m22 * abs(v * r) + m.m33 * abs(w * q) + m.Xu * abs(u) + m.Xuu * u**2 + m.m11 * abs(dds[0])
                  + lu * m.m11 * abs(ue) ** au) + p.eta_reach[0]
        Kq = b * ((m.m11 + m.m33) * abs(u * w) + m.Mq * abs(q) + m.Mqq * q**2 + m.m55 * abs(dds[1])
                  + lq * m.m55 * abs(qe) ** aq) + p.eta_reach[1]
        Kr = b * ((m.m11 + m.m22) * abs(u * v) + m.Nr * abs(r) + m.Nrr * r**2 + m.m66 * abs(dds[2])
                  + lr * m.m66 * abs(re) ** ar) + p.eta_reach[2]
        tau1 = (-m.m22 * v * r + m.m33 * w * q + m.Xu * u + m.Xuu * u * abs(u) + m.m11 * dds[0] - f[0]
                - lu * m.m11 * abs(ue) ** au * np.sign(ue) - Ku * np.sign(Su))
        tau5 = ((m.m11 - m.m33) * u * w + m.Mq * q + m.Mqq * q * abs(q) + m.BGzW * np.sin(th) + m.m55 * dds[1] - f[3]
                - lq * m.m55 * abs(qe) ** aq * np.sign(qe) - Kq * np.sign(Sq))
        tau6 = ((m.m22 - m.m11) * u * v + m.Nr * r + m.Nrr * r * abs(r) + m.m66 * dds[2] - f[4]
                - lr * m.m66 * abs(re) ** ar * np.sign(re) - Kr * np.sign(Sr))
        out = control(x_c, eta, nu_hat, f, ref, p)
        np.testing.assert_allclose(out.tau, [tau1, tau5, tau6], rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(out.K, [Ku, Kq, Kr], rtol=1e-12)
        np.testing.assert_allclose(out.S, [Su, Sq, Sr], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(out.delta, delta)
        np.testing.assert_allclose(out.delta_star, ds)
        np.testing.assert_allclose(out.x_c_dot, [*dds, *sig(np.array([ue, qe, re]), p.alpha)], rtol=1e-12)


def test_tau_makes_the_sliding_surfaces_reach_as_eq42_says(rng: np.random.Generator) -> None:
    """Put tau of (44) into the observer's model (29)/(38), nominal: m_ii S' = -K sgn(S) (40)-(42).

    The model terms come from uuv_common.model, not from the controller, so this checks (44) against (38).
    """
    p = params()
    for _ in range(50):
        x_c, eta, nu_hat, f, ref = random_case(rng)
        out = control(x_c, eta, nu_hat, f, ref, p)
        force = -coriolis(nu_hat, p.vehicle) - damping(nu_hat, p.vehicle) - restoring(eta, p.vehicle)
        nu_hat_dot = (force + tau_5dof(out.tau) + f) / mass(p.vehicle)
        e = nu_hat[[0, 3, 4]] - x_c[:3]
        S_dot = nu_hat_dot[[0, 3, 4]] - out.x_c_dot[:3] + p.lam * sig(e, p.alpha)
        m = mass(p.vehicle)[[0, 3, 4]]
        np.testing.assert_allclose(m * S_dot, -out.K * np.sign(out.S), rtol=1e-8, atol=1e-8)


def test_controller_state_and_step() -> None:
    np.testing.assert_array_equal(initial_state(), np.zeros(6))
    assert initial_state((4,)).shape == (4, 6)
    np.testing.assert_allclose(step(np.ones(6), np.arange(6.0), 0.1), 1 + 0.1 * np.arange(6.0))


# --- closed loop with the true velocities ------------------------------------------------------------


def closed_loop_true_velocities(T: float, A: list[float], B: list[float], D: list[float]) -> dict[str, np.ndarray]:
    """Nominal plant, controller fed nu_hat = nu and f = 0, paper helix from the paper's initial pose."""
    sc = load_scenario(SCENARIO, overrides={"perturbation.mode": "none", "perturbation.delta": {},
                                            "current.speed": 0.0, "controller.A": A, "controller.B": B,
                                            "controller.D": D, "sim.dt": 0.01})
    s = build_setup(sc)
    x, x_c, dt = s.x0.copy(), initial_state(), 0.01
    n = round(T / dt)
    log = {"t": np.empty(n), "pos_err": np.empty(n), "errors": np.empty((n, 5)), "u": np.empty(n),
           "delta_star_u": np.empty(n)}
    for k in range(n):
        t = k * dt
        ref = reference_state(s.trajectory, t).as_array()
        out = control(x_c, x[:5], x[5:], np.zeros(5), ref, s.controller)
        log["t"][k], log["pos_err"][k], log["errors"][k] = t, np.linalg.norm(x[:3] - ref[:3]), out.errors
        log["u"][k], log["delta_star_u"][k] = x[5], out.delta_star[0]
        x = plant.step(x, out.tau, t, dt, s.plant)
        x_c = step(x_c, out.x_c_dot, dt)
    return log


@pytest.mark.slow
def test_state_feedback_tracks_the_helix_on_the_nominal_plant() -> None:
    log = closed_loop_true_velocities(80.0, [1.0, 1.0, 1.0], [2.005, 1.0, 1.0], [1.0, 1.0, 1.0])
    t, pe = log["t"], log["pos_err"]
    assert pe[0] == pytest.approx(np.hypot(10.0, 11.0), abs=1e-9)
    window_max = [pe[(t >= a) & (t < a + 20)].max() for a in (0, 20, 40, 60)]
    assert all(later <= earlier + 1e-3 for earlier, later in pairwise(window_max))
    tail = t >= 60
    assert pe[tail].max() < 0.3
    assert np.abs(log["errors"][tail, 3:]).max() < 0.05  # theta_e, psi_e
    assert np.abs(log["u"][tail] - np.sqrt(1.01)).max() < 0.03


@pytest.mark.slow
def test_printed_filter_gains_cannot_track_the_helix() -> None:
    """The printed A = 0.08, B = 0.5, D = 0.3 bound delta*_u to 0.5 m/s: the vehicle falls behind the helix."""
    log = closed_loop_true_velocities(40.0, [0.08] * 3, [0.5] * 3, [0.3] * 3)
    assert log["delta_star_u"].max() <= 0.5
    assert log["u"].max() < 0.55
    assert log["pos_err"][-1] > log["pos_err"][0] + 10.0
