"""Scenario files: one validated schema for the offline runner and the ROS graph alike.

A scenario names everything a run needs (vehicle, perturbation, current, reference, initial state,
gains, step, integrator, duration, metrics window, runtime guards, injected faults). Defaults live here,
in the schema, and nowhere else. Every rejection is a :class:`ConfigError` naming the file, the key path,
the value and what was expected.

Numbers must be numbers: a YAML boolean or a quoted string where a number is expected is rejected, not
coerced (``kx: yes`` is not 1.0). YAML files are read with a safe loader (``yaml.SafeLoader`` plus the
YAML 1.2 float forms, so ``1e3`` is the number 1000, not the string "1e3"); nothing in a file is evaluated.

Gain ranges (what the stability analysis (45)-(50) needs): kx, ktheta, kpsi, lambda, eta > 0; the shunting
filter (35) A >= 0 and B, D > 0 (l4 = B_u - mu_1/2 > 0 in (49)-(50) needs B > 0; D > 0 lets the filter
output go negative at all); alpha > 0 and finite. The paper's text says alpha in (1, 2), but its printed
values are 0.1 / 0.12 / 0.2 and the shipped scenarios use the printed ones, so any alpha > 0 is accepted
(docs/reproduction.md measures both). Observer: gamma1, eps0, eps1, T0 > 0.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, field_validator, model_validator

from uuv_common.errors import ConfigError
from uuv_common.model import COEFFICIENT_NAMES, PERTURBED_NAMES

__all__ = [
    "ControllerConfig",
    "CurrentConfig",
    "FaultsConfig",
    "GuardsConfig",
    "LimitsConfig",
    "ObserverConfig",
    "PerturbationConfig",
    "Scenario",
    "SimConfig",
    "load_scenario",
    "load_yaml",
    "safe_load",
    "scenario_from_dict",
]



def _number(v: Any) -> Any:
    """Reject what lax validation would coerce into a number: booleans and strings."""
    if isinstance(v, (bool, str)):
        raise ValueError(f"expected a number, got the {type(v).__name__} {v!r}")
    return v


def _integer(v: Any) -> Any:
    """Reject booleans, strings and non-integral floats where an integer is expected."""
    if isinstance(v, (bool, str)) or (isinstance(v, float) and not v.is_integer()):
        raise ValueError(f"expected an integer, got the {type(v).__name__} {v!r}")
    return v


Float = Annotated[float, BeforeValidator(_number)]
Int = Annotated[int, BeforeValidator(_integer)]
Pos = Annotated[float, BeforeValidator(_number), Field(gt=0)]
NonNeg = Annotated[float, BeforeValidator(_number), Field(ge=0)]
Fraction = Annotated[float, BeforeValidator(_number), Field(ge=0, le=1)]
Vec5 = Annotated[list[Float], Field(min_length=5, max_length=5)]
Vec3 = Annotated[list[Float], Field(min_length=3, max_length=3)]
PosVec5 = Annotated[list[Pos], Field(min_length=5, max_length=5)]
PosVec3 = Annotated[list[Pos], Field(min_length=3, max_length=3)]
NonNegVec3 = Annotated[list[NonNeg], Field(min_length=3, max_length=3)]
NonNegVec5 = Annotated[list[NonNeg], Field(min_length=5, max_length=5)]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class VehicleConfig(Strict):
    """Nominal coefficients of eq. (4): inline, or from a parameter-set file (path relative to the scenario)."""

    file: str | None = None
    name: str = ""
    provenance: str = ""
    coefficients: dict[str, Float] | None = None

    @model_validator(mode="after")
    def _one_source(self) -> VehicleConfig:
        if self.coefficients is None:
            raise ValueError("give the nominal coefficients, inline or through 'file'")
        missing = [k for k in COEFFICIENT_NAMES if k not in self.coefficients]
        unknown = [k for k in self.coefficients if k not in COEFFICIENT_NAMES]
        if missing or unknown:
            raise ValueError(
                f"coefficients: missing {missing}, unknown {unknown}; expected exactly {list(COEFFICIENT_NAMES)}"
            )
        for k, v in self.coefficients.items():
            if not math.isfinite(v):
                raise ValueError(f"coefficients.{k} = {v!r}: expected a finite number")
            if k != "BGzW" and v <= 0:
                raise ValueError(f"coefficients.{k} = {v!r}: expected a value > 0 (masses, inertias, drag)")
        return self


class PerturbationConfig(Strict):
    """True plant = nominal x (1 + d): ``none``, a ``fixed`` draw, or a seeded ``uniform`` draw in [-bound, bound]."""

    mode: Literal["none", "fixed", "uniform"] = "uniform"
    bound: Annotated[float, BeforeValidator(_number), Field(ge=0, lt=1)] = 0.2
    delta: dict[str, Float] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _check(self) -> PerturbationConfig:
        unknown = [k for k in self.delta if k not in PERTURBED_NAMES]
        if unknown:
            raise ValueError(f"delta: unknown coefficients {unknown}; perturbable are {list(PERTURBED_NAMES)}")
        if self.mode == "fixed" and not self.delta:
            raise ValueError("mode 'fixed' needs a 'delta' mapping")
        if self.mode != "fixed" and self.delta:
            raise ValueError(f"'delta' is only read with mode 'fixed', not {self.mode!r}")
        over = {k: v for k, v in self.delta.items() if abs(v) > self.bound}
        if over:
            raise ValueError(f"delta {over} exceeds the stated bound {self.bound}")
        return self


class CurrentConfig(Strict):
    """Constant ocean current in {n}: speed V_c (m/s) and direction beta_c (deg), eq. (52)."""

    speed: NonNeg = 0.0
    direction_deg: Float = 0.0


class PolyTerm(Strict):
    kind: Literal["poly"]
    coeffs: Annotated[list[Float], Field(min_length=1)]


class SinTerm(Strict):
    kind: Literal["sin"]
    amplitude: Float
    omega: Float
    phase: Float = 0.0


Term = Annotated[PolyTerm | SinTerm, Field(discriminator="kind")]


class HelixReference(Strict):
    """The helix of eq. (53)."""

    type: Literal["helix"]
    radius: Pos = 100.0
    omega: Pos = 0.01
    climb: Float = 0.1
    z0: Float = 0.6


class LineReference(Strict):
    type: Literal["line"]
    start: Vec3
    velocity: Vec3


class CustomReference(Strict):
    """Any smooth trajectory: each axis a sum of polynomial and sinusoid terms (exact derivatives)."""

    type: Literal["custom"]
    x: Annotated[list[Term], Field(min_length=1)]
    y: Annotated[list[Term], Field(min_length=1)]
    z: Annotated[list[Term], Field(min_length=1)]


Reference = Annotated[HelixReference | LineReference | CustomReference, Field(discriminator="type")]


class LimitsConfig(Strict):
    """Feasibility (5) limits and the pitch guard of T(Theta)."""

    min_turn_radius: Pos = 10.0
    max_pitch_deg: Annotated[float, BeforeValidator(_number), Field(gt=0, lt=90)] = 30.0
    pitch_guard_deg: Annotated[float, BeforeValidator(_number), Field(gt=0, lt=90)] = 85.0


class InitialConfig(Strict):
    eta: Vec5 = Field(default_factory=lambda: [-10.0, 100.0, 11.6, 0.0, 0.0])
    nu: Vec5 = Field(default_factory=lambda: [0.0] * 5)

    @field_validator("eta")
    @classmethod
    def _pitch(cls, v: list[float]) -> list[float]:
        if abs(v[3]) >= math.pi / 2:
            raise ValueError(f"initial pitch {v[3]!r} rad: expected |theta| < pi/2")
        return v


class ObserverConfig(Strict):
    """Gains of (28): gamma1, eps0, eps1 (all > 0), low-pass time constant T0 (s) and initial conditions."""

    gamma1: PosVec5
    eps0: PosVec5
    eps1: PosVec5
    T0: PosVec5
    nu_hat0: Vec5 = Field(default_factory=lambda: [0.0] * 5)
    gamma2_hat0: NonNegVec5 = Field(default_factory=lambda: [0.0] * 5)


class ControllerConfig(Strict):
    """Gains of (32), (35), (39), (43), ordered (u, q, r). A >= 0; B, D, k, lambda, alpha, eta > 0.

    alpha: the paper's text says (1, 2) but prints 0.1 / 0.12 / 0.2; any finite alpha > 0 is accepted.
    """

    kx: Pos
    ktheta: Pos
    kpsi: Pos
    A: NonNegVec3
    B: PosVec3
    D: PosVec3
    lam: PosVec3 = Field(alias="lambda")
    alpha: PosVec3
    eta: PosVec3
    uncertainty_bound: Annotated[float, BeforeValidator(_number), Field(ge=0, lt=1)] = 0.2

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, populate_by_name=True)


class SimConfig(Strict):
    """Step (s), duration (s), integrators. The step must be a whole number of nanoseconds."""

    dt: Pos = 0.01
    duration: Pos = 1000.0
    integrator: Literal["rk4", "euler"] = "rk4"
    substeps: Annotated[int, BeforeValidator(_integer), Field(ge=1, le=1000)] = 1
    observer_integrator: Literal["rk4", "euler"] = "rk4"
    observer_substeps: Annotated[int, BeforeValidator(_integer), Field(ge=1, le=1000)] = 1

    @field_validator("dt")
    @classmethod
    def _whole_ns(cls, v: float) -> float:
        ns = round(v * 1e9)
        if ns < 1 or abs(ns - v * 1e9) > 1e-3:
            raise ValueError(f"dt = {v!r} s: expected a whole number of nanoseconds >= 1 ns")
        return v


class MetricsConfig(Strict):
    """Steady-state window [start, end] (s) for the metrics; end defaults to the end of the run."""

    steady_state_start: NonNeg = 300.0
    steady_state_end: Pos | None = None

    @model_validator(mode="after")
    def _ordered(self) -> MetricsConfig:
        if self.steady_state_end is not None and self.steady_state_end <= self.steady_state_start:
            raise ValueError(f"steady_state_end = {self.steady_state_end!r}: expected more than "
                             f"steady_state_start = {self.steady_state_start!r}")
        return self


class GuardsConfig(Strict):
    """Runtime guards besides the pitch guard of ``limits``: the divergence detector.

    The run is stopped (``completed: false``, the reason in run.yaml and metrics.json, the bag closed) at
    the first step k with t_k >= ``grace_s`` where the position error |p - p_R| in {n}, from the pose the
    controller uses (the measured pose, or the estimate's when the measurement is missing), exceeds
    ``max_position_error_m``. ``null`` disables it. The default is far outside anything a tracking run of
    the shipped scenarios reaches (their worst, the printed filter gains, stays within a few hundred m).
    """

    max_position_error_m: Pos | None = 1000.0
    grace_s: NonNeg = 100.0


class FaultsConfig(Strict):
    """Faults injected into the measured-pose channel (uuv_common.faults), seeded and reproducible.

    At every step the channel draws three uniforms and five normals from its own generator (seeded from
    ``seed``, or from the scenario seed when ``seed`` is null, on a stream separate from the perturbation
    draw), whatever the outcome, so the noise sequence does not change with the drop rate and a 10 % drop
    set is contained in the 30 % one. From ``start_s`` on, a pose is, in this order of precedence:
    dropped (``pose_drop``: published for its step as a no-fix, NaN pose), delayed (``pose_delay``: published
    as a no-fix for its step and its real value ``delay_steps`` steps later with its old stamp, where it
    is rejected as out-of-step), or duplicated (``pose_duplicate``: published twice, the second rejected).
    ``pose_noise_std`` (x, y, z in m; theta, psi in rad) is zero-mean Gaussian noise on every pose from
    step 0 on. The step-0 pose is never dropped or delayed: the observer starts from the first fix.
    """

    seed: Annotated[int, BeforeValidator(_integer), Field(ge=0)] | None = None
    start_s: NonNeg = 0.0
    pose_drop: Fraction = 0.0
    pose_delay: Fraction = 0.0
    delay_steps: Annotated[int, BeforeValidator(_integer), Field(ge=1, le=1_000_000)] = 10
    pose_duplicate: Fraction = 0.0
    pose_noise_std: NonNegVec5 = Field(default_factory=lambda: [0.0] * 5)

    @property
    def enabled(self) -> bool:
        """True if any fault is configured (with none, the channel is not even built)."""
        return bool(self.pose_drop or self.pose_delay or self.pose_duplicate or any(self.pose_noise_std))


class Scenario(Strict):
    """A complete, validated scenario."""

    name: str
    description: str = ""
    seed: Annotated[int, BeforeValidator(_integer), Field(ge=0)] = 0
    vehicle: VehicleConfig
    perturbation: PerturbationConfig = Field(default_factory=PerturbationConfig)
    current: CurrentConfig = Field(default_factory=CurrentConfig)
    reference: Reference
    limits: LimitsConfig = Field(default_factory=LimitsConfig)
    initial: InitialConfig = Field(default_factory=InitialConfig)
    observer: ObserverConfig
    controller: ControllerConfig
    sim: SimConfig = Field(default_factory=SimConfig)
    metrics: MetricsConfig = Field(default_factory=MetricsConfig)
    guards: GuardsConfig = Field(default_factory=GuardsConfig)
    faults: FaultsConfig = Field(default_factory=FaultsConfig)

    @model_validator(mode="after")
    def _at_least_one_step(self) -> Scenario:
        if self.n_steps < 1:
            raise ValueError(f"sim.duration = {self.sim.duration!r} s is shorter than one step sim.dt = "
                             f"{self.sim.dt!r} s: expected duration >= dt")
        return self

    @property
    def dt_ns(self) -> int:
        return round(self.sim.dt * 1e9)

    @property
    def n_steps(self) -> int:
        return round(self.sim.duration / self.sim.dt)


class _SafeLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` (no tags that construct objects, nothing evaluated) that also reads the YAML 1.2
    float forms without a dot (``1e3``, ``-2E-5``) as floats; PyYAML's YAML 1.1 resolver makes them strings."""


_SafeLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def safe_load(text: str) -> Any:
    """Parse YAML text safely (see :class:`_SafeLoader`); raises ``yaml.YAMLError``."""
    return yaml.load(text, Loader=_SafeLoader)  # a SafeLoader subclass: as safe as yaml.safe_load


def load_yaml(path: Path) -> Any:
    """Read a YAML file with a safe loader; wrap I/O and syntax errors (with their line) in ConfigError."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        why = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        raise ConfigError(f"{path}: cannot read file: {why}") from err
    try:
        return safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(err, "problem", None) or str(err)
        raise ConfigError(f"{path}: YAML syntax error{where}: {problem}") from err


_UNION_TAGS = {"reference": ("helix", "line", "custom"), "term": ("poly", "sin")}


def _user_path(loc: tuple[int | str, ...]) -> list[int | str]:
    """The key path as the user wrote it: drop the union tags pydantic inserts (``reference.helix.climb``)."""
    out: list[int | str] = []
    for p in loc:
        prev = out[-1] if out else None
        if prev == "reference" and p in _UNION_TAGS["reference"]:
            continue
        if isinstance(prev, int) and p in _UNION_TAGS["term"]:
            continue
        if isinstance(p, str) and p.startswith("function-"):
            continue
        out.append(p)
    return out


def _format_validation(source: str, err: ValidationError) -> str:
    lines = [f"{source}: invalid scenario ({err.error_count()} problem(s))"]
    for e in err.errors(include_url=False):
        loc = ".".join(str(p) for p in _user_path(e["loc"])) or "<root>"
        if e["type"] == "missing":
            lines.append(f"  {loc}: missing: this key has no default and must be given")
            continue
        value = e.get("input")
        msg = str(e["msg"]).removeprefix("Value error, ")
        if isinstance(value, dict):  # a check of a whole section: its message names the keys and values
            lines.append(f"  {loc}: {msg}")
            continue
        shown = repr(value)
        if len(shown) > 80:
            shown = shown[:77] + "..."
        lines.append(f"  {loc} = {shown}: {msg}")
    return "\n".join(lines)


def scenario_from_dict(data: Any, *, source: str = "<dict>", base_dir: Path | None = None) -> Scenario:
    """Validate a mapping as a :class:`Scenario`; a ``vehicle.file`` is read relative to ``base_dir``."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: <root> = {type(data).__name__}: expected a mapping of scenario keys")
    data = dict(data)
    vehicle = data.get("vehicle")
    if isinstance(vehicle, dict) and vehicle.get("file") is not None:
        vpath = Path(vehicle["file"])
        if not vpath.is_absolute() and base_dir is not None:
            vpath = base_dir / vpath
        vdata = load_yaml(vpath)
        if not isinstance(vdata, dict):
            raise ConfigError(f"{vpath}: <root>: expected a mapping with 'coefficients'")
        extra = set(vdata) - {"name", "provenance", "coefficients"}
        if extra:
            raise ConfigError(f"{vpath}: unknown keys {sorted(extra)}: expected name, provenance, coefficients")
        merged = {**vdata, **{k: v for k, v in vehicle.items() if k != "file"}, "file": str(vehicle["file"])}
        try:
            VehicleConfig.model_validate(merged)
        except ValidationError as err:
            raise ConfigError(_format_validation(str(vpath), err).replace("<root>", "coefficients")) from err
        data["vehicle"] = merged
    try:
        return Scenario.model_validate(data)
    except ValidationError as err:
        raise ConfigError(_format_validation(source, err)) from err


def load_scenario(path: str | Path, *, overrides: dict[str, Any] | None = None) -> Scenario:
    """Load and validate a scenario file. ``overrides`` maps dotted keys (``sim.duration``) to values."""
    path = Path(path)
    data = load_yaml(path)
    if overrides and isinstance(data, dict):
        for dotted, value in overrides.items():
            node = data
            *parents, leaf = dotted.split(".")
            for key in parents:
                node = node.setdefault(key, {})
            node[leaf] = value
    return scenario_from_dict(data, source=str(path), base_dir=path.parent)
