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


# -- one test per rejection class (issue 4); each names file, key path, value and what was expected ------


def test_unknown_keys_in_every_new_section_are_rejected(tmp_path: Path) -> None:
    path = write(tmp_path, lambda d: d.update(faults={"pose_dorp": 0.1}, guards={"max_error": 3.0}))
    rejects(path, str(path), "faults.pose_dorp = 0.1", "guards.max_error = 3.0", "Extra inputs are not permitted")


def test_missing_keys_are_named_and_the_defaults_are_the_schema_s(tmp_path: Path) -> None:
    path = write(tmp_path, lambda d: (d.pop("observer"), d["controller"].pop("kx")))
    message = rejects(path, str(path), "observer: missing", "controller.kx: missing", "has no default")
    assert "{...}" not in message  # the parent mapping is not shown as "the value"
    # every optional key left out: the schema's defaults (stated there, and only there)
    path = write(tmp_path, lambda d: [d.pop(k) for k in ("perturbation", "current", "limits", "initial", "sim",
                                                         "metrics", "seed", "description")])
    sc = load_scenario(path)
    assert (sc.sim.dt, sc.sim.duration, sc.sim.integrator, sc.seed, sc.perturbation.mode) == (0.01, 1000.0, "rk4", 0,
                                                                                             "uniform")
    assert (sc.guards.max_position_error_m, sc.guards.grace_s) == (1000.0, 100.0)
    assert not sc.faults.enabled and sc.faults.seed is None and sc.faults.pose_noise_std == [0.0] * 5


@pytest.mark.parametrize(
    ("section", "key", "value", "shown"),
    [("controller", "kx", "0.6", "controller.kx = '0.6'"),  # a quoted number is a string, not coerced
     ("controller", "kx", True, "controller.kx = True"),  # `kx: yes` is not 1.0
     ("controller", "A", 1.0, "controller.A = 1.0"),  # a scalar where a vector is expected
     ("sim", "substeps", 1.5, "sim.substeps = 1.5"),
     ("sim", "integrator", "rk5", "sim.integrator = 'rk5'"),
     ("seed", None, "x", "seed = 'x'"),
     ("faults", "delay_steps", 2.5, "faults.delay_steps = 2.5")],
)
def test_wrong_types_are_rejected(tmp_path: Path, section: str, key: str | None, value: Any, shown: str) -> None:
    def change(d: dict[str, Any]) -> None:
        if key is None:
            d[section] = value
        else:
            d.setdefault(section, {})[key] = value

    rejects(write(tmp_path, change), shown)


def test_yaml_1_2_floats_are_numbers() -> None:
    sc = load_scenario(SCENARIO, overrides={"sim.duration": 1e3})
    assert sc.sim.duration == 1000.0
    from uuv_common.config import safe_load

    assert safe_load("a: 1e3\nb: -2E-5\nc: '1e3'") == {"a": 1000.0, "b": -2e-05, "c": "1e3"}


@pytest.mark.parametrize(
    ("dotted", "value", "fragment"),
    [("faults.pose_noise_std", [0.1, 0.1, float("inf"), 0.0, 0.0], "faults.pose_noise_std.2 = inf"),
     ("guards.max_position_error_m", float("nan"), "guards.max_position_error_m = nan"),
     ("initial.eta", [0.0, 0.0, float("nan"), 0.0, 0.0], "initial.eta.2 = nan")],
)
def test_non_finite_numbers_in_lists_and_guards(dotted: str, value: Any, fragment: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(fragment)):
        load_scenario(SCENARIO, overrides={dotted: value})


@pytest.mark.parametrize("name", ["m55", "Xu", "Mqq"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_zero_or_negative_inertia_and_damping_are_rejected(tmp_path: Path, name: str, value: float) -> None:
    path = write(tmp_path, lambda d: d.update(vehicle={"coefficients": {**NOMINAL, name: value}}))
    rejects(path, str(path), f"coefficients.{name} = {value!r}", "> 0")


@pytest.mark.parametrize(
    ("overrides", "fragment"),
    [({"sim.dt": 0.0}, "sim.dt = 0.0"), ({"sim.duration": 0.0}, "sim.duration = 0.0"),
     ({"sim.duration": -5.0}, "sim.duration = -5.0"),
     ({"sim.duration": 0.004}, "shorter than one step"),
     ({"sim.dt": 1e-10}, "whole number of nanoseconds"),
     ({"metrics.steady_state_start": 500.0, "metrics.steady_state_end": 400.0}, "steady_state_end = 400.0"),
     ({"guards.grace_s": -1.0}, "guards.grace_s = -1.0"), ({"guards.max_position_error_m": 0.0},
                                                           "guards.max_position_error_m = 0.0")],
)
def test_non_positive_steps_durations_and_windows_are_rejected(overrides: dict[str, Any], fragment: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(fragment)):
        load_scenario(SCENARIO, overrides=overrides)


@pytest.mark.parametrize(
    ("dotted", "value"),
    [("controller.B", [0.0, 1.0, 1.0]),  # l4 = B_u - mu_1/2 > 0 in (49)-(50) needs B > 0
     ("controller.D", [1.0, 0.0, 1.0]), ("controller.A", [-0.1, 1.0, 1.0]),
     ("controller.alpha", [0.0, 0.12, 0.2]), ("controller.alpha", [float("inf"), 0.12, 0.2]),
     ("controller.lambda", [0.8, 0.0, 0.6]), ("controller.eta", [0.1, 0.8, -0.5]),
     ("controller.kpsi", 0.0), ("controller.ktheta", -4.9), ("controller.uncertainty_bound", 1.0),
     ("observer.gamma1", [8.0, 20.0, 8.0, 0.0, 1.8]), ("observer.eps0", [0.5, 0.5, 0.5, 0.1, -0.1]),
     ("observer.eps1", [0.0, 1.0, 1.0, 4.0, 8.0]), ("observer.T0", [0.04, 0.04, 0.0, 0.04, 0.04]),
     ("observer.gamma2_hat0", [0.0, 0.0, -1.0, 0.0, 0.0])],
)
def test_gains_outside_the_ranges_of_the_proofs_are_rejected(dotted: str, value: Any) -> None:
    with pytest.raises(ConfigError) as info:
        load_scenario(SCENARIO, overrides={dotted: value})
    message = str(info.value)
    assert str(SCENARIO) in message and dotted.replace("lambda", "lambda") in message, message
    assert "greater than" in message or "less than" in message or "finite" in message, message


def test_gains_at_the_edges_of_their_ranges_are_accepted() -> None:
    sc = load_scenario(SCENARIO, overrides={"controller.A": [0.0, 0.0, 0.0], "controller.alpha": [0.1, 0.12, 0.2]})
    assert sc.controller.A == [0.0, 0.0, 0.0] and sc.controller.alpha == [0.1, 0.12, 0.2]  # printed alpha < 1
    assert load_scenario(SCENARIO, overrides={"controller.alpha": [1.5] * 3}).controller.alpha == [1.5] * 3


@pytest.mark.parametrize(
    ("dotted", "value", "fragment"),
    [("faults.pose_drop", 1.5, "faults.pose_drop = 1.5"), ("faults.pose_delay", -0.1, "faults.pose_delay = -0.1"),
     ("faults.pose_duplicate", 2, "faults.pose_duplicate = 2"), ("faults.delay_steps", 0, "faults.delay_steps = 0"),
     ("faults.pose_noise_std", [0.1, -0.1, 0.0, 0.0, 0.0], "faults.pose_noise_std.1 = -0.1"),
     ("faults.pose_noise_std", [0.1, 0.1], "faults.pose_noise_std = [0.1, 0.1]"),
     ("faults.seed", -1, "faults.seed = -1")],
)
def test_fault_settings_are_validated(dotted: str, value: Any, fragment: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(fragment)):
        load_scenario(SCENARIO, overrides={dotted: value})


def test_unreadable_files_are_rejected(tmp_path: Path) -> None:
    rejects(tmp_path, str(tmp_path), "cannot read file")  # a directory
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"name: \xff\xfe\x00bad\n")
    rejects(binary, str(binary), "cannot read file")
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    rejects(empty, str(empty), "expected a mapping")


def test_yaml_syntax_error_in_the_vehicle_file_names_it_and_its_line(tmp_path: Path) -> None:
    vfile = tmp_path / "v.yaml"
    vfile.write_text("name: v\ncoefficients:\n  m11: 215\n  m22: [265\n")
    path = write(tmp_path, lambda d: d.update(vehicle={"file": str(vfile)}))
    message = rejects(path, str(vfile), "YAML syntax error")
    assert re.search(r"line [45]", message), message


def test_yaml_tags_that_construct_objects_are_not_evaluated(tmp_path: Path) -> None:
    path = tmp_path / "evil.yaml"
    path.write_text("name: !!python/object/apply:os.system ['echo pwned']\n")
    rejects(path, str(path), "YAML syntax error")
