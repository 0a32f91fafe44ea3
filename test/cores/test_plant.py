"""The true vehicle (uuv_plant.plant): kinematics (1)-(3), kinetics (4), current (51)-(52), integrators."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest
from cores_helpers import NOMINAL, SCENARIO, R_eq2, random_params

from uuv_common.config import load_scenario
from uuv_common.errors import SimulationError
from uuv_common.integrators import integrate
from uuv_common.model import PERTURBED_NAMES, VehicleParams
from uuv_plant.plant import PlantParams, derivatives, draw_perturbation, step
from uuv_sim.setup_run import build_setup


def nominal_plant(current_n: np.ndarray | None = None) -> PlantParams:
    p = VehicleParams(**NOMINAL)
    return PlantParams(p) if current_n is None else PlantParams(p, current_n=np.asarray(current_n, float))


def run(x: np.ndarray, tau: np.ndarray, p: PlantParams, dt: float, T: float, method: str = "rk4") -> np.ndarray:
    n = round(T / dt)
    for k in range(n):
        x = step(x, tau, k * dt, dt, p, method=method)  # type: ignore[arg-type]
    return x


# --- the right-hand side against eq. (51) written out by hand ----------------------------------------


def test_derivatives_match_eq51_written_out(rng: np.random.Generator) -> None:
    for _ in range(20):
        pv = random_params(rng)
        vc_n = rng.uniform(-1, 1, 3)
        p = PlantParams(pv, current_n=vc_n)
        *_, th, ps = eta = np.array([*rng.uniform(-20, 20, 3), rng.uniform(-1.2, 1.2), rng.uniform(-3, 3)])
        u, v, w, q, r = nu = rng.uniform(-1.5, 1.5, 5) * [1, 1, 1, 0.3, 0.3]
        t1, t5, t6 = tau = rng.uniform(-200, 200, 3)
        uc, vc, wc = R_eq2(th, ps).T @ vc_n  # (52)
        ur, vr, wr = u - uc, v - vc, w - wc
        m11, m22, m33, m55, m66 = pv.m11, pv.m22, pv.m33, pv.m55, pv.m66
        nu_dot = np.array(
            [
                (m22 * vr * r - m33 * wr * q - pv.Xu * ur - pv.Xuu * ur * abs(ur) + t1) / m11,
                (-m11 * ur * r - pv.Yv * vr - pv.Yvv * vr * abs(vr)) / m22,
                (m11 * ur * q - pv.Zw * wr - pv.Zww * wr * abs(wr)) / m33,
                ((m33 - m11) * ur * wr - pv.Mq * q - pv.Mqq * q * abs(q) - pv.BGzW * np.sin(th) + t5) / m55,
                ((m11 - m22) * ur * vr - pv.Nr * r - pv.Nrr * r * abs(r) + t6) / m66,
            ]
        )
        eta_dot = np.array([*(R_eq2(th, ps) @ [u, v, w]), q, r / np.cos(th)])  # (1): absolute velocity
        got = derivatives(0.0, np.concatenate([eta, nu]), tau, p)
        np.testing.assert_allclose(got[:5], eta_dot, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got[5:], nu_dot, rtol=1e-12, atol=1e-12)


def test_inputs_enter_the_actuated_dofs_only() -> None:
    p = nominal_plant()
    x = np.zeros(10)
    np.testing.assert_allclose(derivatives(0.0, x, np.array([43.0, 0, 0]), p)[5:], [0.2, 0, 0, 0, 0])
    np.testing.assert_allclose(derivatives(0.0, x, np.array([0, 8.0, 0]), p)[5:], [0, 0, 0, 0.1, 0])
    np.testing.assert_allclose(derivatives(0.0, x, np.array([0, 0, -8.0]), p)[5:], [0, 0, 0, 0, -0.1])


# --- equilibria and closed-form cases ----------------------------------------------------------------


@pytest.mark.parametrize("psi", [0.0, 1.0, -2.5])
def test_rest_at_zero_pitch_stays_at_rest(psi: float) -> None:
    x0 = np.array([3.0, -4.0, 12.0, 0.0, psi, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(run(x0.copy(), np.zeros(3), nominal_plant(), 0.01, 10.0), x0)


def surge_closed_form(t: np.ndarray, u0: float, m: float, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """m u' = -a u - b u|u|, u0 > 0: a Bernoulli equation; 1/u solves a linear ODE. Returns (u, distance).

    w = 1/u: w' = (a/m) w + b/m  ->  u(t) = a u0 / ((a + b u0) e^{a t/m} - b u0),
    distance(t) = (m/b) ln((a + b u0 - b u0 e^{-a t/m}) / a).
    """
    s = np.exp(-a * t / m)
    u = a * u0 * s / ((a + b * u0) - b * u0 * s)
    dist = (m / b) * np.log((a + b * u0 - b * u0 * s) / a)
    return u, dist


@pytest.mark.parametrize("u0", [2.0, -1.5])
def test_pure_surge_decays_as_the_damping_law(u0: float) -> None:
    p = nominal_plant()
    psi, dt = 0.5, 0.01
    x = np.array([1.0, 2.0, 5.0, 0.0, psi, u0, 0, 0, 0, 0])
    ts, us, xs, ys = [], [], [], []
    for k in range(1500):
        x = step(x, np.zeros(3), k * dt, dt, p)
        ts.append((k + 1) * dt)
        us.append(x[5])
        xs.append(x[0])
        ys.append(x[1])
        np.testing.assert_array_equal(x[[2, 3, 4, 6, 7, 8, 9]], [5.0, 0, psi, 0, 0, 0, 0])
    u_ref, d_ref = surge_closed_form(np.array(ts), abs(u0), 215.0, 70.0, 100.0)
    np.testing.assert_allclose(np.abs(us), u_ref, rtol=1e-8)
    assert np.all(np.sign(us) == np.sign(u0))
    d = np.sign(u0) * d_ref
    np.testing.assert_allclose(xs, 1.0 + np.cos(psi) * d, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(ys, 2.0 + np.sin(psi) * d, rtol=1e-8, atol=1e-9)


def test_constant_thrust_reaches_the_drag_balance_speed() -> None:
    """tau1 = Xu u + Xuu u^2 at steady state: u = (-Xu + sqrt(Xu^2 + 4 Xuu tau1)) / (2 Xuu)."""
    x = run(np.zeros(10), np.array([200.0, 0, 0]), nominal_plant(), 0.05, 30.0)
    u_ss = (-70 + np.sqrt(70**2 + 4 * 100 * 200)) / 200
    assert x[5] == pytest.approx(u_ss, rel=1e-6)
    np.testing.assert_allclose(x[6:], 0.0, atol=1e-12)


def test_small_pitch_oscillation_matches_the_linearization() -> None:
    """m55 theta'' + Mq theta' + BGzW theta = 0 for small theta: a damped oscillator, restoring toward 0."""
    th0, dt = 1e-3, 0.01
    x = np.array([0, 0, 10.0, th0, 0.3, 0, 0, 0, 0, 0])
    sigma = 50.0 / (2 * 80.0)
    wd = np.sqrt(36.3 / 80.0 - sigma**2)
    p = nominal_plant()
    err = 0.0
    for k in range(2000):
        x = step(x, np.zeros(3), k * dt, dt, p)
        t = (k + 1) * dt
        expected = np.exp(-sigma * t) * (th0 * np.cos(wd * t) + sigma * th0 / wd * np.sin(wd * t))
        err = max(err, abs(x[3] - expected))
    assert err < 5e-3 * th0


# --- current, eqs. (51)-(52) -------------------------------------------------------------------------


def test_current_direction_convention() -> None:
    np.testing.assert_allclose(PlantParams.current_from(0.75, np.deg2rad(60.0)), [0.375, 0.649519, 0.0], atol=1e-6)
    sc = load_scenario(SCENARIO, overrides={"current.speed": 0.75, "current.direction_deg": 60.0})
    np.testing.assert_allclose(build_setup(sc).plant.current_n, [0.375, 0.649519, 0.0], atol=1e-6)


def test_moving_with_the_water_feels_no_hydrodynamic_force(rng: np.random.Generator) -> None:
    """nu_r = 0: no Coriolis and no drag (51); only the restoring torque of a pitched hull remains."""
    for _ in range(10):
        pv = random_params(rng)
        vc_n = rng.uniform(-1, 1, 3)
        theta, psi = rng.uniform(-1.0, 1.0), rng.uniform(-np.pi, np.pi)
        eta = np.array([0, 0, 10.0, theta, psi])
        nu = np.array([*(R_eq2(theta, psi).T @ vc_n), 0, 0])
        d = derivatives(0.0, np.concatenate([eta, nu]), np.zeros(3), PlantParams(pv, current_n=vc_n))
        np.testing.assert_allclose(d[5:], [0, 0, 0, -pv.BGzW * np.sin(theta) / pv.m55, 0], atol=1e-12)
        np.testing.assert_allclose(d[:3], vc_n, atol=1e-12)  # (1) with the absolute velocity


def test_vehicle_drifts_with_a_constant_current() -> None:
    vc_n = np.array([0.375, 0.649519, 0.0])
    psi = 2.0
    x0 = np.array([5.0, -3.0, 10.0, 0.0, psi, *(R_eq2(0.0, psi).T @ vc_n), 0, 0])
    x = run(x0.copy(), np.zeros(3), nominal_plant(vc_n), 0.05, 40.0)
    np.testing.assert_allclose(x[:3], x0[:3] + 40.0 * vc_n, atol=1e-9)
    np.testing.assert_allclose(x[3:], x0[3:], atol=1e-12)


def test_a_body_at_rest_is_pushed_along_the_current() -> None:
    vc_n = np.array([0.5, 0.0, 0.0])  # northward
    d = derivatives(0.0, np.array([0, 0, 10.0, 0.0, 0.0, 0, 0, 0, 0, 0]), np.zeros(3), nominal_plant(vc_n))
    assert d[5] > 0  # heading north, the water accelerates the vehicle forward
    np.testing.assert_allclose(d[6:], 0.0)
    d = derivatives(0.0, np.array([0, 0, 10.0, 0.0, np.pi / 2, 0, 0, 0, 0, 0]), np.zeros(3), nominal_plant(vc_n))
    assert d[6] < 0 and abs(d[5]) < 1e-12  # heading east, a north current pushes to port (-y)


# --- integrators ---------------------------------------------------------------------------------------

X_ORDER = np.array([1, 2, 3, 0.2, 0.5, 1.2, 0.3, -0.25, 0.08, -0.1])
TAU_ORDER = np.array([150.0, 6.0, -4.0])


@pytest.mark.parametrize(("method", "ratio", "tol"), [("rk4", 16.0, 3.5), ("euler", 2.0, 0.15)])
def test_integrator_order(method: str, ratio: float, tol: float) -> None:
    p = nominal_plant(np.array([0.3, -0.2, 0.05]))
    ref = run(X_ORDER.copy(), TAU_ORDER, p, 0.001, 2.0)
    errs = [np.max(np.abs(run(X_ORDER.copy(), TAU_ORDER, p, dt, 2.0, method) - ref)) for dt in (0.1, 0.05, 0.025)]
    for coarse, fine in pairwise(errs):
        assert coarse / fine == pytest.approx(ratio, abs=tol)


def test_substeps_equal_smaller_steps() -> None:
    p = nominal_plant(np.array([0.3, -0.2, 0.05]))
    a = step(X_ORDER.copy(), TAU_ORDER, 0.0, 0.1, p, substeps=4)
    b = run(X_ORDER.copy(), TAU_ORDER, p, 0.025, 0.1)
    np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-14)


def test_integrate_rejects_an_unknown_method() -> None:
    with pytest.raises(ValueError, match="midpoint"):
        integrate(lambda t, x: x, 0.0, np.ones(2), 0.1, method="midpoint")  # type: ignore[arg-type]


# --- guards ------------------------------------------------------------------------------------------


def test_pitch_guard_raises_a_clear_error() -> None:
    x = np.array([0, 0, 10.0, np.deg2rad(84.8), 0.0, 0, 0, 0, 1.0, 0])
    with pytest.raises(SimulationError, match=r"pitch 85\.\d deg reached the guard 85\.0 deg at t = 1\.010 s"):
        step(x, np.zeros(3), 1.0, 0.01, nominal_plant())


def test_non_finite_state_raises() -> None:
    x = np.array([0, 0, 10.0, 0.0, 0.0, np.nan, 0, 0, 0, 0])
    with pytest.raises(SimulationError, match="non-finite"):
        step(x, np.zeros(3), 0.0, 0.01, nominal_plant())


# --- perturbation ------------------------------------------------------------------------------------


def test_perturbation_draw_is_seeded_bounded_and_complete() -> None:
    a, b, c = draw_perturbation(7, 0.2), draw_perturbation(7, 0.2), draw_perturbation(8, 0.2)
    assert a == b and a != c
    assert set(a) == set(PERTURBED_NAMES)
    assert all(abs(d) <= 0.2 for d in a.values())


def test_setup_gives_the_plant_true_and_the_estimators_nominal_coefficients() -> None:
    sc = load_scenario(SCENARIO, overrides={"perturbation.mode": "uniform", "perturbation.bound": 0.2, "seed": 3})
    s = build_setup(sc)
    assert s.delta == draw_perturbation(3, 0.2)
    for name in PERTURBED_NAMES:
        assert getattr(s.plant.vehicle, name) == pytest.approx(NOMINAL[name] * (1 + s.delta[name]))
        assert getattr(s.observer.vehicle, name) == NOMINAL[name]
        assert getattr(s.controller.vehicle, name) == NOMINAL[name]
    assert s.plant.vehicle.BGzW == NOMINAL["BGzW"]
