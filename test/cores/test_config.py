"""Scenario schema (uuv_common.config): the shipped files validate; every rejection names file, key, value."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from cores_helpers import NOMINAL, REPO, SCENARIO, VEHICLE

from uuv_common.config import Scenario, load_scenario
from uuv_common.errors import ConfigError


def test_shipped_scenario_validates() -> None:
    sc = load_scenario(SCENARIO)
    assert isinstance(sc, Scenario)
    assert sc.vehicle.coefficients == NOMINAL  # the brief's nominal set, read through vehicle.file
    assert "Do, J. Pan, Z. P. Jiang" in sc.vehicle.provenance
    assert sc.reference.type == "helix"
    assert (sc.reference.radius, sc.reference.omega, sc.reference.climb, sc.reference.z0) == (100.0, 0.01, 0.1, 0.6)
    assert sc.initial.eta == [-10.0, 100.0, 11.6, 0.0, 0.0] and sc.initial.nu == [0.0] * 5
    assert sc.observer.gamma1 == [8.0, 20.0, 8.0, 0.1, 1.8]
    assert sc.dt_ns == 10_000_000 and sc.n_steps == round(sc.sim.duration / sc.sim.dt)


@pytest.mark.parametrize("path", sorted((REPO / "config" / "scenarios").glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_scenario_validates(path: Path) -> None:
    load_scenario(path)


def write(tmp_path: Path, change: Callable[[dict[str, Any]], None]) -> Path:
    data = yaml.safe_load(SCENARIO.read_text())
    data["vehicle"]["file"] = str(VEHICLE)
    change(data)
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def rejects(path: Path, *fragments: str) -> str:
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    return message


def test_unknown_keys_are_rejected(tmp_path: Path) -> None:
    path = write(tmp_path, lambda d: d["controller"].update(kxx=0.6))
    rejects(path, str(path), "controller.kxx = 0.6", "Extra inputs are not permitted")
    path = write(tmp_path, lambda d: d.update(durration=5))
    rejects(path, str(path), "durration = 5")


def test_negative_mass_inline_is_rejected(tmp_path: Path) -> None:
    coefficients = {**NOMINAL, "m11": -215.0}
    path = write(tmp_path, lambda d: d.update(vehicle={"coefficients": coefficients}))
    message = rejects(path, str(path), "coefficients.m11 = -215.0", "> 0")
    assert re.search(r"^\s*vehicle\b", message, re.MULTILINE)


def test_negative_mass_in_the_vehicle_file_names_that_file(tmp_path: Path) -> None:
    vdata = yaml.safe_load(VEHICLE.read_text())
    vdata["coefficients"]["m55"] = -80.0
    vfile = tmp_path / "bad_vehicle.yaml"
    vfile.write_text(yaml.safe_dump(vdata))
    path = write(tmp_path, lambda d: d.update(vehicle={"file": "bad_vehicle.yaml"}))  # relative to the scenario
    rejects(path, str(vfile), "m55 = -80.0")


def test_nan_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "nan.yaml"
    path.write_text(write(tmp_path, lambda d: None).read_text().replace("kx: 0.6", "kx: .nan"))
    rejects(path, str(path), "controller.kx = nan", "finite")


@pytest.mark.parametrize(
    ("section", "key", "value", "shown"),
    [("current", "direction_deg", float("nan"), "nan"), ("current", "direction_deg", float("inf"), "inf"),
     ("metrics", "steady_state_end", float("inf"), "inf"),
     pytest.param("reference", "climb", float("-inf"), "-inf")],
)
def test_non_finite_numbers_are_rejected_everywhere(
    tmp_path: Path, section: str, key: str, value: float, shown: str
) -> None:
    path = write(tmp_path, lambda d: d[section].update({key: value}))
    rejects(path, str(path), f"{section}.{key} = {shown}")


def test_perturbation_over_the_bound_is_rejected(tmp_path: Path) -> None:
    path = write(tmp_path, lambda d: d["perturbation"].update(mode="fixed", bound=0.2, delta={"Xu": 0.1, "m11": 0.3}))
    message = rejects(path, str(path), "perturbation", "'m11': 0.3", "0.2")
    assert "'Xu'" not in message  # only the offending entry is named


def test_missing_file_is_rejected(tmp_path: Path) -> None:
    rejects(tmp_path / "nope.yaml", str(tmp_path / "nope.yaml"), "cannot read")
    path = write(tmp_path, lambda d: d.update(vehicle={"file": "missing_vehicle.yaml"}))
    rejects(path, str(tmp_path / "missing_vehicle.yaml"), "cannot read")


def test_yaml_syntax_error_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("name: x\ncontroller:\n  kx: [0.6\n  ktheta: 4.9\n")
    message = rejects(path, str(path), "YAML syntax error")
    assert re.search(r"line \d+", message)


def test_overrides_are_validated_too() -> None:
    with pytest.raises(ConfigError, match=r"sim\.dt = -0\.01"):
        load_scenario(SCENARIO, overrides={"sim.dt": -0.01})
    assert load_scenario(SCENARIO, overrides={"sim.duration": 5.0}).n_steps == 500
