"""The offline closed loop (uuv_sim.setup_run, uuv_sim.simulate): lockstep order, determinism, stopping."""

from __future__ import annotations

import numpy as np
import pytest
from cores_helpers import SCENARIO

from uuv_common.config import load_scenario
from uuv_common.frames import through_quaternion
from uuv_plant import plant
from uuv_reference.reference import reference_state
from uuv_sim.setup_run import RunSetup, build_setup
from uuv_sim.simulate import SimResult, simulate

N = 300


@pytest.fixture(scope="module")
def short_run() -> tuple[RunSetup, SimResult]:
    setup = build_setup(load_scenario(SCENARIO))
    return setup, simulate(setup, n_steps=N)


def test_run_completes_with_integer_ns_stamps(short_run: tuple[RunSetup, SimResult]) -> None:
    setup, res = short_run
    assert res.completed and res.stop_reason == ""
    assert len(res.record) == N
    assert res.record.t_ns.dtype == np.int64
    np.testing.assert_array_equal(res.record.t_ns, np.arange(N) * setup.dt_ns)
    for name in ("eta", "eta_true", "nu_true", "ref", "eta_hat", "nu_hat", "f", "tau"):
        assert np.all(np.isfinite(getattr(res.record, name))), name


def test_run_is_deterministic(short_run: tuple[RunSetup, SimResult]) -> None:
    setup, res = short_run
    again = simulate(setup, n_steps=N).record
    for name in ("eta", "nu_true", "eta_hat", "nu_hat", "f", "tau"):
        np.testing.assert_array_equal(getattr(again, name), getattr(res.record, name))


def test_first_step_and_reference(short_run: tuple[RunSetup, SimResult]) -> None:
    setup, res = short_run
    rec = res.record
    np.testing.assert_allclose(rec.eta[0], setup.x0[:5], atol=1e-12)
    np.testing.assert_allclose(rec.eta_hat[0], rec.eta[0])  # observer starts on the first measured pose
    np.testing.assert_array_equal(rec.f[0], 0.0)
    for k in (0, 17, N - 1):
        ref = reference_state(setup.trajectory, k * setup.dt).as_array()
        ref[3:5] = through_quaternion(ref[3], ref[4])
        np.testing.assert_allclose(rec.ref[k], ref, rtol=1e-12, atol=1e-12)


def test_the_step_k_wrench_drives_the_plant_over_step_k(short_run: tuple[RunSetup, SimResult]) -> None:
    setup, res = short_run
    rec, sc = res.record, setup.scenario.sim
    for k in (0, 1, 50, N - 2):
        x = np.concatenate([rec.eta_true[k], rec.nu_true[k]])
        nxt = plant.step(x, rec.tau[k], k * setup.dt, setup.dt, setup.plant, method=sc.integrator, substeps=sc.substeps)
        np.testing.assert_allclose(nxt, np.concatenate([rec.eta_true[k + 1], rec.nu_true[k + 1]]), atol=1e-9)


def test_pitch_guard_stops_the_run_and_keeps_the_record() -> None:
    setup = build_setup(load_scenario(SCENARIO, overrides={"limits.pitch_guard_deg": 0.5}))
    res = simulate(setup, n_steps=2000)
    assert not res.completed
    assert "reached the guard 0.5 deg" in res.stop_reason
    assert 0 < len(res.record) < 2000
    assert np.all(np.isfinite(res.record.tau))
