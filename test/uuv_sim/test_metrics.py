"""Metrics on hand-built records with known errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from uuv_sim.metrics import PAPER_BOUNDS, compute_metrics, paper_case_for
from uuv_sim.record import RunRecord

N, DT_NS = 1000, 500_000_000  # 0 .. 499.5 s


def perfect() -> RunRecord:
    """A record whose vehicle sits exactly on the reference and whose estimate is exact."""
    rec = RunRecord.empty(N)
    rec.t_ns[:] = np.arange(N, dtype=np.int64) * DT_NS
    t = rec.t
    rec.ref[:] = np.column_stack([
        100 * np.sin(0.01 * t), 100 * np.cos(0.01 * t), 0.1 * t + 0.6,
        np.full(N, -0.1), np.full(N, np.pi / 2), np.full(N, 1.005), np.zeros(N), np.full(N, -0.01),
    ])
    rec.eta_true[:] = rec.ref[:, :5]
    rec.nu_true[:] = np.column_stack([rec.ref[:, 5], np.zeros(N), np.zeros(N), rec.ref[:, 6], rec.ref[:, 7]])
    rec.eta[:] = rec.eta_true
    rec.eta_hat[:] = rec.eta_true
    rec.nu_hat[:] = rec.nu_true
    rec.f[:] = 0.0
    rec.tau[:] = 0.0
    return rec


def test_constant_offset_gives_expected_max_rms_and_flags() -> None:
    rec = perfect()
    rec.eta_true[:, 0] += 0.5  # x_e = 0.5 m throughout ...
    rec.eta_true[rec.t < 300.0, 0] += 5.0  # ... after a transient that the window excludes
    m = compute_metrics(rec, window=(300.0, None), paper_case="no_current")
    q = m["quantities"]
    assert m["window"] == {"start_s": 300.0, "end_s": 499.5, "steps": 400}
    x = q["x_e"]
    assert x["max_abs"] == pytest.approx(0.5, abs=1e-9) and x["rms"] == pytest.approx(0.5, abs=1e-9)
    assert x["min"] == pytest.approx(0.5, abs=1e-9) and x["max"] == pytest.approx(0.5, abs=1e-9)
    assert x["paper"]["abs_max"] == 0.13 and x["meets"] is False
    assert q["x_tilde"]["max_abs"] == pytest.approx(0.5, abs=1e-9)  # estimate stayed on the reference
    assert q["x_tilde"]["meets"] is False
    assert q["y_e"]["max_abs"] == 0.0 and q["y_e"]["meets"] is True
    # body frame (eq. 9): psi = 90 deg, theta = -0.1 rad -> R^T [0.5, 0, 0] = 0.5 [cos t * 0, -1, sin t * 0...]
    th = -0.1
    assert q["x_e_b"]["max_abs"] == pytest.approx(abs(0.5 * np.cos(np.pi / 2) * np.cos(th)), abs=1e-9)
    assert q["y_e_b"]["max"] == pytest.approx(-0.5, abs=1e-9)
    assert q["z_e_b"]["max"] == pytest.approx(0.5 * np.cos(np.pi / 2) * np.sin(th), abs=1e-9)
    assert q["x_e_b"]["counted"] is False and q["x_e"]["counted"] is True
    assert q["theta_e"]["meets"] is None and q["theta_e"]["max_abs"] == 0.0  # text-only bound
    assert "x_e" in m["summary"]["failed"] and "x_tilde" in m["summary"]["failed"]
    assert "x_e_b" not in m["summary"]["failed"]
    assert m["summary"]["met"] == m["summary"]["compared"] - 2
    assert "{n}" in m["frames"]
    with_current = compute_metrics(rec, window=(300.0, None), paper_case="current")
    assert with_current["quantities"]["x_e"]["meets"] is True  # |x_e| = 0.5 <= 2.6


def test_yaw_error_is_wrapped_and_in_degrees() -> None:
    rec = perfect()
    rec.ref[:, 4] = -np.pi + 0.01
    rec.eta_true[:, 4] = np.pi - 0.01  # 2 pi - 0.02 apart unwrapped: -0.02 rad wrapped
    m = compute_metrics(rec, window=(0.0, None))
    psi = m["quantities"]["psi_e"]
    assert psi["unit"] == "deg"
    assert psi["max_abs"] == pytest.approx(np.rad2deg(0.02), abs=1e-9)
    assert psi["min"] == pytest.approx(-np.rad2deg(0.02), abs=1e-9)


def test_signed_ranges_with_current() -> None:
    rec = perfect()
    rec.nu_true[:, 0] -= 0.2  # u_e = -0.2: inside -0.35 <= u_e <= 0
    rec.nu_true[:, 2] = 0.2  # w_e = 0.2: above the 0.13 upper end
    rec.nu_hat[:] = rec.nu_true
    m = compute_metrics(rec, window=(0.0, 100.0), paper_case="current")
    q = m["quantities"]
    assert q["u_e"]["paper"]["min"] == -0.35 and q["u_e"]["paper"]["max"] == 0.0
    assert q["u_e"]["min"] == pytest.approx(-0.2) and q["u_e"]["meets"] is True
    assert q["w_e"]["meets"] is False
    assert q["psi_e"]["paper"]["abs_max"] == 50.0
    assert m["window"]["steps"] == 201
    rec.nu_true[:, 0] += 0.3  # u_e = +0.1 > 0
    assert compute_metrics(rec, window=(0.0, 100.0), paper_case="current")["quantities"]["u_e"]["meets"] is False


def test_output_is_json_deterministic_and_complete() -> None:
    rec = perfect()
    m1 = compute_metrics(rec, window=(300.0, None), completed=True, stop_reason="")
    m2 = compute_metrics(rec, window=(300.0, None), completed=True, stop_reason="")
    assert json.dumps(m1, allow_nan=False) == json.dumps(m2, allow_nan=False)
    assert list(m1) == ["format", "paper_case", "run", "window", "frames", "quantities", "summary", "warnings"]
    assert m1["run"]["steps"] == N and m1["run"]["duration_s"] == pytest.approx(500.0)
    assert m1["run"]["completed"] is True
    for case, bounds in PAPER_BOUNDS.items():
        assert set(bounds) <= set(m1["quantities"]), case
    for name in ("x_e", "y_e", "z_e", "x_tilde", "y_tilde", "z_tilde", "theta_e", "psi_e", "u_e", "v_e", "w_e",
                 "q_e", "r_e", "u_tilde", "v_tilde", "w_tilde", "q_tilde", "r_tilde"):
        assert {"max_abs", "rms", "min", "max", "paper", "meets", "unit"} <= set(m1["quantities"][name])


def test_empty_window_and_missing_rows() -> None:
    rec = perfect()
    m = compute_metrics(rec, window=(600.0, None))
    assert m["window"]["steps"] == 0 and m["warnings"]
    assert m["quantities"]["x_e"]["max_abs"] is None and m["quantities"]["x_e"]["meets"] is None
    json.dumps(m, allow_nan=False)
    rec.nu_hat[:] = np.nan  # no estimate at all (e.g. a bag without /uuv/estimate)
    m = compute_metrics(rec, window=(0.0, None))
    assert m["quantities"]["u_tilde"]["samples"] == 0 and m["quantities"]["u_tilde"]["meets"] is None
    assert "u_tilde" in m["summary"]["not_evaluated"]


def test_paper_case_for() -> None:
    assert paper_case_for(0.0) == "no_current"
    assert paper_case_for(0.75) == "current"
    with pytest.raises(ValueError, match="paper_case"):
        compute_metrics(perfect(), paper_case="sideways")  # type: ignore[arg-type]
