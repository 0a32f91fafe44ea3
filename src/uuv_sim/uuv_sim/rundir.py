"""The run directory of design section 5: ``run.yaml``, ``bag/``, ``metrics.json``, ``figures/``.

:func:`write_run_dir` builds the whole directory in a hidden temporary sibling and renames it into place
at the end, so a failure (or Ctrl-C) never leaves a half-made run directory under the requested name.
metrics.json and figures/ are computed from the bag as read back, exactly as ``uuv-bag metrics`` and
``uuv-bag plot`` recompute them, so the files agree with any later recomputation.

Outputs go only under the chosen directory: :func:`check_out` refuses a directory inside the source tree
(``src/``, ``config/``, ``scripts/``, ``test/``, ``.git/``, ``.venv/`` of this repository), and replaces an
existing directory (``overwrite=True``) only if it is a run directory (it has ``run.yaml``) or empty, so a
mistyped ``--out ~ --overwrite`` cannot delete anything else. Temporary directories are hidden siblings in
the output's parent, removed on success and on failure.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any, Final

import numpy as np
import yaml

from uuv_common.errors import UUVError
from uuv_sim.bag import TOPICS, BagWriter, load_bag
from uuv_sim.metrics import PaperCase, compute_metrics, paper_case_for
from uuv_sim.record import RunRecord
from uuv_sim.setup_run import RunSetup
from uuv_sim.simulate import SimResult

__all__ = [
    "RUN_FORMAT",
    "RunDir",
    "RunDirError",
    "check_out",
    "metrics_options",
    "read_run_yaml",
    "run_metadata",
    "software_versions",
    "write_json_atomic",
    "write_run_dir",
]

RUN_FORMAT: Final = "uuv_sim.run/1"
_PACKAGES: Final = ("uuv_common", "uuv_plant", "uuv_observer", "uuv_controller", "uuv_reference", "uuv_sim")
_THIRD_PARTY: Final = ("numpy", "rosbags", "pydantic", "PyYAML", "matplotlib")


class RunDirError(UUVError):
    """A run directory could not be written or read (exists already, unreadable run.yaml, ...)."""


@dataclass(frozen=True)
class RunDir:
    """Paths of a written run directory and what went into it."""

    root: Path
    run_yaml: Path
    bag: Path
    metrics_json: Path
    figures: tuple[Path, ...]
    counts: dict[str, int]
    metrics: dict[str, Any]


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed (source tree)"


def _git() -> dict[str, Any]:
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit or None, "dirty": bool(dirty)}


def software_versions() -> dict[str, Any]:
    """Python, third-party and our package versions, and the git commit of the source tree (if any)."""
    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        **{name: _version(name) for name in _THIRD_PARTY},
        "packages": {name: _version(name) for name in _PACKAGES},
        "git": _git(),
    }


def _plain(x: Any) -> Any:
    """Numpy scalars/arrays -> Python scalars/lists, recursively (for YAML/JSON)."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    return x


def run_metadata(
    setup: RunSetup, result: SimResult, *, wall_time_s: float | None = None, software: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The content of run.yaml: the validated scenario (self-contained) and everything resolved from it."""
    sc = setup.scenario
    scenario = sc.model_dump(mode="json", by_alias=True)
    vehicle_file = scenario["vehicle"].get("file")
    scenario["vehicle"]["file"] = None  # the coefficients are inline: the section reloads on its own
    rec = result.record
    n = len(rec)
    return _plain({
        "format": RUN_FORMAT,
        "scenario": scenario,
        "resolved": {
            "vehicle_file": vehicle_file,
            "nominal": setup.nominal.as_dict(),
            "delta": {k: float(v) for k, v in sorted(setup.delta.items())},
            "true": setup.plant.vehicle.as_dict(),
            "current_n": [float(v) for v in np.asarray(setup.plant.current_n).ravel()],
            "current_speed": float(sc.current.speed),
            "current_direction_deg": float(sc.current.direction_deg),
            "dt_s": setup.dt,
            "dt_ns": setup.dt_ns,
            "duration_s": sc.sim.duration,
            "n_steps": setup.n_steps,
            "seed": sc.seed,
            "x0": setup.x0,
            "metrics_window_s": [sc.metrics.steady_state_start, sc.metrics.steady_state_end],
            "paper_case": paper_case_for(sc.current.speed),
        },
        "run": {
            "completed": result.completed,
            "stop_reason": result.stop_reason,
            "steps_recorded": n,
            "sim_time_s": float(n * setup.dt),
            "wall_time_s": wall_time_s,
            "source": "offline runner (uuv_sim.simulate)",
            "counters": dict(result.counters),
        },
        "bag": {"path": "bag", "storage": "mcap", "topics": dict(TOPICS)},
        "software": software if software is not None else software_versions(),
    })


def read_run_yaml(run_dir: str | Path) -> dict[str, Any] | None:
    """run.yaml of a run directory as a mapping, or None if there is none."""
    path = Path(run_dir) / "run.yaml"
    if not path.exists():
        return None
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as err:
        raise RunDirError(f"{path}: cannot read run.yaml: {err}") from err
    if not isinstance(data, dict):
        raise RunDirError(f"{path}: expected a mapping")
    return data


def metrics_options(run_yaml: dict[str, Any] | None) -> tuple[tuple[float, float | None], PaperCase, bool | None, str]:
    """(window, paper case, completed, stop reason) for a run from its run.yaml (defaults without one)."""
    if run_yaml is None:
        return (300.0, None), "no_current", None, ""
    sc = run_yaml.get("scenario") or {}
    m = sc.get("metrics") or {}
    cur = sc.get("current") or {}
    run = run_yaml.get("run") or {}
    try:
        end = m.get("steady_state_end")
        window = (float(m.get("steady_state_start", 300.0)), None if end is None else float(end))
        case = paper_case_for(float(cur.get("speed", 0.0)))
    except (TypeError, ValueError, AttributeError) as err:
        raise RunDirError(f"run.yaml: scenario.metrics / scenario.current: {err}: expected numbers") from err
    return window, case, run.get("completed"), str(run.get("stop_reason", ""))


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON (indented, key order kept) through a temporary file and an atomic rename."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def write_run_yaml(run_dir: Path, meta: dict[str, Any]) -> None:
    """Write ``run_dir``/run.yaml (key order kept) through a temporary file and an atomic rename."""
    tmp = run_dir / ".run.yaml.tmp"
    tmp.write_text(yaml.safe_dump(meta, sort_keys=False, width=120), encoding="utf-8")
    os.replace(tmp, run_dir / "run.yaml")


def write_results(
    run_dir: Path, record: RunRecord, *, figures: bool, title: str
) -> tuple[dict[str, Any], list[Path]]:
    """metrics.json and (``figures``) figures/ of ``run_dir`` from ``record``, the bag as read back, with the
    window, paper case, completion and stop reason of the run.yaml already written there."""
    window, case, completed, stop_reason = metrics_options(read_run_yaml(run_dir))
    metrics = compute_metrics(record, window=window, paper_case=case, completed=completed, stop_reason=stop_reason)
    write_json_atomic(run_dir / "metrics.json", metrics)
    figs: list[Path] = []
    if figures:
        from uuv_sim.plots import make_figures  # matplotlib only when figures are made

        figs = make_figures(record, run_dir / "figures", title=title)
    return metrics, figs


#: Top-level folders of this repository that a run directory must never be written into.
_PROTECTED = ("src", "config", "scripts", "test", ".git", ".venv")


def _repo_root() -> Path | None:
    """The source checkout this package runs from (editable install), if it is one."""
    root = Path(__file__).resolve().parents[3]
    return root if (root / "src" / "uuv_sim").is_dir() and (root / "config").is_dir() else None


def check_out(out: str | Path, *, overwrite: bool) -> Path:
    """Check an output directory before a long run (fail early): refuse it inside the source tree; refuse an
    existing one unless ``overwrite``, and even then unless it is a run directory (has run.yaml) or empty."""
    p = Path(out)
    resolved = p.resolve()
    root = _repo_root()
    if root is not None:
        for name in _PROTECTED:
            if resolved == root / name or (root / name) in resolved.parents:
                raise RunDirError(f"{p}: resolves into the repository's {name}/ ({resolved}); write runs "
                                  f"elsewhere (e.g. {root / 'runs'})")
        if resolved == root or resolved in root.parents:
            raise RunDirError(f"{p}: is the repository or one of its parents; give a run directory of its own")
    if p.exists() or p.is_symlink():
        if not overwrite:
            raise RunDirError(f"{p}: exists already; pass --overwrite (overwrite=True) to replace it")
        if not p.is_dir() or p.is_symlink():
            raise RunDirError(f"{p}: exists and is not a directory; not replacing it")
        if not (p / "run.yaml").is_file() and any(p.iterdir()):
            raise RunDirError(f"{p}: exists and is not a run directory (no run.yaml); not replacing it, even "
                              "with --overwrite")
    return p


def write_run_dir(
    out: str | Path,
    setup: RunSetup,
    result: SimResult,
    *,
    overwrite: bool = False,
    figures: bool = True,
    wall_time_s: float | None = None,
    software: dict[str, Any] | None = None,
    title: str | None = None,
) -> RunDir:
    """Write ``out``/run.yaml, bag/, metrics.json and figures/ for a finished (or stopped) run."""
    final = check_out(out, overwrite=overwrite)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".partial", dir=final.parent))
    try:
        meta = run_metadata(setup, result, wall_time_s=wall_time_s, software=software)
        write_run_yaml(tmp, meta)
        sc = setup.scenario
        custom = {"uuv_sim.scenario": sc.name, "uuv_sim.seed": str(sc.seed), "uuv_sim.dt_ns": str(setup.dt_ns),
                  "uuv_sim.source": "offline runner"}
        with BagWriter(tmp / "bag", custom_data=custom) as writer:
            writer.write_record(result.record)
        contents = load_bag(tmp / "bag")
        if len(contents.record) != len(result.record):
            raise RunDirError(f"{tmp / 'bag'}: read back {len(contents.record)} steps, wrote {len(result.record)}")
        metrics, figs = write_results(tmp, contents.record, figures=figures, title=title or sc.name)
        os.chmod(tmp, 0o755)  # mkdtemp makes it private
        _move_into_place(tmp, final, overwrite=overwrite)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return RunDir(
        root=final, run_yaml=final / "run.yaml", bag=final / "bag", metrics_json=final / "metrics.json",
        figures=tuple(final / "figures" / p.name for p in figs), counts=dict(writer.counts), metrics=metrics,
    )


def _move_into_place(tmp: Path, final: Path, *, overwrite: bool) -> None:
    if not final.exists() and not final.is_symlink():
        try:
            os.rename(tmp, final)
            return
        except OSError as err:
            raise RunDirError(f"{final}: cannot move the finished run into place: {err}") from err
    if not overwrite:
        raise RunDirError(f"{final}: appeared while the run was written; not overwriting")
    check_out(final, overwrite=True)  # still a run directory (or empty)?
    trash = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".old", dir=final.parent))
    old = trash / final.name
    try:
        os.replace(final, old)
        try:
            os.rename(tmp, final)
        except OSError:
            os.replace(old, final)  # put the previous run back
            raise
    except OSError as err:
        raise RunDirError(f"{final}: cannot replace the existing directory: {err}") from err
    finally:
        shutil.rmtree(trash, ignore_errors=True)
