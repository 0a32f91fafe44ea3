"""Monte Carlo campaigns (uuv_sim.campaign): local run, resume, a real local Dask cluster, config rejection."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import pytest
import yaml

from uuv_common.errors import ConfigError
from uuv_sim.campaign import CampaignError, expand_runs, load_campaign, read_table, rerun_metrics, run_campaign
from uuv_sim.cli import sim_main

REPO = Path(__file__).resolve().parents[2]
HELIX = REPO / "config" / "scenarios" / "paper_helix.yaml"

TINY: dict[str, Any] = {
    "name": "tiny",
    "base": str(HELIX),
    "seed": 7,
    "draws": 3,
    "currents": {"kind": "grid", "speed": [0.0, 0.75], "direction_deg": [60.0]},
    "initial_offsets": {"eta_half_width": [1.0, 1.0, 0.5, 0.0, 0.05]},
    "duration": 3.0,
    "metrics": {"steady_state_start": 1.0},
    "worst_k": 1,
    "failed_k": 0,
}


def write(tmp_path: Path, data: dict[str, Any], name: str = "campaign.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def rows_by_id(out: Path) -> dict[str, dict[str, Any]]:
    return {r["run_id"]: r for r in read_table(out / "runs.csv")}


@pytest.fixture(scope="module")
def local_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("campaign")
    path = write(tmp, TINY)
    out = tmp / "out"
    assert sim_main(["campaign", str(path), "--out", str(out), "--jobs", "2", "--quiet"]) == 0
    return path, out


def test_campaign_writes_table_summary_figures_and_worst_bags(local_run: tuple[Path, Path]) -> None:
    path, out = local_run
    rows = rows_by_id(out)
    assert sorted(rows) == sorted(s.run_id for s in expand_runs(load_campaign(path)))
    assert len(rows) == 6 and all(r["steps"] == 300 for r in rows.values())
    assert {r["group"] for r in rows.values()} == {"no current", "current 0.75 m/s at 60 deg"}
    assert all(abs(r["delta_m11"]) <= 0.2 for r in rows.values())
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 6 and set(summary["groups"]) == {"no current", "current 0.75 m/s at 60 deg"}
    g = summary["groups"]["current 0.75 m/s at 60 deg"]
    assert g["quantities"]["x_e"]["paper"]["abs_max"] == 2.6 and "p95" in g["quantities"]["x_e"]["percentiles_max_abs"]
    [worst] = summary["worst"]
    assert worst["reproduced"] is True
    assert sorted(p.name for p in (out / "worst" / worst["run_id"]).iterdir()) == ["bag", "figures", "metrics.json",
                                                                                  "run.yaml"]
    assert (out / "figures" / "error_distributions.png").stat().st_size > 10_000
    assert (out / "figures" / "envelope_no_current.png").exists()


def test_a_campaign_run_equals_that_run_alone(local_run: tuple[Path, Path]) -> None:
    path, out = local_run
    camp = load_campaign(path)
    spec = expand_runs(camp)[4]
    alone = rerun_metrics(camp, spec)
    row = rows_by_id(out)[spec.run_id]
    for q, m in alone["quantities"].items():
        assert row[f"{q}_max_abs"] == m["max_abs"], q


def test_resume_redoes_only_the_missing_runs(local_run: tuple[Path, Path], tmp_path: Path) -> None:
    path, out = local_run
    first = rows_by_id(out)
    copy = tmp_path / "resumed"
    res = run_campaign(path, copy, jobs=1, figures=False, quiet=True, overrides={"worst_k": 0, "failed_k": 0})
    assert res.ran_now == 6
    # an interruption: the last two runs never reached the table, and a row was cut off mid-write
    lines = (copy / "runs.csv").read_text().splitlines(keepends=True)
    (copy / "runs.csv").write_text("".join(lines[:-2]) + lines[-2][: len(lines[-2]) // 2])
    again = run_campaign(path, copy, jobs=1, figures=False, quiet=True, overrides={"worst_k": 0, "failed_k": 0})
    assert again.ran_now == 2 and again.runs == 6
    assert rows_by_id(copy) == first
    last = run_campaign(path, copy, jobs=1, figures=False, quiet=True, overrides={"worst_k": 0, "failed_k": 0})
    assert last.ran_now == 0
    with open(copy / "runs.csv", newline="") as fh:
        assert len(list(csv.reader(fh))) == 7  # header + 6 rows, nothing duplicated
    with pytest.raises(CampaignError, match="holds a different campaign"):
        run_campaign(path, copy, jobs=1, figures=False, quiet=True, overrides={"worst_k": 0, "failed_k": 0, "draws": 4})


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_campaign_on_a_local_dask_cluster(local_run: tuple[Path, Path], tmp_path: Path) -> None:
    from distributed import LocalCluster

    path, out = local_run
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      host="127.0.0.1") as cluster:
        res = run_campaign(path, tmp_path / "dask", cluster=cluster.scheduler_address, figures=False, quiet=True,
                           overrides={"worst_k": 0, "failed_k": 0, "chunk_size": 2})
    assert res.ran_now == 6
    assert rows_by_id(tmp_path / "dask") == rows_by_id(out)  # the same numbers as the local process pool


def test_unreachable_cluster_is_one_error(local_run: tuple[Path, Path], tmp_path: Path) -> None:
    path, _ = local_run
    with pytest.raises(CampaignError, match=r"--cluster tcp://127\.0\.0\.1:1: cannot connect"):
        run_campaign(path, tmp_path / "x", cluster="tcp://127.0.0.1:1", quiet=True, overrides={"draws": 1},
                     connect_timeout=2.0)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"draws": 0}, r"draws = 0: Input should be greater than or equal to 1"),
        ({"perturbation_bound": 0.3}, r"perturbation_bound = 0\.3: Input should be less than or equal to 0\.2"),
        ({"currents": {"kind": "grid", "speed": [-1.0]}}, r"currents\.speed\.0 = -1\.0: Input should be greater"),
        ({"currents": {"kind": "uniform", "speed": [1.0, 0.5]}}, r"currents = .*speed = \[1\.0, 0\.5\]: expected"),
        ({"currents": {"kind": "spiral"}}, r"currents = .*does not match any of the expected tags: 'grid', 'uniform'"),
        ({"gains": [{"name": "a", "overrides": {"sim.dt": 0.02}}]},
         r"gains\.0\.overrides = .*may only override observer\.\* and controller\.\* keys"),
        ({"gains": [{"name": "a"}, {"name": "a"}]}, r"gains = .*names \['a'\] appear more than once"),
        ({"gains": [{"name": "neg", "overrides": {"controller.kx": -1.0}}]},
         r"(?s)gains\.0 \('neg'\): invalid scenario.*controller\.kx = -1\.0: Input should be greater than 0"),
        ({"worst_k": "many"}, r"worst_k = 'many': Input should be a valid integer"),
        ({"colour": "red"}, r"colour = 'red': Extra inputs are not permitted"),
        ({"base": "nope.yaml"}, r"base = 'nope\.yaml': expected a scenario file"),
        ({"duration": -1.0}, r"duration = -1\.0: Input should be greater than 0"),
    ],
)
def test_bad_campaign_files_are_rejected_with_file_key_value_and_expectation(
    tmp_path: Path, change: dict[str, Any], match: str
) -> None:
    path = write(tmp_path, {**TINY, **change})
    with pytest.raises(ConfigError, match=match) as info:
        load_campaign(path)
    assert str(path) in str(info.value)


def test_cli_reports_a_bad_campaign_as_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, {**TINY, "draws": -1})
    assert sim_main(["campaign", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "draws = -1" in err
