"""Monte Carlo robustness campaigns: ``uuv-sim campaign CAMPAIGN.yaml --out DIR [--cluster ADDRESS] [--jobs N]``.

A campaign file names a base scenario and what to vary: N seeded perturbation draws within the stated
bound, ocean currents from a grid or a uniform distribution, optional initial pose offsets and gain
variants. Every run is the base scenario plus dotted-key overrides (``seed``, ``current``, ``initial.eta``,
``controller.*``, ...), so any run can be rerun alone; draw d uses the scenario seed ``seed + d``, i.e.
the perturbation ``uuv-sim run BASE --seed SEED+d`` would draw, and the same draw under every current and
gain variant (paired comparisons).

The runs go in chunks through :func:`uuv_sim.batch.simulate_batch` with online metrics
(:class:`~uuv_sim.batch.MetricsAccumulator`); locally over a process pool (default: every core), or on
a Dask distributed cluster with ``--cluster tcp://HOST:PORT`` (Dask rather than Ray: pure-Python wheels
that pip-install with the rest, a scheduler and workers startable by one command or in-process with
``LocalCluster`` for the tests, futures whose ``as_completed`` fits a progress bar; the work is
embarrassingly parallel numpy chunks, so Ray's actors, object store and GPU scheduling buy nothing).

``DIR`` gets:

* ``campaign.yaml`` - the validated campaign and how many runs it expands to (a rerun must match it);
* ``runs.csv`` - one row per finished run (its draw, current, offset, gains, the actual perturbation
  d of every coefficient, completion and stop reason, and max-abs/RMS/min/max/meets of every metrics
  quantity), appended chunk by chunk: an interrupted campaign resumes where it stopped;
* ``envelopes/*.npz`` - per chunk, the min/max over its runs of every quantity vs time, per group;
* ``summary.json`` - per group of runs: failures with their reasons, worst case and percentiles of
  every quantity's max-abs next to the paper's bound; the worst runs overall;
* ``figures/`` - error distributions and envelopes against the paper's bounds;
* ``worst/<run_id>/`` - a full run directory (bag, metrics, figures) for each of the ``worst_k`` completed
  runs farthest outside the paper's bounds and the ``failed_k`` runs that stopped earliest, rerun alone
  with :func:`~uuv_sim.simulate.simulate`, and ``worst/<run_id>.yaml``, its scenario.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import io
import json
import math
import os
import shutil
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures import as_completed as futures_completed
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Final, Literal

import numpy as np
import yaml
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from uuv_common.config import Scenario, load_scenario, load_yaml, scenario_from_dict
from uuv_common.errors import ConfigError, UUVError
from uuv_common.model import PERTURBED_NAMES
from uuv_reference.reference import reference_state
from uuv_sim.batch import ENVELOPE_EXTRA, MetricsAccumulator, simulate_batch
from uuv_sim.metrics import PAPER_BOUNDS, QUANTITIES, PaperCase, compute_metrics, paper_case_for
from uuv_sim.setup_run import build_setup, check_reference, perturbation_of, trajectory_of

__all__ = [
    "CAMPAIGN_FORMAT",
    "CampaignConfig",
    "CampaignError",
    "CampaignResult",
    "RunSpec",
    "expand_runs",
    "load_campaign",
    "run_campaign",
    "run_chunk",
]

CAMPAIGN_FORMAT: Final = "uuv_sim.campaign/1"
_STATS: Final = ("max_abs", "rms", "min", "max")


class CampaignError(UUVError):
    """A campaign could not be run or resumed (output directory of another campaign, cluster unreachable, ...)."""


# --------------------------------------------------------------------------------------------------------
# the campaign file

NonNeg = Annotated[float, Field(ge=0)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class CurrentGrid(_Strict):
    """Every combination of the listed speeds (m/s) and directions (deg); a zero speed is run once."""

    kind: Literal["grid"]
    speed: Annotated[list[NonNeg], Field(min_length=1)]
    direction_deg: Annotated[list[float], Field(min_length=1)] = Field(default_factory=lambda: [0.0])


class CurrentUniform(_Strict):
    """One current per draw, uniform in speed [lo, hi] (m/s) and direction [lo, hi] (deg), seeded by the draw."""

    kind: Literal["uniform"]
    speed: tuple[NonNeg, NonNeg]
    direction_deg: tuple[float, float] = (0.0, 360.0)

    @model_validator(mode="after")
    def _ordered(self) -> CurrentUniform:
        for name in ("speed", "direction_deg"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise ValueError(f"{name} = [{lo}, {hi}]: expected [low, high] with low <= high")
        return self


Currents = Annotated[CurrentGrid | CurrentUniform, Field(discriminator="kind")]


class InitialOffsets(_Strict):
    """Uniform offsets of the initial pose, per draw: eta(0) + U(-h, h) with h = [x, y, z (m), theta, psi (rad)]."""

    eta_half_width: Annotated[list[NonNeg], Field(min_length=5, max_length=5)]


class GainVariant(_Strict):
    """A named set of gain overrides: dotted keys under ``observer.`` or ``controller.`` of the scenario."""

    name: Annotated[str, Field(min_length=1)]
    overrides: dict[str, Any] = Field(default_factory=dict)

    @field_validator("overrides")
    @classmethod
    def _gains_only(cls, v: dict[str, Any]) -> dict[str, Any]:
        bad = [k for k in v if not k.startswith(("observer.", "controller."))]
        if bad:
            raise ValueError(f"keys {bad}: a gain variant may only override observer.* and controller.* keys")
        return v


class WindowConfig(_Strict):
    steady_state_start: NonNeg = 300.0
    steady_state_end: Annotated[float, Field(gt=0)] | None = None


class CampaignConfig(_Strict):
    """A validated campaign file (see the module docstring and config/campaigns/paper_robustness.yaml)."""

    name: Annotated[str, Field(min_length=1)]
    description: str = ""
    base: Annotated[str, Field(min_length=1)]
    seed: Annotated[int, Field(ge=0)] = 0
    draws: Annotated[int, Field(ge=1, le=1_000_000)]
    perturbation_bound: Annotated[float, Field(gt=0, le=0.2)] = 0.2
    currents: Currents = Field(default_factory=lambda: CurrentGrid(kind="grid", speed=[0.0]))
    initial_offsets: InitialOffsets | None = None
    gains: list[GainVariant] = Field(default_factory=list)
    duration: Annotated[float, Field(gt=0)] | None = None
    metrics: WindowConfig | None = None
    worst_k: Annotated[int, Field(ge=0, le=100)] = 5
    failed_k: Annotated[int, Field(ge=0, le=100)] = 2
    chunk_size: Annotated[int, Field(ge=1, le=10_000)] | None = None
    envelope_every_s: Annotated[float, Field(gt=0)] = 1.0

    @field_validator("gains")
    @classmethod
    def _unique(cls, v: list[GainVariant]) -> list[GainVariant]:
        names = [g.name for g in v]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"gain variant names {dup} appear more than once: expected unique names")
        return v


_TAGS: Final = {"currents": ("grid", "uniform")}


def _format_validation(source: str, err: ValidationError) -> str:
    lines = [f"{source}: invalid campaign ({err.error_count()} problem(s))"]
    for e in err.errors(include_url=False):
        loc: list[int | str] = []
        for p in e["loc"]:
            if loc and isinstance(loc[-1], str) and p in _TAGS.get(loc[-1], ()):
                continue  # the union tag pydantic inserts (currents.grid.speed -> currents.speed)
            loc.append(p)
        value = e.get("input")
        shown = repr(value) if not isinstance(value, dict) else "{...}"
        if len(shown) > 80:
            shown = shown[:77] + "..."
        lines.append(f"  {'.'.join(str(p) for p in loc) or '<root>'} = {shown}: {e['msg']}")
    return "\n".join(lines)


@dataclass(frozen=True)
class LoadedCampaign:
    """A campaign file, validated, with its base scenario resolved (vehicle coefficients inline)."""

    path: Path
    config: CampaignConfig
    base_path: Path
    base: dict[str, Any]
    scenario: Scenario  # the base with the campaign's duration and window


def load_campaign(path: str | Path, *, overrides: dict[str, Any] | None = None) -> LoadedCampaign:
    """Read and validate a campaign file and its base scenario; every gain variant is validated too.

    ``overrides`` replaces top-level keys of the campaign (``draws``, ``duration``) before validation.
    Errors are :class:`~uuv_common.errors.ConfigError` naming the file, the key path, the value and the expectation.
    """
    path = Path(path)
    data = load_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: <root> = {type(data).__name__}: expected a mapping of campaign keys")
    data = {**data, **(overrides or {})}
    try:
        cfg = CampaignConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(_format_validation(str(path), err)) from err
    base_path = Path(cfg.base) if Path(cfg.base).is_absolute() else path.parent / cfg.base
    if not base_path.is_file():
        raise ConfigError(f"{path}: base = {cfg.base!r}: expected a scenario file (no file {base_path})")
    base_sc = load_scenario(base_path)
    base = base_sc.model_dump(mode="json", by_alias=True)
    base["vehicle"]["file"] = None  # coefficients are inline: each run validates without reading files
    common = _common_overrides(cfg)
    try:
        scenario = scenario_from_dict(_apply(base, common), source=f"{path}: base {base_path}")
    except ConfigError as err:
        raise ConfigError(f"{path}: duration/metrics do not fit the base scenario: {err}") from err
    check_reference(scenario, source=f"{path}: base {base_path}")  # once for every run: they share it
    for i, g in enumerate(cfg.gains):
        scenario_from_dict(_apply(base, {**common, **g.overrides}), source=f"{path}: gains.{i} ({g.name!r})")
    return LoadedCampaign(path=path, config=cfg, base_path=base_path, base=base, scenario=scenario)


def _apply(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """A deep copy of ``base`` with dotted keys (``controller.kx``) set."""
    data = copy.deepcopy(base)
    for dotted, value in overrides.items():
        node = data
        *parents, leaf = dotted.split(".")
        for key in parents:
            node = node.setdefault(key, {})
        node[leaf] = copy.deepcopy(value)
    return data


def _common_overrides(cfg: CampaignConfig) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if cfg.duration is not None:
        out["sim.duration"] = cfg.duration
    if cfg.metrics is not None:
        out["metrics"] = cfg.metrics.model_dump()
    return out


# --------------------------------------------------------------------------------------------------------
# the runs


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: which draw, current, offset and gain variant, and the overrides that make it."""

    run_id: str
    index: int
    draw: int
    seed: int
    gain: str
    current_speed: float
    current_direction_deg: float
    offset: tuple[float, ...]
    group: str
    paper_case: PaperCase
    overrides: dict[str, Any]


def _current_label(speed: float, direction: float) -> str:
    return "no current" if speed == 0.0 else f"current {speed:g} m/s at {direction:g} deg"


def expand_runs(camp: LoadedCampaign) -> list[RunSpec]:
    """Every run of the campaign, in a fixed order: gain variant, current, draw."""
    cfg = camp.config
    gains = cfg.gains or [GainVariant(name="base")]
    if isinstance(cfg.currents, CurrentGrid):
        combos: list[tuple[float, float] | None] = []
        for s in cfg.currents.speed:
            for d in cfg.currents.direction_deg if s > 0 else cfg.currents.direction_deg[:1]:
                if (s, d) not in combos:
                    combos.append((s, d))
    else:
        combos = [None]
    eta0 = list(camp.scenario.initial.eta)
    common = _common_overrides(cfg)
    specs: list[RunSpec] = []
    for gi, g in enumerate(gains):
        for ci, combo in enumerate(combos):
            for d in range(cfg.draws):
                if combo is None:
                    assert isinstance(cfg.currents, CurrentUniform)
                    rng = np.random.default_rng([cfg.seed, d, 2])
                    speed = float(rng.uniform(*cfg.currents.speed))
                    direction = float(rng.uniform(*cfg.currents.direction_deg))
                else:
                    speed, direction = combo
                offset: tuple[float, ...] = (0.0,) * 5
                if cfg.initial_offsets is not None:
                    h = np.array(cfg.initial_offsets.eta_half_width)
                    offset = tuple(float(v) for v in np.random.default_rng([cfg.seed, d, 1]).uniform(-h, h))
                case = paper_case_for(speed)
                group = case.replace("_", " ") if combo is None else _current_label(speed, direction)
                if len(gains) > 1:
                    group += f" | {g.name}"
                overrides = {
                    **common,
                    "seed": cfg.seed + d,
                    "perturbation": {"mode": "uniform", "bound": cfg.perturbation_bound},
                    "current": {"speed": speed, "direction_deg": direction},
                    **({"initial.eta": [a + b for a, b in zip(eta0, offset, strict=True)]}
                       if cfg.initial_offsets is not None else {}),
                    **g.overrides,
                }
                specs.append(RunSpec(
                    run_id=f"g{gi}-c{ci}-d{d:05d}", index=len(specs), draw=d, seed=cfg.seed + d, gain=g.name,
                    current_speed=speed, current_direction_deg=direction, offset=offset, group=group,
                    paper_case=case, overrides=overrides,
                ))
    return specs


def scenario_of(camp: LoadedCampaign, spec: RunSpec) -> Scenario:
    return scenario_from_dict(_apply(camp.base, spec.overrides), source=f"{camp.path}: run {spec.run_id}")


# --------------------------------------------------------------------------------------------------------
# one chunk (runs in a worker process, local or on a Dask worker)


def _columns() -> list[str]:
    cols = ["run_id", "index", "draw", "seed", "gain", "current_speed", "current_direction_deg",
            *(f"offset_{c}" for c in ("x", "y", "z", "theta", "psi")), "group", "paper_case", "completed",
            "stop_reason", "steps", "score", "worst_quantity", "min_pitch_deg", "max_abs_tau1", "max_abs_tau5",
            "max_abs_tau6"]
    cols += [f"delta_{n}" for n in PERTURBED_NAMES]
    for q in QUANTITIES:
        cols += [f"{q}_{s}" for s in _STATS] + [f"{q}_meets"]
    return cols


COLUMNS: Final = tuple(_columns())


def _ratio(q: dict[str, Any]) -> float | None:
    """How far a quantity is from its paper bound: <= 1 inside, > 1 outside (None: no numeric bound)."""
    b = q["paper"]
    if q["max_abs"] is None or not q["counted"]:
        return None
    if "abs_max" in b:
        return float(q["max_abs"]) / float(b["abs_max"])
    if "min" in b:
        mid, half = 0.5 * (b["min"] + b["max"]), 0.5 * (b["max"] - b["min"])
        return max(float(q["max"]) - mid, mid - float(q["min"])) / half
    return None


def score_of(metrics: dict[str, Any], completed: bool) -> tuple[float, str]:
    """A run's badness: the largest bound ratio over the paper's numeric bounds (inf if the run stopped)."""
    if not completed:
        return math.inf, "stopped"
    best, name = -math.inf, ""
    for qn, q in metrics["quantities"].items():
        r = _ratio(q)
        if r is not None and r > best:
            best, name = r, qn
    return (best, name) if name else (math.nan, "")


def run_chunk(payload: dict[str, Any]) -> dict[str, Any]:
    """Simulate one chunk of runs as one batch; return their table rows and envelopes (picklable)."""
    t0 = time.perf_counter()
    base, specs = payload["base"], payload["specs"]
    setups = []
    for spec in specs:
        sc = scenario_from_dict(_apply(base, spec["overrides"]), source=f"run {spec['run_id']}")
        setups.append(build_setup(sc, check_feasibility=False))
    sc0 = setups[0].scenario
    window = (sc0.metrics.steady_state_start, sc0.metrics.steady_state_end)
    every = max(1, round(payload["envelope_every_s"] / sc0.sim.dt))
    acc = MetricsAccumulator(window=window, groups=[s["group"] for s in specs], envelope_every=every)
    res = simulate_batch(setups, recorder=acc)
    rows = []
    for i, (spec, setup) in enumerate(zip(specs, setups, strict=True)):
        m = acc.metrics(i, steps=int(res.steps[i]), paper_case=spec["paper_case"], completed=bool(res.completed[i]),
                        stop_reason=res.stop_reasons[i])
        score, worst_q = score_of(m, bool(res.completed[i]))
        delta = perturbation_of(setup.scenario)
        row: dict[str, Any] = {
            "run_id": spec["run_id"], "index": spec["index"], "draw": spec["draw"], "seed": spec["seed"],
            "gain": spec["gain"], "current_speed": spec["current_speed"],
            "current_direction_deg": spec["current_direction_deg"],
            **{f"offset_{c}": v for c, v in zip(("x", "y", "z", "theta", "psi"), spec["offset"], strict=True)},
            "group": spec["group"], "paper_case": spec["paper_case"], "completed": bool(res.completed[i]),
            "stop_reason": res.stop_reasons[i], "steps": int(res.steps[i]), "score": score,
            "worst_quantity": worst_q, "min_pitch_deg": math.degrees(float(acc.min_pitch[i])),
            **{f"max_abs_tau{j}": (float(acc.max_abs_tau[i, n]) if acc.window_steps[i] else None)
               for n, j in enumerate((1, 5, 6))},
            **{f"delta_{n}": delta.get(n, 0.0) for n in PERTURBED_NAMES},
        }
        for qn, q in m["quantities"].items():
            for s in _STATS:
                row[f"{qn}_{s}"] = q[s]
            row[f"{qn}_meets"] = q["meets"]
        rows.append(row)
    return {
        "rows": rows,
        "env_t_ns": acc.env_t_ns,
        "env_names": list(acc.env_names),
        "env_min": acc.env_min,
        "env_max": acc.env_max,
        "run_steps": int(res.steps.sum()),
        "wall_s": time.perf_counter() - t0,
    }


# --------------------------------------------------------------------------------------------------------
# the output directory: table, envelopes, resume


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _parse(col: str, s: str) -> Any:
    if col in ("run_id", "gain", "group", "paper_case", "stop_reason", "worst_quantity"):
        return s
    if s == "":
        return None
    if col == "completed" or col.endswith("_meets"):
        return s == "true"
    if col in ("index", "draw", "seed", "steps"):
        return int(s)
    return float(s)


def read_table(path: Path) -> list[dict[str, Any]]:
    """The rows of a runs.csv; a row cut short by an interruption is dropped (that run is redone)."""
    if not path.exists():
        return []
    rows = []
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None:
            return []
        if tuple(header) != COLUMNS:
            raise CampaignError(f"{path}: columns differ from this version's; use a new --out directory")
        for rec in reader:
            if len(rec) != len(COLUMNS):
                continue
            try:
                rows.append({c: _parse(c, v) for c, v in zip(COLUMNS, rec, strict=True)})
            except ValueError:
                continue
    return rows


def _write_rows(path: Path, rows: Sequence[dict[str, Any]], *, header: bool) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if header:
        w.writerow(COLUMNS)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in COLUMNS])
    with path.open("a", encoding="utf-8", newline="") as fh:
        fh.write(buf.getvalue())
        fh.flush()
        os.fsync(fh.fileno())


def _chunk_key(run_ids: Sequence[str]) -> str:
    return hashlib.sha1("\n".join(run_ids).encode()).hexdigest()[:16]


def _save_envelope(path: Path, result: dict[str, Any]) -> None:
    arrays: dict[str, Any] = {"t_ns": result["env_t_ns"], "names": np.array(result["env_names"]),
                              "run_ids": np.array([r["run_id"] for r in result["rows"]])}
    for i, g in enumerate(sorted(result["env_min"])):
        arrays[f"group{i}"] = np.array(g)
        arrays[f"min{i}"] = result["env_min"][g]
        arrays[f"max{i}"] = result["env_max"][g]
    tmp = path.with_name(f".{path.name}.tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)


Envelopes = dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]


def merge_envelopes(folder: Path, done: set[str]) -> tuple[NDArray[np.int64] | None, list[str], Envelopes]:
    """Min/max envelopes per group over every chunk file whose runs are all in ``done``."""
    t_ns = None
    names: list[str] = []
    env: Envelopes = {}
    for f in sorted(folder.glob("*.npz")) if folder.exists() else []:
        with np.load(f) as z:
            if not set(z["run_ids"].tolist()) <= done:
                continue  # written by a chunk whose rows never reached the table: its runs were redone
            t_ns, names = z["t_ns"], z["names"].tolist()
            i = 0
            while f"group{i}" in z:
                g = str(z[f"group{i}"])
                lo, hi = z[f"min{i}"], z[f"max{i}"]
                if g in env:
                    lo, hi = np.fmin(env[g][0], lo), np.fmax(env[g][1], hi)
                env[g] = (lo, hi)
                i += 1
    return t_ns, names, env



#: Campaign keys that do not change any run's numbers: a resumed campaign may change them.
_EXECUTION_KEYS: Final = {"description", "worst_k", "failed_k", "chunk_size"}


def _state_doc(camp: LoadedCampaign, n_runs: int) -> dict[str, Any]:
    return {
        "format": CAMPAIGN_FORMAT,
        "campaign": camp.config.model_dump(mode="json", exclude=_EXECUTION_KEYS),
        "base_scenario": camp.scenario.model_dump(mode="json", by_alias=True),
        "runs": n_runs,
        "columns": len(COLUMNS),
    }


def _prepare_out(out: Path, camp: LoadedCampaign, n_runs: int) -> None:
    state = _state_doc(camp, n_runs)
    marker = out / "campaign.yaml"
    if marker.exists():
        try:
            old = yaml.safe_load(marker.read_text(encoding="utf-8"))
        except (OSError, yaml.YAMLError) as err:
            raise CampaignError(f"{marker}: cannot read: {err}") from err
        if old != json.loads(json.dumps(state)):
            raise CampaignError(f"{out}: holds a different campaign (its campaign.yaml differs from "
                                f"{camp.path} as resolved now); use another --out or remove it")
        return
    if out.exists() and any(out.iterdir()):
        raise CampaignError(f"{out}: exists and is not a campaign directory; use another --out")
    out.mkdir(parents=True, exist_ok=True)
    tmp = marker.with_name(".campaign.yaml.tmp")
    tmp.write_text(yaml.safe_dump(state, sort_keys=False, width=120), encoding="utf-8")
    os.replace(tmp, marker)


# --------------------------------------------------------------------------------------------------------
# executors: a local process pool or a Dask cluster


Submit = Callable[[dict[str, Any]], Any]
Completed = Callable[[list[Any]], Iterator[Any]]


@contextmanager
def _executor(jobs: int, cluster: str | None, connect_timeout: float) -> Iterator[tuple[Submit, Completed, int]]:
    """Yield (submit, as_completed, parallelism) for a local process pool or a Dask cluster at ``cluster``."""
    if cluster is None:
        import multiprocessing

        with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            yield (lambda p: pool.submit(run_chunk, p)), futures_completed, jobs
        return
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError as err:  # pragma: no cover - distributed is a declared dependency
        raise CampaignError(f"--cluster needs Dask distributed: {err}") from err
    try:
        client = Client(cluster, timeout=f"{connect_timeout}s")
    except (OSError, TimeoutError) as err:
        raise CampaignError(f"--cluster {cluster}: cannot connect to a Dask scheduler: {err}") from err
    try:
        threads = sum(client.nthreads().values()) or 1

        def submit(p: dict[str, Any]) -> Any:
            return client.submit(run_chunk, p, pure=False, key=f"uuv-campaign-{_chunk_key(p['run_ids'])}")

        yield submit, dask_completed, threads
    finally:
        client.close()


# --------------------------------------------------------------------------------------------------------
# the campaign


@dataclass(frozen=True)
class CampaignResult:
    out: Path
    runs: int
    ran_now: int
    failed: int
    summary: dict[str, Any]
    wall_s: float
    run_steps_per_s: float | None


def _chunks(pending: Sequence[RunSpec], size: int) -> list[list[RunSpec]]:
    return [list(pending[i:i + size]) for i in range(0, len(pending), size)]


def _payload(camp: LoadedCampaign, chunk: Sequence[RunSpec]) -> dict[str, Any]:
    return {
        "base": camp.base,
        "envelope_every_s": camp.config.envelope_every_s,
        "run_ids": [s.run_id for s in chunk],
        "specs": [{"run_id": s.run_id, "index": s.index, "draw": s.draw, "seed": s.seed, "gain": s.gain,
                   "current_speed": s.current_speed, "current_direction_deg": s.current_direction_deg,
                   "offset": list(s.offset), "group": s.group, "paper_case": s.paper_case,
                   "overrides": s.overrides} for s in chunk],
    }


def run_campaign(
    path: str | Path,
    out: str | Path,
    *,
    jobs: int | None = None,
    cluster: str | None = None,
    overrides: dict[str, Any] | None = None,
    figures: bool = True,
    quiet: bool = False,
    connect_timeout: float = 20.0,
) -> CampaignResult:
    """Run (or resume) the campaign of ``path`` into ``out``; see the module docstring."""
    t_start = time.perf_counter()
    camp = load_campaign(path, overrides=overrides)
    specs = expand_runs(camp)
    out = Path(out)
    _prepare_out(out, camp, len(specs))
    table = out / "runs.csv"
    done_rows = read_table(table)
    known = {s.run_id for s in specs}
    done_rows = [r for r in done_rows if r["run_id"] in known]
    # rewrite the table without a cut-off last line before appending to it
    tmp = table.with_name(".runs.csv.tmp")
    if tmp.exists():
        tmp.unlink()
    _write_rows(tmp, done_rows, header=True)
    os.replace(tmp, table)
    done = {r["run_id"] for r in done_rows}
    pending = [s for s in specs if s.run_id not in done]
    env_dir = out / "envelopes"
    env_dir.mkdir(exist_ok=True)
    jobs = max(1, jobs if jobs is not None else (os.cpu_count() or 1))
    ran_steps = 0
    compute_s = 0.0
    t_run = time.perf_counter()
    if pending:
        say = (lambda m: None) if quiet else (lambda m: print(m, file=sys.stderr, flush=True))
        say(f"campaign {camp.config.name}: {len(specs)} runs, {len(done)} done already, {len(pending)} to run"
            + (f" on {cluster}" if cluster else f" on {jobs} local process(es)"))
        with _executor(jobs, cluster, connect_timeout) as (submit, completed, parallel):
            # big batches amortize numpy's per-call cost (docs/performance.md: B = 1000 runs ~1.7x faster than
            # B = 200); two chunks per worker keep the load balanced and the table growing
            size = camp.config.chunk_size or max(1, min(1000, math.ceil(len(pending) / (2 * parallel))))
            chunks = _chunks(pending, size)
            bar = _bar(len(pending), quiet)
            try:
                futures = [submit(_payload(camp, c)) for c in chunks]
                for i, fut in enumerate(completed(futures), start=1):
                    res = fut.result()
                    key = _chunk_key([r["run_id"] for r in res["rows"]])
                    _save_envelope(env_dir / f"{key}.npz", res)  # first the envelope, then the rows: see merge
                    _write_rows(table, res["rows"], header=False)
                    done_rows.extend(res["rows"])
                    ran_steps += res["run_steps"]
                    compute_s += res["wall_s"]
                    elapsed = time.perf_counter() - t_run
                    bar.update(len(res["rows"]), ran_steps / max(elapsed, 1e-9))
                    if not bar.interactive and not quiet:
                        say(f"  chunk {i}/{len(chunks)}: {bar.n}/{len(pending)} runs, "
                            f"{ran_steps / max(elapsed, 1e-9):,.0f} run-steps/s, ETA {bar.eta()}")
            finally:
                bar.close()
    wall_run = time.perf_counter() - t_run
    order = {s.run_id: s.index for s in specs}
    done_rows.sort(key=lambda r: order[r["run_id"]])
    summary = summarize(camp, done_rows, command=_command(path, out, jobs, cluster, overrides))
    t_ns, names, env = merge_envelopes(env_dir, {r["run_id"] for r in done_rows})
    summary["worst"] = _worst_runs(camp, specs, done_rows, out, quiet=quiet)
    summary["timing"] = {
        "this_invocation": {
            "runs": len(pending), "run_steps": ran_steps, "wall_s": wall_run,
            "run_steps_per_s": ran_steps / wall_run if ran_steps and wall_run > 0 else None,
            "processes": None if cluster else jobs, "cluster": cluster,
        }
    }
    _write_json(out / "summary.json", summary)
    if figures:
        from uuv_sim.campaign_plots import campaign_figures

        reference = None
        if t_ns is not None:
            traj = trajectory_of(camp.scenario)
            reference = np.array([reference_state(traj, float(tk) / 1e9).p for tk in t_ns])
        campaign_figures(out / "figures", done_rows, t_ns, names, env, reference=reference,
                         window_start=camp.scenario.metrics.steady_state_start, title=camp.config.name)
    failed = sum(1 for r in done_rows if not r["completed"])
    return CampaignResult(out=out, runs=len(done_rows), ran_now=len(pending), failed=failed, summary=summary,
                          wall_s=time.perf_counter() - t_start,
                          run_steps_per_s=ran_steps / wall_run if ran_steps and wall_run > 0 else None)


def _command(path: str | Path, out: Path, jobs: int, cluster: str | None, overrides: dict[str, Any] | None) -> str:
    cmd = f"uuv-sim campaign {path} --out {out}"
    for k, v in (overrides or {}).items():
        cmd += f" --{k} {v}"
    return cmd + (f" --cluster {cluster}" if cluster else f" --jobs {jobs}")


class _Bar:
    """tqdm on a terminal; elsewhere only counts (the caller prints one line per chunk)."""

    def __init__(self, total: int, quiet: bool) -> None:
        self.total, self.n, self.t0 = total, 0, time.perf_counter()
        self.interactive = not quiet and sys.stderr.isatty()
        self._tqdm = None
        if self.interactive:
            from tqdm import tqdm  # type: ignore[import-untyped]

            self._tqdm = tqdm(total=total, unit="run", dynamic_ncols=True, file=sys.stderr, smoothing=0.1)

    def update(self, n: int, rate: float) -> None:
        self.n += n
        if self._tqdm is not None:
            self._tqdm.set_postfix_str(f"{rate:,.0f} run-steps/s", refresh=False)
            self._tqdm.update(n)

    def eta(self) -> str:
        el = time.perf_counter() - self.t0
        left = el / self.n * (self.total - self.n) if self.n else math.inf
        return "?" if not math.isfinite(left) else time.strftime("%H:%M:%S", time.gmtime(left))

    def close(self) -> None:
        if self._tqdm is not None:
            self._tqdm.close()


def _bar(total: int, quiet: bool) -> _Bar:
    return _Bar(total, quiet)


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=1, allow_nan=False, default=_json_default) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def _json_default(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"not JSON serializable: {type(x).__name__}")


def _finite(x: float | None) -> float | None:
    return x if x is not None and math.isfinite(x) else None


# --------------------------------------------------------------------------------------------------------
# aggregate statistics


def _category(reason: str) -> str:
    if reason.startswith("pitch"):
        return "pitch guard (T(Theta) of eq. (3) singular at 90 deg)"
    if "non-finite" in reason:
        return "non-finite state"
    return reason.split(":")[0] or "unknown"


PERCENTILES: Final = (50, 90, 95, 99)


def summarize(camp: LoadedCampaign, rows: Sequence[dict[str, Any]], *, command: str = "") -> dict[str, Any]:
    """Aggregate statistics per group of runs (worst case, percentiles, failures with reasons)."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(r["group"], []).append(r)
    out: dict[str, Any] = {
        "format": CAMPAIGN_FORMAT,
        "campaign": camp.config.name,
        "command": command,
        "runs": len(rows),
        "completed": sum(1 for r in rows if r["completed"]),
        "failed": sum(1 for r in rows if not r["completed"]),
        "window": {"start_s": camp.scenario.metrics.steady_state_start,
                   "end_s": camp.scenario.metrics.steady_state_end},
        "duration_s": camp.scenario.sim.duration,
        "groups": {},
    }
    for g, rs in groups.items():
        case: PaperCase = rs[0]["paper_case"]
        ok = [r for r in rs if r["completed"]]
        failures = [{"run_id": r["run_id"], "seed": r["seed"], "reason": r["stop_reason"]}
                    for r in rs if not r["completed"]]
        quantities: dict[str, Any] = {}
        for q in QUANTITIES:
            vals = np.array([r[f"{q}_max_abs"] for r in ok if r[f"{q}_max_abs"] is not None], dtype=float)
            bound = PAPER_BOUNDS[case][q if not q.endswith("_b") else q[:-2]]
            entry: dict[str, Any] = {"unit": QUANTITIES[q][0], "paper": bound, "runs": int(vals.size)}
            if vals.size:
                worst = max((r for r in ok if r[f"{q}_max_abs"] is not None), key=lambda r: r[f"{q}_max_abs"])
                entry["worst_max_abs"] = float(vals.max())
                entry["worst_run"] = worst["run_id"]
                entry["worst_min"] = min(r[f"{q}_min"] for r in ok if r[f"{q}_min"] is not None)
                entry["worst_max"] = max(r[f"{q}_max"] for r in ok if r[f"{q}_max"] is not None)
                entry["percentiles_max_abs"] = {f"p{p}": float(np.percentile(vals, p)) for p in PERCENTILES}
                meets = [r[f"{q}_meets"] for r in ok if r[f"{q}_meets"] is not None]
                entry["runs_meeting_bound"] = int(sum(meets)) if meets else None
            quantities[q] = entry
        scores = [r["score"] for r in ok if r["score"] is not None and math.isfinite(r["score"])]
        out["groups"][g] = {
            "paper_case": case,
            "runs": len(rs),
            "completed": len(ok),
            "failed": len(failures),
            "failure_reasons": dict(Counter(_category(f["reason"]) for f in failures)),
            "failures": failures,
            "bound_ratio": {"worst": max(scores) if scores else None,
                            **({f"p{p}": float(np.percentile(scores, p)) for p in PERCENTILES} if scores else {})},
            "runs_meeting_every_bound": sum(1 for s in scores if s <= 1.0),
            "quantities": quantities,
        }
    return out


def _worst_runs(
    camp: LoadedCampaign, specs: Sequence[RunSpec], rows: Sequence[dict[str, Any]], out: Path, *, quiet: bool
) -> list[dict[str, Any]]:
    """Rerun alone with simulate(), and keep full run directories under out/worst/ of, the ``worst_k`` completed
    runs with the largest bound ratio and the ``failed_k`` stopped runs that stopped earliest."""
    from uuv_sim.rundir import write_run_dir
    from uuv_sim.simulate import simulate

    cfg = camp.config
    done = [r for r in rows if r["completed"] and r["score"] is not None and math.isfinite(r["score"])]
    stopped = [r for r in rows if not r["completed"]]
    ranked = (sorted(done, key=lambda r: (-r["score"], r["index"]))[:cfg.worst_k]
              + sorted(stopped, key=lambda r: (r["steps"], r["index"]))[:cfg.failed_k])
    by_id = {s.run_id: s for s in specs}
    folder = out / "worst"
    keep = {r["run_id"] for r in ranked}
    if folder.exists():
        for p in folder.iterdir():
            if p.name.split(".")[0] not in keep:
                shutil.rmtree(p) if p.is_dir() else p.unlink()
    result = []
    for r in ranked:
        spec = by_id[r["run_id"]]
        rd = folder / spec.run_id
        entry = {"run_id": spec.run_id, "score": _finite(r["score"]), "worst_quantity": r["worst_quantity"],
                 "completed": r["completed"], "stop_reason": r["stop_reason"], "group": r["group"],
                 "seed": spec.seed, "dir": str(rd.relative_to(out)), "scenario": f"worst/{spec.run_id}.yaml"}
        check_file = folder / f"{spec.run_id}.check.json"
        if not (rd / "metrics.json").exists() or not check_file.exists():
            if not quiet:
                print(f"  worst run {spec.run_id}: rerunning alone for its bag", file=sys.stderr, flush=True)
            sc = scenario_of(camp, spec)
            setup = build_setup(sc, check_feasibility=False)
            t0 = time.perf_counter()
            res = simulate(setup)
            wall = time.perf_counter() - t0
            # the rerun alone must give the batch's numbers: max-abs, min, max exactly (RMS to rounding)
            m = compute_metrics(res.record, window=(sc.metrics.steady_state_start, sc.metrics.steady_state_end),
                                paper_case=spec.paper_case, completed=res.completed, stop_reason=res.stop_reason)
            exact = all(m["quantities"][q][st] == r[f"{q}_{st}"]
                        for q in QUANTITIES for st in ("max_abs", "min", "max"))
            check = {"steps_equal": len(res.record) == r["steps"],
                     "stop_reason_equal": res.stop_reason == r["stop_reason"], "max_abs_min_max_equal": exact}
            folder.mkdir(exist_ok=True)
            write_run_dir(rd, setup, res, overwrite=True, wall_time_s=wall)
            (folder / f"{spec.run_id}.yaml").write_text(
                yaml.safe_dump(sc.model_dump(mode="json", by_alias=True), sort_keys=False, width=120), encoding="utf-8")
            _write_json(check_file, check)
        check = json.loads(check_file.read_text(encoding="utf-8"))
        entry["rerun_check"] = check
        entry["reproduced"] = all(check.values())
        result.append(entry)
    return result


def rerun_metrics(camp: LoadedCampaign, spec: RunSpec) -> dict[str, Any]:
    """The metrics of one campaign run simulated alone (for checks)."""
    from uuv_sim.simulate import simulate

    setup = build_setup(scenario_of(camp, spec), check_feasibility=False)
    res = simulate(setup)
    sc = setup.scenario
    return compute_metrics(res.record, window=(sc.metrics.steady_state_start, sc.metrics.steady_state_end),
                           paper_case=spec.paper_case, completed=res.completed, stop_reason=res.stop_reason)


ENVELOPE_NAMES: Final = (*QUANTITIES, *ENVELOPE_EXTRA)


# --------------------------------------------------------------------------------------------------------
# markdown tables (docs/robustness.md quotes them: `uuv-sim campaign CAMPAIGN.yaml --out DIR --tables`)


def _bound_text(b: dict[str, Any]) -> str:
    if "abs_max" in b:
        return f"<= {b['abs_max']:g}"
    if "min" in b:
        return f"[{b['min']:g}, {b['max']:g}]"
    return "-"


def _meets_all(q: dict[str, Any], b: dict[str, Any]) -> str:
    if "abs_max" in b:
        return "yes" if q["worst_max_abs"] <= b["abs_max"] else "**no**"
    if "min" in b:
        return "yes" if b["min"] <= q["worst_min"] and q["worst_max"] <= b["max"] else "**no**"
    return "-"


def markdown_tables(summary: dict[str, Any], rows: Sequence[dict[str, Any]]) -> str:
    """Per group: worst case and percentiles of every bounded quantity next to the paper's bound; failures."""
    out: list[str] = []
    for g, s in summary["groups"].items():
        out.append(f"### {g}: {s['completed']} of {s['runs']} runs completed, {s['failed']} stopped; "
                   f"{s['runs_meeting_every_bound']} within every numeric bound of the paper")
        out.append("")
        out.append("| quantity | unit | paper bound | worst over runs (min .. max) | worst max-abs | p50 | p95 | p99 | "
                   "runs within bound | worst within bound? |")
        out.append("|---|---|---|---|---|---|---|---|---|---|")
        for name, q in s["quantities"].items():
            b = q["paper"]
            if name.endswith("_b") or "worst_max_abs" not in q or ("abs_max" not in b and "min" not in b):
                continue
            p = q["percentiles_max_abs"]
            out.append(f"| {name} | {q['unit']} | {_bound_text(b)} | {q['worst_min']:.3g} .. {q['worst_max']:.3g} | "
                       f"{q['worst_max_abs']:.3g} ({q['worst_run']}) | {p['p50']:.3g} | {p['p95']:.3g} | "
                       f"{p['p99']:.3g} | {q['runs_meeting_bound']}/{q['runs']} | {_meets_all(q, b)} |")
        out.append("")
        if s["failed"]:
            fails = [r for r in rows if r["group"] == g and not r["completed"]]
            times = sorted(r["steps"] * 0.01 for r in fails)
            reasons = ", ".join(f"{k}: {v}" for k, v in s["failure_reasons"].items())
            out.append(f"Stopped runs: {s['failed']} ({reasons}), at t = {times[0]:.2f} .. {times[-1]:.2f} s "
                       f"(median {times[len(times) // 2]:.2f} s).")
            out.append("")
    return "\n".join(out)


def failure_drivers(rows: Sequence[dict[str, Any]]) -> list[tuple[str, float, float, float]]:
    """Per perturbed coefficient: (name, mean d of stopped runs, mean d of completed runs, point-biserial r)."""
    stopped = np.array([not r["completed"] for r in rows], dtype=float)
    res = []
    for n in PERTURBED_NAMES:
        d = np.array([r[f"delta_{n}"] for r in rows], dtype=float)
        if stopped.any() and (1 - stopped).any() and d.std() > 0:
            corr = float(np.corrcoef(d, stopped)[0, 1])
            res.append((n, float(d[stopped == 1].mean()), float(d[stopped == 0].mean()), corr))
    return sorted(res, key=lambda x: -abs(x[3]))
