"""Every shipped scenario validates, is feasible (5), and its closed loop closes in on the reference."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uuv_common.config import load_scenario
from uuv_common.errors import ConfigError
from uuv_sim.setup_run import build_setup
from uuv_sim.simulate import simulate

SCENARIOS = sorted((Path(__file__).resolve().parents[2] / "config" / "scenarios").glob("*.yaml"))


def test_the_paper_scenarios_are_shipped() -> None:
    names = {p.stem for p in SCENARIOS}
    assert {"paper_helix", "paper_helix_current", "descending_line", "custom_weave"} <= names


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_shipped_scenario_runs_and_converges(path: Path) -> None:
    sc = load_scenario(path, overrides={"sim.duration": 60.0})
    setup = build_setup(sc, source=str(path))
    result = simulate(setup)
    assert result.completed, result.stop_reason
    rec = result.record
    err = np.linalg.norm(rec.eta_true[:, :3] - rec.ref[:, :3], axis=1)
    start = err[0]
    assert start > 5.0  # every scenario starts off the reference (the paper's initial pose)
    # after the transient the error is a small fraction of the initial offset; with the unknown current the
    # paper itself reports metres of error (2.6, 2.63, 3.14 m per axis), so allow a larger fraction there
    fraction = 0.15 if sc.current.speed == 0 else 0.3
    assert err[rec.t >= 50.0].max() < fraction * start, (start, err[rec.t >= 50.0].max())


def test_infeasible_reference_is_rejected_with_the_time_of_first_violation() -> None:
    path = SCENARIOS[0].parent / "paper_helix.yaml"
    # a helix of radius 100 m needs a turning radius of at most 100 m: ask for 150 m
    sc = load_scenario(path, overrides={"limits.min_turn_radius": 150.0})
    with pytest.raises(ConfigError, match=r"paper_helix\.yaml: reference violates the feasibility condition \(5\) "
                                          r"first at t = 0 s: curvature 0\.01 1/m exceeds 1/xi_m"):
        build_setup(sc, source=str(path))
    # a climb steeper than max_pitch: the helix climbs at atan(0.1) = 5.71 deg
    sc = load_scenario(path, overrides={"limits.max_pitch_deg": 5.0})
    with pytest.raises(ConfigError, match=r"climb slope 5\.71 deg exceeds theta_max = 5\.00 deg"):
        build_setup(sc, source=str(path))
