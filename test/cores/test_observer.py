"""Sliding-mode observer, eqs. (28)-(29) (uuv_observer.observer)."""

from __future__ import annotations

import numpy as np
import pytest
from cores_helpers import NOMINAL, R_eq2, random_eta, random_nu

from uuv_common.model import VehicleParams, kinematics_matrix
from uuv_observer.observer import ObserverParams, derivatives, eta_error, initial_state, injection, outputs, step
from uuv_plant.plant import PlantParams
from uuv_plant.plant import step as plant_step

#: The printed gains of section IV.
GAMMA1 = np.array([8.0, 20.0, 8.0, 0.1, 1.8])
EPS0 = np.array([0.5, 0.5, 0.5, 0.1, 0.1])
EPS1 = np.array([1.0, 1.0, 1.0, 4.0, 8.0])
T0 = np.full(5, 0.04)


def printed_observer() -> ObserverParams:
    return ObserverParams(vehicle=VehicleParams(**NOMINAL), gamma1=GAMMA1, eps0=EPS0, eps1=EPS1, T0=T0)


def f_eq29(eta: np.ndarray, d: np.ndarray, g2: np.ndarray) -> np.ndarray:
    """f_u, f_v, f_w, f_q, f_r of (29), typed in from the paper; d = nu_bar - nu_hat (body frame)."""
    th, ps = eta[3], eta[4]
    ct, st, cp, sp = np.cos(th), np.sin(th), np.cos(ps), np.sin(ps)
    du, dv, dw, dq, dr = d
    s1 = np.sign(du * cp * ct - dv * sp + dw * cp * st)
    s2 = np.sign(du * sp * ct + dv * cp + dw * sp * st)
    s3 = np.sign(-du * st + dw * ct)
    f_u = g2[0] * s1 * cp * ct + g2[1] * s2 * sp * ct - g2[2] * s3 * st
    f_v = -g2[0] * s1 * sp + g2[1] * s2 * cp
    f_w = g2[0] * s1 * cp * st + g2[1] * s2 * sp * st + g2[2] * s3 * ct
    f_q = g2[3] * np.sign(dq)
    f_r = g2[4] * np.sign(dr / ct) * ct
    return np.array([f_u, f_v, f_w, f_q, f_r])


def random_observer_state(rng: np.random.Generator, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x_o, d): an observer state whose filtered injection z is J(eta) d, the (gamma1 sgn)_eq of Remark 2."""
    d = rng.uniform(-1, 1, 5)
    z = kinematics_matrix(eta) @ d
    eta_hat = eta + rng.uniform(-0.2, 0.2, 5)
    x_o = np.concatenate([eta_hat, random_nu(rng), rng.uniform(0.1, 30, 5), z])
    return x_o, d


def test_injection_is_eq29_component_form(rng: np.random.Generator) -> None:
    for _ in range(200):
        eta = random_eta(rng)
        x_o, d = random_observer_state(rng, eta)
        np.testing.assert_allclose(injection(x_o, eta), f_eq29(eta, d, x_o[10:15]), rtol=1e-12, atol=1e-12)


def test_injection_pushes_the_estimate_toward_the_truth() -> None:
    """With zero attitude the injection is gamma2_hat sgn(nu_bar - nu_hat): nu_hat below nu_bar is pushed up."""
    eta = np.array([0, 0, 5.0, 0.0, 0.0])
    x_o = initial_state(eta, nu_hat0=np.zeros(5), gamma2_hat0=np.array([1.0, 2, 3, 4, 5]))
    x_o[15:] = [0.3, -0.2, 0.1, -0.05, 0.4]
    np.testing.assert_allclose(injection(x_o, eta), [1, -2, 3, -4, 5])


def test_derivatives_match_eq28_29_written_out(rng: np.random.Generator) -> None:
    p = printed_observer()
    v = p.vehicle
    for _ in range(50):
        eta = random_eta(rng)
        x_o, d = random_observer_state(rng, eta)
        tau = rng.uniform(-200, 200, 3)
        eta_hat, (u, vv, w, q, r), g2, z = x_o[:5], x_o[5:10], x_o[10:15], x_o[15:20]
        e = eta - eta_hat
        f_u, f_v, f_w, f_q, f_r = f_eq29(eta, d, g2)
        th = eta[3]  # the restoring term uses the measured pitch
        nu_hat_dot = [
            (v.m22 * vv * r - v.m33 * w * q - v.Xu * u - v.Xuu * u * abs(u) + tau[0] + f_u) / v.m11,
            (-v.m11 * u * r - v.Yv * vv - v.Yvv * vv * abs(vv) + f_v) / v.m22,
            (v.m11 * u * q - v.Zw * w - v.Zww * w * abs(w) + f_w) / v.m33,
            ((v.m33 - v.m11) * u * w - v.Mq * q - v.Mqq * q * abs(q) - v.BGzW * np.sin(th) + tau[1] + f_q) / v.m55,
            ((v.m11 - v.m22) * u * vv - v.Nr * r - v.Nrr * r * abs(r) + tau[2] + f_r) / v.m66,
        ]
        eta_hat_dot = np.array([*(R_eq2(eta[3], eta[4]) @ [u, vv, w]), q, r / np.cos(eta[3])]) + GAMMA1 * np.sign(e)
        got = derivatives(0.0, x_o, eta, tau, p)
        np.testing.assert_allclose(got[:5], eta_hat_dot, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got[5:10], nu_hat_dot, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(got[10:15], -EPS0 * g2 + EPS1 * np.abs(z), rtol=1e-12)
        np.testing.assert_allclose(got[15:20], (GAMMA1 * np.sign(e) - z) / T0, rtol=1e-12)


def test_adaptive_gain_law_sign() -> None:
    """gamma2_hat' = -eps0 gamma2_hat + eps1 |J(nu_bar - nu_hat)|: grows on any mismatch sign, decays without."""
    p = printed_observer()
    eta = np.array([0, 0, 5.0, 0.0, 0.0])
    x_o = initial_state(eta, nu_hat0=np.zeros(5), gamma2_hat0=np.zeros(5))
    x_o[15:] = [-0.5, 0.5, -0.5, 0.5, -0.5]
    np.testing.assert_allclose(derivatives(0.0, x_o, eta, np.zeros(3), p)[10:15], EPS1 * 0.5)
    x_o[15:] = 0.0
    x_o[10:15] = 2.0
    np.testing.assert_allclose(derivatives(0.0, x_o, eta, np.zeros(3), p)[10:15], -EPS0 * 2.0)


def test_eta_error_wraps_the_angles_only() -> None:
    e = eta_error(np.array([100.0, -50.0, 7.0, -3.1, 3.1]), np.array([90.0, 50.0, 0.0, 3.1, -3.1]))
    np.testing.assert_allclose(e, [10.0, -100.0, 7.0, 2 * np.pi - 6.2, 6.2 - 2 * np.pi])
    batch = eta_error(np.zeros((4, 5)), np.tile([0, 0, 0, 0, 3 * np.pi], (4, 1)))
    np.testing.assert_allclose(batch[:, 4], np.pi)


def test_step_keeps_the_estimated_angles_wrapped() -> None:
    p = printed_observer()
    eta = np.array([0, 0, 5.0, 0.0, -np.pi + 0.01])
    x_o = initial_state(np.array([0, 0, 5.0, 0.0, np.pi - 0.001]), nu_hat0=np.array([0, 0, 0, 0, 1.0]),
                        gamma2_hat0=np.zeros(5))
    x_o = step(x_o, eta, np.zeros(3), 0.0, 0.01, p)
    assert -np.pi < x_o[4] < -np.pi + 0.05  # crossed +pi and was wrapped


def test_initial_state_and_outputs_layout() -> None:
    eta0, nu0, g0 = np.arange(5.0), np.arange(5.0) + 10, np.arange(5.0) + 20
    x_o = initial_state(eta0, nu_hat0=nu0, gamma2_hat0=g0)
    np.testing.assert_array_equal(x_o, [*eta0, *nu0, *g0, 0, 0, 0, 0, 0])
    eta_hat, nu_hat, f = outputs(x_o, eta0)
    np.testing.assert_array_equal(eta_hat, eta0)
    np.testing.assert_array_equal(nu_hat, nu0)
    np.testing.assert_array_equal(f, 0.0)  # z(0) = 0: no injection yet


# --- against the nominal plant, open loop -------------------------------------------------------------

X0 = np.array([0, 0, 5.0, 0.05, 0.3, 0.8, 0.05, -0.02, 0.01, 0.02])


def tau_of(t: float) -> np.ndarray:
    return np.array([150 + 50 * np.sin(0.3 * t), 5 * np.sin(0.2 * t), 3 * np.cos(0.15 * t)])


def run_open_loop(offset: np.ndarray, T: float, dt: float = 0.01) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plant with nominal parameters and the observer side by side; returns (t, eta_tilde, nu_tilde)."""
    p_obs = printed_observer()
    p_plant = PlantParams(VehicleParams(**NOMINAL))
    x = X0.copy()
    x_o = initial_state(x[:5] + offset, nu_hat0=x[5:].copy(), gamma2_hat0=np.zeros(5))
    n = round(T / dt)
    ts, e_eta, e_nu = np.empty(n), np.empty((n, 5)), np.empty((n, 5))
    for k in range(n):
        t = k * dt
        eta, tau = x[:5].copy(), tau_of(t)
        ts[k], e_eta[k], e_nu[k] = t, eta_error(eta, x_o[:5]), x[5:] - x_o[5:10]
        x = plant_step(x, tau, t, dt, p_plant)
        x_o = step(x_o, eta, tau, t, dt, p_obs)
    return ts, e_eta, e_nu


@pytest.mark.slow
def test_started_on_the_truth_the_observer_stays_on_it() -> None:
    dt = 0.01
    _, e_eta, e_nu = run_open_loop(np.zeros(5), 20.0, dt)
    assert np.all(np.abs(e_eta) <= 2 * GAMMA1 * dt)  # within the chatter band of gamma1 sgn
    assert np.max(np.abs(e_nu)) < 0.01


@pytest.mark.slow
def test_pose_error_reaches_the_sliding_band_in_the_finite_time_of_eq21() -> None:
    """t_1i <= |eta_tilde_i(0)| / sigma_1i with sigma_1i = gamma1_i - |x_tilde_2i| (here x_tilde_2 ~ 0)."""
    dt = 0.01
    offset = np.array([0.5, -0.3, 0.2, 0.01, -0.05])
    ts, e_eta, _ = run_open_loop(offset, 10.0, dt)
    band = 2 * GAMMA1 * dt
    for i in range(5):
        inside = np.abs(e_eta[:, i]) <= band[i]
        t_reach = ts[np.argmax(inside)]
        assert inside.any() and t_reach <= abs(offset[i]) / (0.9 * GAMMA1[i]) + 2 * dt, i
        assert np.all(inside[ts >= t_reach]), i  # and stays there
