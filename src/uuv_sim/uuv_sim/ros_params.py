"""The ``--ros-args --params-file`` YAML of every node, generated from a scenario file.

The graph and the offline runner read the same scenario through the same :func:`build_setup`, so they
can never disagree: the plant gets the TRUE (perturbed) coefficients, the current and the initial state;
the observer and the controller get the NOMINAL coefficients and their gains; the reference gets the
trajectory (as exact text, see :mod:`uuv_reference.trajectory_text`); every node gets ``use_sim_time``,
``dt_ns``, ``n_steps`` and the timeouts. Floats are written with ``repr``, so they load back bit for bit.
The plant also gets the measurement channel's faults (``faults.*``, resolved by
:func:`uuv_sim.setup_run.faults_of`) and the controller the divergence detector (``guards.*``).

The scenario is validated (schema and the feasibility condition (5)) before anything is written; a
rejection prints one ``error:`` line naming file, key, value and expectation and exits with status 2.

    python -m uuv_sim.ros_params config/scenarios/paper_helix.yaml --duration 30 --out params.yaml
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from uuv_common.config import load_scenario, safe_load
from uuv_common.errors import ConfigError, UUVError
from uuv_common.lockstep import OWNER_GRACE_S, default_wait_for_subscribers
from uuv_reference.trajectory_text import trajectory_to_text
from uuv_sim.setup_run import RunSetup, build_setup, divergence_guard_of, faults_of

__all__ = ["NODES", "load_setup", "main", "node_parameters", "parse_overrides", "write_params"]

NODES = ("uuv_plant", "uuv_reference", "uuv_observer", "uuv_controller", "uuv_recorder")


def parse_overrides(
    items: Sequence[str] = (), *, duration: float | None = None, seed: int | None = None
) -> dict[str, Any]:
    """Dotted scenario overrides from ``KEY=VALUE`` strings (VALUE is YAML: ``controller.A=[1, 1, 1]``)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"override {item!r}: expected KEY=VALUE, e.g. sim.duration=30")
        try:
            out[key.strip()] = safe_load(value)
        except yaml.YAMLError as err:
            raise ConfigError(f"override {item!r}: VALUE is not YAML: {err}") from err
    if duration is not None:
        out["sim.duration"] = float(duration)
    if seed is not None:
        out["seed"] = int(seed)
    return out


def load_setup(scenario: str | Path, overrides: dict[str, Any] | None = None) -> RunSetup:
    """Validate and resolve a scenario file exactly as the offline runner does (schema, then feasibility (5))."""
    return build_setup(load_scenario(scenario, overrides=overrides), source=str(scenario))


def _floats(a: Any) -> list[float]:
    return [float(v) for v in np.asarray(a, dtype=np.float64).ravel()]


def node_parameters(
    setup: RunSetup,
    *,
    scenario_file: str | Path | None = None,
    overrides: dict[str, Any] | None = None,
    run_dir: str | Path | None = None,
    step_timeout_s: float = 10.0,
    startup_timeout_s: float = 60.0,
    executor: str | None = None,
    recorder: bool = True,
    trace_dir: str | Path | None = None,
) -> dict[str, dict[str, Any]]:
    """``{node: {"ros__parameters": {...}}}`` for the five nodes (four with ``recorder=False``).

    ``trace_dir``: every node writes its per-step timing to ``trace_dir/trace_<node>.csv`` (uuv_common.steptrace)."""
    if setup.dt_ns / 1e9 != setup.dt:
        raise ConfigError(
            f"sim.dt = {setup.dt!r} s is not the double nearest to {setup.dt_ns} ns; the graph steps by dt_ns / 1e9: "
            f"write sim.dt as a decimal number of nanoseconds (e.g. {setup.dt_ns / 1e9!r})")
    sc = setup.scenario
    common: dict[str, Any] = {
        "use_sim_time": True,
        "dt_ns": int(setup.dt_ns),
        "n_steps": int(setup.n_steps),
        "step_timeout_s": float(step_timeout_s),
        "startup_timeout_s": float(startup_timeout_s),
    }
    if executor is not None:
        common["executor"] = executor

    def vehicle(p: Any) -> dict[str, float]:
        return {k: float(v) for k, v in p.as_dict().items()}

    plant = {
        **common,
        "vehicle": vehicle(setup.plant.vehicle),
        "current_n": _floats(setup.plant.current_n),
        "pitch_guard": float(setup.plant.pitch_guard),
        "integrator": sc.sim.integrator,
        "substeps": int(sc.sim.substeps),
        "initial": {"eta": _floats(setup.x0[:5]), "nu": _floats(setup.x0[5:])},
    }
    fp = faults_of(sc)
    if fp is not None:
        plant["faults"] = {
            "seed": int(fp.seed), "pose_drop": float(fp.pose_drop), "pose_delay": float(fp.pose_delay),
            "delay_steps": int(fp.delay_steps), "pose_duplicate": float(fp.pose_duplicate),
            "noise_std": _floats(fp.noise_std), "start_step": int(fp.start_step),
        }
    o = setup.observer
    observer = {
        **common,
        "vehicle": vehicle(o.vehicle),
        "gamma1": _floats(o.gamma1), "eps0": _floats(o.eps0), "eps1": _floats(o.eps1), "T0": _floats(o.T0),
        "nu_hat0": _floats(sc.observer.nu_hat0), "gamma2_hat0": _floats(sc.observer.gamma2_hat0),
        "integrator": sc.sim.observer_integrator,
        "substeps": int(sc.sim.observer_substeps),
    }
    c = setup.controller
    controller = {
        **common,
        "vehicle": vehicle(c.vehicle),
        "kx": float(c.kx), "ktheta": float(c.ktheta), "kpsi": float(c.kpsi),
        "A": _floats(c.A), "B": _floats(c.B), "D": _floats(c.D),
        "lambda": _floats(c.lam), "alpha": _floats(c.alpha), "eta": _floats(c.eta_reach),
        "uncertainty_bound": float(c.bound),
    }
    guard = divergence_guard_of(sc)
    if guard is not None:
        controller["guards"] = {"max_position_error_m": float(guard.max_error), "grace_s": float(guard.grace_s)}
    tx, ty, tz = trajectory_to_text(setup.trajectory)
    reference = {**common, "trajectory": {"x": tx, "y": ty, "z": tz}}
    params = {"uuv_plant": plant, "uuv_reference": reference, "uuv_observer": observer, "uuv_controller": controller}
    if recorder:
        params["uuv_recorder"] = {
            **common,
            # idle: longer than the nodes' step timeout plus the grace the plant gives itself to end the run
            "step_timeout_s": float(step_timeout_s) + OWNER_GRACE_S,
            "scenario_file": str(Path(scenario_file).resolve()) if scenario_file is not None else "",
            "overrides": json.dumps(overrides or {}, sort_keys=True),
            "run_dir": str(run_dir) if run_dir is not None else "",
        }
    else:
        for name in ("uuv_plant", "uuv_reference", "uuv_observer", "uuv_controller"):
            params[name]["wait_for_subscribers"] = default_wait_for_subscribers(name, recorder=False)
    if trace_dir is not None:
        for name, p in params.items():
            p["trace_file"] = str(Path(trace_dir).resolve() / f"trace_{name}.csv")
    return {name: {"ros__parameters": p} for name, p in params.items()}


class _Dumper(yaml.SafeDumper):
    pass


def _str(dumper: yaml.SafeDumper, data: str) -> yaml.Node:
    # keys and plain words stay plain; anything else is double-quoted, so that rcl's YAML parser (which
    # guesses types from plain scalars) reads it as a string
    plain = re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", data) is not None and data.lower() not in _YAML_WORDS
    return dumper.represent_scalar("tag:yaml.org,2002:str", data, style=None if plain else '"')


_YAML_WORDS = {"true", "false", "yes", "no", "on", "off", "null", "y", "n", "nan", "inf"}


_Dumper.add_representer(str, _str)


def params_yaml(params: dict[str, dict[str, Any]], *, header: str = "") -> str:
    text = yaml.dump(params, Dumper=_Dumper, sort_keys=False, width=120, default_flow_style=None)
    return (header + text) if header else text


def write_params(path: str | Path, params: dict[str, dict[str, Any]], *, header: str = "") -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(params_yaml(params, header=header), encoding="utf-8")
    return p


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m uuv_sim.ros_params", description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", help="scenario YAML (e.g. config/scenarios/paper_helix.yaml)")
    ap.add_argument("--out", "-o", help="write the params file here (default: stdout)")
    ap.add_argument("--duration", type=float, help="override sim.duration (s)")
    ap.add_argument("--seed", type=int, help="override the perturbation seed")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override any scenario key, VALUE as YAML (repeatable), e.g. --set controller.A=[1,1,1]")
    ap.add_argument("--run-dir", help="the recorder's output run directory (checked: it must not exist, or be a "
                    "run directory with --overwrite, and not be inside the source tree)")
    ap.add_argument("--overwrite", action="store_true", help="with --run-dir: an existing run directory may be "
                    "replaced (the caller removes it)")
    ap.add_argument("--step-timeout", type=float, default=10.0, help="wall-clock s an input may be late (10)")
    ap.add_argument("--startup-timeout", type=float, default=60.0, help="wall-clock s to wait for the peers (60)")
    ap.add_argument("--executor", choices=("events", "single"), help="executor of every node (default: events)")
    ap.add_argument("--no-recorder", action="store_true", help="the nodes do not wait for a recorder")
    ap.add_argument("--trace-dir", help="every node writes its per-step timing to TRACE_DIR/trace_<node>.csv")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        for name in ("step_timeout", "startup_timeout"):
            value = getattr(args, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"--{name.replace('_', '-')} {value!r}: expected a finite number of seconds > 0")
        overrides = parse_overrides(args.set, duration=args.duration, seed=args.seed)
        setup = load_setup(args.scenario, overrides)
        if args.run_dir:
            from uuv_sim.rundir import check_out

            check_out(args.run_dir, overwrite=args.overwrite)
        params = node_parameters(setup, scenario_file=args.scenario, overrides=overrides, run_dir=args.run_dir,
                                 step_timeout_s=args.step_timeout, startup_timeout_s=args.startup_timeout,
                                 executor=args.executor, recorder=not args.no_recorder, trace_dir=args.trace_dir)
    except UUVError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    header = (f"# ROS 2 parameters of the UUV SIL graph, generated by `python -m uuv_sim.ros_params` from\n"
              f"# {args.scenario} (overrides: {json.dumps(overrides, sort_keys=True)}). Do not edit: regenerate.\n")
    if args.out:
        write_params(args.out, params, header=header)
    else:
        sys.stdout.write(params_yaml(params, header=header))
    return 0


if __name__ == "__main__":
    sys.exit(main())
