"""Bad input at the command line: every rejection is one ``error:`` line naming file, key, value and expectation,
exit status 2, and nothing written (no run directory, no hidden temporary sibling, no params file). Plus the
output-directory rules (never into the source tree, never over a directory that is not a run) and the offline
runner's end of a faulty or stopped run."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from uuv_sim import rundir
from uuv_sim.cli import bag_main, sim_main
from uuv_sim.ros_params import main as params_main

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "config" / "scenarios" / "paper_helix.yaml"
VEHICLE = REPO / "config" / "vehicles" / "do_pan_jiang_2004.yaml"


def scenario_file(tmp_path: Path, text_change: tuple[str, str] | None = None, **sections: Any) -> Path:
    data = yaml.safe_load(SCENARIO.read_text())
    data["vehicle"]["file"] = str(VEHICLE)
    for section, values in sections.items():
        data.setdefault(section, {}).update(values)
    text = yaml.safe_dump(data)
    if text_change is not None:
        assert text_change[0] in text
        text = text.replace(*text_change)
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    return path


CASES = {
    "unknown key": ({"controller": {"kxx": 0.6}}, None, ["controller.kxx = 0.6", "Extra inputs"]),
    "wrong type": ({"sim": {"dt": "fast"}}, None, ["sim.dt = 'fast'", "expected a number"]),
    "nan": ({"controller": {"kx": float("nan")}}, None, ["controller.kx = nan", "finite"]),
    "zero step": ({"sim": {"dt": 0.0}}, None, ["sim.dt = 0.0", "greater than 0"]),
    "gain out of range": ({"controller": {"D": [0.3, 0.0, 0.3]}}, None, ["controller.D.1 = 0.0", "greater than 0"]),
    "infeasible reference": ({"limits": {"min_turn_radius": 150.0}}, None,
                             ["feasibility condition (5) first at t = 0 s", "limits.min_turn_radius = 150 m"]),
    "perturbation over the bound": ({"perturbation": {"mode": "fixed", "bound": 0.2, "delta": {"m11": 0.3}}}, None,
                                    ["perturbation", "'m11': 0.3", "exceeds the stated bound 0.2"]),
    "bad fault": ({"faults": {"pose_drop": -0.5}}, None, ["faults.pose_drop = -0.5"]),
    "yaml syntax": ({}, ("name: paper_helix", "name: [paper_helix"), ["YAML syntax error at line"]),
}


def _one_error_line(err: str, path: Path, fragments: list[str]) -> None:
    assert err.startswith("error: ") and err.count("\n") == 1, err
    for fragment in [str(path), *fragments]:
        assert fragment in err, (fragment, err)


@pytest.mark.parametrize("case", list(CASES))
def test_uuv_sim_run_rejects_and_writes_nothing(case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sections, text_change, fragments = CASES[case]
    path = scenario_file(tmp_path, text_change, **sections)
    out = tmp_path / "runs" / "x"
    assert sim_main(["run", str(path), "--out", str(out), "-q"]) == 2
    _one_error_line(capsys.readouterr().err, path, fragments)
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("case", list(CASES))
def test_ros_params_generation_rejects_and_writes_nothing(case: str, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    """The graph's path (run.sh, start_*.sh) validates through the same schema and feasibility check."""
    sections, text_change, fragments = CASES[case]
    path = scenario_file(tmp_path, text_change, **sections)
    params = tmp_path / "params.yaml"
    assert params_main([str(path), "--out", str(params), "--run-dir", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and str(path) in err
    for fragment in fragments:
        assert fragment in err, (fragment, err)
    assert not params.exists() and not (tmp_path / "run").exists()


def test_missing_and_unreadable_scenario(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for path in (tmp_path / "nope.yaml", tmp_path):
        assert sim_main(["run", str(path), "--out", str(tmp_path / "x")]) == 2
        _one_error_line(capsys.readouterr().err, path, ["cannot read file"])
        assert params_main([str(path)]) == 2
        assert "cannot read file" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_outputs_never_go_into_the_source_tree(tmp_path: Path) -> None:
    for inside in (REPO / "src" / "runs", REPO / "config" / "scenarios" / "out", REPO / "src", REPO):
        with pytest.raises(rundir.RunDirError, match="repository"):
            rundir.check_out(inside, overwrite=True)
    assert rundir.check_out(tmp_path / "ok", overwrite=False) == tmp_path / "ok"


def test_overwrite_replaces_only_a_run_directory(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    precious = tmp_path / "home"
    precious.mkdir()
    (precious / "thesis.tex").write_text("keep")
    args = ["run", str(SCENARIO), "--duration", "0.2", "--no-figures", "-q", "--overwrite", "--out"]
    assert sim_main([*args, str(precious)]) == 2
    assert "not a run directory" in capsys.readouterr().err
    assert [p.name for p in precious.iterdir()] == ["thesis.tex"]
    afile = tmp_path / "file"
    afile.write_text("x")
    assert sim_main([*args, str(afile)]) == 2 and afile.read_text() == "x"
    run = tmp_path / "run"
    assert sim_main([*args, str(run)]) == 0
    assert sim_main([*args, str(run)]) == 0  # an earlier run directory: replaced
    (tmp_path / "empty").mkdir()
    assert sim_main([*args, str(tmp_path / "empty")]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty", "file", "home", "run"]  # no temporary leftovers


def test_uuv_bag_rejects_a_broken_run_yaml(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = tmp_path / "run"
    assert sim_main(["run", str(SCENARIO), "--duration", "0.2", "--no-figures", "-q", "--out", str(run)]) == 0
    (run / "run.yaml").write_text("scenario: {metrics: {steady_state_start: soon}}\n")
    assert bag_main(["metrics", str(run)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: run.yaml: scenario.metrics") and "'soon'" in err and "expected numbers" in err, err
    (run / "run.yaml").write_text("scenario: [\n")
    assert bag_main(["metrics", str(run)]) == 2
    assert "cannot read run.yaml" in capsys.readouterr().err


def test_offline_faulty_run_directory_keeps_every_no_fix_pose(tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader

    path = scenario_file(tmp_path, faults={"pose_drop": 0.3, "pose_duplicate": 0.1, "pose_delay": 0.05})
    out = tmp_path / "faulty"
    assert sim_main(["run", str(path), "--out", str(out), "--duration", "2", "--no-figures", "-q"]) == 0
    meta = yaml.safe_load((out / "run.yaml").read_text())
    c = meta["run"]["counters"]
    assert c["pose_dropped"] > 20 and c["rejected_no_fix"] == c["pose_dropped"] + c["pose_delayed"]
    assert meta["scenario"]["faults"]["pose_drop"] == 0.3
    with AnyReader([out / "bag"]) as reader:  # one pose message per step, no-fix (NaN) ones included
        counts = {conn.topic: conn.msgcount for conn in reader.connections}
    assert counts == dict.fromkeys(counts, 200) and len(counts) == 7
    from uuv_sim.bag import read_record

    assert np.isnan(read_record(out).eta[:, 0]).sum() == c["rejected_no_fix"]


def test_offline_stopped_run_exits_3_with_the_reason_in_metrics(tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    path = scenario_file(tmp_path, guards={"max_position_error_m": 5.0, "grace_s": 0.5})
    out = tmp_path / "stopped"
    assert sim_main(["run", str(path), "--out", str(out), "--duration", "5", "--no-figures"]) == 3
    assert "STOPPED: divergence: position error" in capsys.readouterr().out
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["run"]["completed"] is False and metrics["run"]["stop_reason"].startswith("divergence:")
    assert metrics["run"]["steps"] == 51
