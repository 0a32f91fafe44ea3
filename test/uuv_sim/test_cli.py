"""The command-line tools, called in-process on a shortened run of the paper's helix scenario."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from uuv_common.config import scenario_from_dict
from uuv_sim import rundir
from uuv_sim.bag import TOPICS, read_record
from uuv_sim.cli import bag_main, sim_main
from uuv_sim.plots import FIGURES

SCENARIO = Path(__file__).resolve().parents[2] / "config" / "scenarios" / "paper_helix.yaml"
STEPS = 500  # 5 s at 0.01 s


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "helix"
    assert sim_main(["run", str(SCENARIO), "--out", str(out), "--duration", "5", "--quiet"]) == 0
    return out


def test_run_writes_a_complete_run_directory(run_dir: Path) -> None:
    assert sorted(p.name for p in run_dir.iterdir()) == ["bag", "figures", "metrics.json", "run.yaml"]
    assert [p.name for p in run_dir.parent.iterdir() if p.name.startswith(".")] == []  # no partial leftovers
    meta = yaml.safe_load((run_dir / "run.yaml").read_text())
    assert list(meta)[:5] == ["format", "scenario", "resolved", "run", "bag"]
    res = meta["resolved"]
    for key in ("nominal", "true", "delta", "current_n", "dt_ns", "n_steps", "seed", "paper_case"):
        assert key in res, key
    assert res["n_steps"] == STEPS and res["seed"] == 2024 and res["paper_case"] == "no_current"
    assert set(res["delta"]) and all(abs(d) <= 0.2 for d in res["delta"].values())
    for name, d in res["delta"].items():
        assert res["true"][name] == pytest.approx(res["nominal"][name] * (1 + d), rel=1e-12)
    assert meta["run"]["completed"] is True and meta["run"]["steps_recorded"] == STEPS
    sw = meta["software"]
    for key in ("python", "numpy", "rosbags", "packages", "git"):
        assert key in sw, key
    sc = scenario_from_dict(meta["scenario"], source="run.yaml")  # the scenario section reloads on its own
    assert sc.sim.duration == 5.0 and sc.controller.kx == 0.6
    rec = read_record(run_dir)
    assert len(rec) == STEPS and rec.t_ns[-1] == (STEPS - 1) * 10_000_000
    assert np.isfinite(rec.tau).all()
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert list(metrics) == ["format", "paper_case", "run", "window", "frames", "quantities", "summary", "warnings"]
    assert metrics["run"]["steps"] == STEPS and metrics["run"]["completed"] is True
    assert {"x_e", "y_e", "z_e", "x_tilde", "psi_e", "u_e", "r_tilde"} <= set(metrics["quantities"])
    assert metrics["window"]["steps"] == 0 and metrics["warnings"]  # 5 s run, window starts at 300 s
    assert sorted(p.name for p in (run_dir / "figures").iterdir()) == sorted(FIGURES.values())
    assert len(FIGURES) == 7


def test_info(run_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert bag_main(["info", str(run_dir), "--scan"]) == 0
    out = capsys.readouterr().out
    for topic, msgtype in TOPICS.items():
        assert topic in out and msgtype in out
    assert f"messages:  {7 * STEPS}" in out
    assert "start:     0.000000000 s" in out and "end:       4.990000000 s" in out
    assert "paper_helix" in out and "seed:         2024" in out and "no_current" in out
    assert out.count(f"{STEPS} msgs       0 missing") == 7


def test_metrics_recomputes_metrics_json_from_the_bag(run_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    original = (run_dir / "metrics.json").read_bytes()
    assert bag_main(["metrics", str(run_dir)]) == 0
    assert (run_dir / "metrics.json").read_bytes() == original  # the run's metrics came from the bag too
    assert bag_main(["metrics", str(run_dir), "--window", "1", "4"]) == 0
    out = capsys.readouterr().out
    assert "window 1 .. 4 s (301 steps)" in out and "x_e" in out and "paper bounds met" in out
    m = json.loads((run_dir / "metrics.json").read_text())
    assert m["window"] == {"start_s": 1.0, "end_s": 4.0, "steps": 301}
    assert m["quantities"]["x_e"]["max_abs"] is not None
    (run_dir / "metrics.json").write_bytes(original)


def test_plot_from_the_bag(run_dir: Path, tmp_path: Path) -> None:
    assert bag_main(["plot", str(run_dir), "--out", str(tmp_path / "figs"), "-q"]) == 0
    names = sorted(p.name for p in (tmp_path / "figs").iterdir())
    assert names == sorted(FIGURES.values())
    for name in names:  # deterministic: the same bytes as the run's own figures
        assert (tmp_path / "figs" / name).read_bytes() == (run_dir / "figures" / name).read_bytes(), name


def test_refuses_to_overwrite(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    args = ["run", str(SCENARIO), "--out", str(out), "--duration", "0.5", "--no-figures", "-q"]
    assert sim_main(args) == 0
    assert not (out / "figures").exists()
    (out / "marker").write_text("old")
    capsys.readouterr()
    assert sim_main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "exists" in err and str(out) in err and err.count("\n") == 1
    assert (out / "marker").exists()
    assert sim_main([*args, "--overwrite", "--seed", "7"]) == 0
    assert not (out / "marker").exists()
    assert yaml.safe_load((out / "run.yaml").read_text())["scenario"]["seed"] == 7


def test_bad_scenario_path_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.yaml"
    assert sim_main(["run", str(missing), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and str(missing) in err and err.count("\n") == 1
    bad = tmp_path / "bad.yaml"
    vehicle = SCENARIO.parent.parent / "vehicles" / "do_pan_jiang_2004.yaml"
    text = SCENARIO.read_text().replace("../vehicles/do_pan_jiang_2004.yaml", str(vehicle))
    bad.write_text(text.replace("kx: 0.6", "kx: -1.0"))
    assert sim_main(["run", str(bad), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "kx" in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists()
    assert bag_main(["info", str(tmp_path / "no_run")]) == 2
    assert "no such bag" in capsys.readouterr().err


def test_failure_leaves_no_run_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import uuv_sim.plots

    def boom(*args: object, **kwargs: object) -> None:
        raise RuntimeError("figure failure")

    monkeypatch.setattr(uuv_sim.plots, "make_figures", boom)
    with pytest.raises(RuntimeError, match="figure failure"):  # not our error: keeps its traceback
        sim_main(["run", str(SCENARIO), "--out", str(tmp_path / "run"), "--duration", "0.2", "-q"])
    assert list(tmp_path.iterdir()) == []
    assert rundir.RUN_FORMAT == "uuv_sim.run/1"


def test_python_dash_m() -> None:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    proc = subprocess.run([sys.executable, "-m", "uuv_sim", "run", "--help"], capture_output=True, text=True,
                          env=env, timeout=60, check=False)
    assert proc.returncode == 0 and "--duration" in proc.stdout
