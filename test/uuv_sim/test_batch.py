"""The batched loop (uuv_sim.batch): every run of a batch is bit-identical to the same scenario run alone."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from uuv_common.config import load_scenario
from uuv_common.model import VehicleParams
from uuv_sim.batch import BatchError, FullRecorder, MetricsAccumulator, simulate_batch, stack_params
from uuv_sim.metrics import QUANTITIES, compute_metrics
from uuv_sim.setup_run import RunSetup, build_setup
from uuv_sim.simulate import SimResult, simulate

SCENARIOS = Path(__file__).resolve().parents[2] / "config" / "scenarios"
HELIX = SCENARIOS / "paper_helix.yaml"
N = 600  # 6 s

#: Varied along every batched parameter: draw, current, initial state, gains, pitch guard; two runs stop.
CASES = {
    "shipped": {},
    "current": {"seed": 5, "current.speed": 0.75},
    "offset": {"seed": 9, "current.speed": 0.3, "current.direction_deg": 200.0,
               "initial.eta": [-12.0, 103.0, 10.0, 0.05, 0.2], "initial.nu": [0.2, 0.0, 0.0, 0.0, 0.01]},
    "guard": {"seed": 11, "limits.max_pitch_deg": 1.0, "limits.pitch_guard_deg": 1.2},  # stops early on its guard
    "diverged": {"seed": 13, "guards.max_position_error_m": 5.0, "guards.grace_s": 1.0},  # stops at 1 s
    "gains": {"seed": 3, "controller.kx": 0.9, "controller.lambda": [0.5, 0.6, 0.7],
              "observer.gamma1": [7.0, 19.0, 8.0, 0.1, 1.8]},  # pitches over: stops at 4.4 s
    "nominal": {"perturbation.mode": "none", "observer.nu_hat0": [0.1, 0.0, 0.0, 0.0, 0.0]},
}


def test_measurement_faults_are_not_batched() -> None:
    faulty = build_setup(load_scenario(HELIX, overrides={"faults.pose_drop": 0.1}), check_feasibility=False)
    with pytest.raises(BatchError, match="measurement faults are not batched"):
        simulate_batch([faulty], n_steps=10)


@pytest.fixture(scope="module")
def setups() -> list[RunSetup]:
    return [build_setup(load_scenario(HELIX, overrides=ov), check_feasibility=False) for ov in CASES.values()]


@pytest.fixture(scope="module")
def singles(setups: list[RunSetup]) -> list[SimResult]:
    return [simulate(s, n_steps=N) for s in setups]


def test_each_run_of_a_batch_is_bit_identical_to_it_alone(setups: list[RunSetup], singles: list[SimResult]) -> None:
    batch = simulate_batch(setups, n_steps=N, recorder=FullRecorder()).sim_results()
    stopped = 0
    for name, alone, together in zip(CASES, singles, batch, strict=True):
        assert together.completed == alone.completed, name
        assert together.stop_reason == alone.stop_reason, name
        stopped += not alone.completed
        for f in fields(alone.record):
            a, b = getattr(alone.record, f.name), getattr(together.record, f.name)
            assert a.shape == b.shape and np.array_equal(a, b, equal_nan=True), f"{name}: {f.name} differs"
    assert stopped == 3  # the cases include runs that stop (and the others go on past them)
    assert "reached the guard 1.2 deg" in singles[3].stop_reason and len(singles[3].record) < N // 2
    assert singles[4].stop_reason.startswith("divergence") and len(singles[4].record) == 101
    assert np.isnan(singles[4].record.tau[-1]).all()  # the step that stops it carries no wrench
    assert 100 < len(singles[5].record) < N


def test_online_metrics_equal_compute_metrics_on_the_record(setups: list[RunSetup], singles: list[SimResult]) -> None:
    window = (2.0, None)
    acc = MetricsAccumulator(window=window)
    res = simulate_batch(setups, n_steps=N, recorder=acc)
    for i, alone in enumerate(singles):
        ref = compute_metrics(alone.record, window=window, paper_case="no_current", completed=alone.completed,
                              stop_reason=alone.stop_reason)
        got = acc.metrics(i, steps=int(res.steps[i]), paper_case="no_current", completed=bool(res.completed[i]),
                          stop_reason=res.stop_reasons[i])
        assert got["window"] == ref["window"] and got["summary"] == ref["summary"]
        assert got["run"]["steps"] == ref["run"]["steps"]
        for q in QUANTITIES:
            a, b = got["quantities"][q], ref["quantities"][q]
            for stat in ("samples", "max_abs", "min", "max", "meets"):
                assert a[stat] == b[stat], (i, q, stat)
            assert a["rms"] == pytest.approx(b["rms"], rel=1e-12, abs=0.0) if b["rms"] is not None else a["rms"] is None


def test_envelope_is_the_min_and_max_over_the_active_runs(setups: list[RunSetup], singles: list[SimResult]) -> None:
    acc = MetricsAccumulator(window=(0.0, None), groups=["a", "a", "b", "a", "b", "b", "a"], envelope_every=50)
    simulate_batch(setups, n_steps=N, recorder=acc)
    j = acc.env_names.index("x")
    for group, rows in (("a", (0, 1, 3, 6)), ("b", (2, 4, 5))):
        for e, t_ns in enumerate(acc.env_t_ns):
            k = int(t_ns // setups[0].dt_ns)
            xs = [singles[i].record.eta_true[k, 0] for i in rows if k < len(singles[i].record)]
            assert acc.env_min[group][e, j] == min(xs) and acc.env_max[group][e, j] == max(xs)


def test_stack_params_batches_only_what_differs(setups: list[RunSetup]) -> None:
    plant = stack_params([s.plant for s in setups])
    assert plant.vehicle.m11.shape == (len(setups),)
    assert plant.vehicle.BGzW == setups[0].plant.vehicle.BGzW  # not perturbed: shared
    assert plant.vehicle.mass_diag.shape == (len(setups), 5)
    assert plant.current_n.shape == (len(setups), 3)
    ctl = stack_params([s.controller for s in setups])
    assert ctl.kx.shape == (len(setups),) and ctl.lam.shape == (len(setups), 3)
    assert ctl.A is setups[0].controller.A  # shared
    assert isinstance(ctl.vehicle.m11, float)  # the nominal vehicle is the same for every run


def test_vehicle_params_validate_every_element_of_a_batch() -> None:
    names = ("m11", "m22", "m33", "m55", "m66", "Xu", "Yv", "Zw", "Mq", "Nr", "Xuu", "Yvv", "Zww", "Mqq", "Nrr")
    base = dict.fromkeys(names, 1.0)
    VehicleParams(**{**base, "BGzW": 0.0, "m11": np.array([1.0, 2.0])})
    with pytest.raises(ValueError, match=r"VehicleParams\.m11 = .*expected a value > 0"):
        VehicleParams(**{**base, "BGzW": 0.0, "m11": np.array([1.0, -2.0])})
    with pytest.raises(ValueError, match=r"VehicleParams\.Xu = .*expected a finite number"):
        VehicleParams(**{**base, "BGzW": 0.0, "Xu": np.array([1.0, np.nan])})


def test_a_batch_needs_a_shared_step_and_reference(setups: list[RunSetup]) -> None:
    other = build_setup(load_scenario(HELIX, overrides={"sim.dt": 0.02}), check_feasibility=False)
    with pytest.raises(BatchError, match=r"batch run 1 .*dt_ns 20000000 differs from run 0's 10000000"):
        simulate_batch([setups[0], other], n_steps=10)
    weave = build_setup(load_scenario(SCENARIOS / "custom_weave.yaml"), check_feasibility=False)
    with pytest.raises(BatchError, match="reference"):
        simulate_batch([setups[0], weave], n_steps=10)
