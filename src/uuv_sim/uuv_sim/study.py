"""The reproduction study behind docs/reproduction.md: every variant, run through the same offline loop.

``uuv-sim study --out DIR [--jobs N] [--only GROUP]`` runs the groups below (in parallel over N processes),
writes ``DIR/<group>.json`` with the metrics of every variant, and prints the markdown tables that
docs/reproduction.md quotes. Each variant is a shipped scenario plus dotted-key overrides, so any row can
be rerun alone with ``uuv-sim run SCENARIO --out X`` after putting the same values in a scenario copy.
"""

from __future__ import annotations

import json
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uuv_common.config import load_scenario
from uuv_sim.metrics import compute_metrics
from uuv_sim.setup_run import build_setup
from uuv_sim.simulate import simulate

__all__ = ["GROUPS", "Variant", "run_variant", "study_main"]

SCENARIOS = Path(__file__).resolve().parents[3] / "config" / "scenarios"
HELIX = "paper_helix.yaml"
CURRENT = "paper_helix_current.yaml"
PRINTED_FILTER = {"controller.A": [0.08] * 3, "controller.B": [0.5] * 3, "controller.D": [0.3] * 3}


@dataclass(frozen=True)
class Variant:
    group: str
    name: str
    scenario: str
    overrides: dict[str, Any] = field(default_factory=dict)


def _groups() -> dict[str, list[Variant]]:
    g: dict[str, list[Variant]] = {}
    g["paper"] = [Variant("paper", "no current", HELIX), Variant("paper", "current", CURRENT)]
    g["filter"] = [
        Variant("filter", "printed A=0.08 B=0.5 D=0.3", HELIX, PRINTED_FILTER),
        Variant("filter", "printed, current", CURRENT, PRINTED_FILTER),
        Variant("filter", "A=0.08 B=(1.085,0.5,0.5) D=0.3", HELIX,
                {"controller.A": [0.08] * 3, "controller.B": [1.085, 0.5, 0.5], "controller.D": [0.3] * 3}),
        Variant("filter", "A=B=D=5", HELIX, {"controller.A": [5.0] * 3, "controller.B": [5.0] * 3,
                                             "controller.D": [5.0] * 3}),
        Variant("filter", "A=1 B=(2.005,1,1) D=1 (shipped)", HELIX),
        Variant("filter", "A=1 B=(2.005,1,1) D=1 (shipped), current", CURRENT),
    ]
    g["alpha"] = [
        Variant("alpha", "alpha=(0.1,0.12,0.2) printed (shipped)", HELIX),
        Variant("alpha", "alpha=1.5", HELIX, {"controller.alpha": [1.5] * 3}),
        Variant("alpha", "alpha=(0.1,0.12,0.2), current", CURRENT),
        Variant("alpha", "alpha=1.5, current", CURRENT, {"controller.alpha": [1.5] * 3}),
    ]
    g["step"] = [
        Variant("step", f"{m} dt={dt}", HELIX, {"sim.dt": dt, "sim.integrator": m, "sim.observer_integrator": m})
        for m in ("rk4", "euler") for dt in (0.002, 0.005, 0.01, 0.02)
    ] + [Variant("step", "rk4 dt=0.001", HELIX, {"sim.dt": 0.001})]
    tuned_wq = {"observer.eps0": [0.5, 0.5, 0.02, 0.02, 0.1], "observer.eps1": [1.0, 1.0, 2.0, 2.0, 8.0]}
    tuned_all = {"observer.eps0": [0.02] * 5, "observer.eps1": [2.0] * 5}
    obs_v: list[Variant] = []
    for sc, label in ((HELIX, ""), (CURRENT, ", current")):
        obs_v += [
            Variant("observer", f"printed eps (shipped){label}", sc),
            Variant("observer", f"printed eps, nominal plant{label}", sc, {"perturbation.mode": "none"}),
            Variant("observer", f"eps0=0.02 eps1=2 on w,q{label}", sc, tuned_wq),
            Variant("observer", f"eps0=0.02 eps1=2 on all{label}", sc, tuned_all),
        ]
    g["observer"] = obs_v
    plus = {"perturbation.mode": "fixed", "perturbation.delta": {}}
    pert: list[Variant] = []
    for sc, label in ((HELIX, ""), (CURRENT, ", current")):
        pert.append(Variant("perturbation", f"nominal plant{label}", sc, {"perturbation.mode": "none"}))
        for seed in (2024, 1, 2):
            pert.append(Variant("perturbation", f"uniform draw seed {seed}{label}", sc, {"seed": seed}))
        for sign, tag in ((1.0, "+20%"), (-1.0, "-20%")):
            from uuv_common.model import PERTURBED_NAMES

            delta = dict.fromkeys(PERTURBED_NAMES, sign * 0.2)
            pert.append(Variant("perturbation", f"all {tag}{label}", sc, {**plus, "perturbation.delta": delta}))
    g["perturbation"] = pert
    return g


GROUPS = _groups()


def run_variant(v: Variant) -> dict[str, Any]:
    sc = load_scenario(SCENARIOS / v.scenario, overrides=dict(v.overrides))
    setup = build_setup(sc)
    t0 = time.perf_counter()
    result = simulate(setup)
    wall = time.perf_counter() - t0
    rec = result.record
    window = (sc.metrics.steady_state_start, sc.metrics.steady_state_end or sc.sim.duration)
    case = "current" if sc.current.speed > 0 else "no_current"
    metrics = compute_metrics(rec, window=window, paper_case=case)
    theta = rec.eta_true[:, 3]
    ss = rec.t >= window[0]
    extra = {
        "min_pitch_deg": float(np.rad2deg(theta.min())) if len(theta) else None,
        "min_pitch_deg_steady": float(np.rad2deg(theta[ss].min())) if ss.any() else None,
        "mean_surge_steady": float(rec.nu_true[ss, 0].mean()) if ss.any() else None,
        "max_abs_tau_steady": np.abs(rec.tau[ss]).max(axis=0).tolist() if ss.any() else None,
    }
    return {"group": v.group, "name": v.name, "scenario": v.scenario, "overrides": v.overrides,
            "completed": result.completed, "stop_reason": result.stop_reason, "wall_s": wall,
            "steps": len(rec), "metrics": metrics, "extra": extra}


#: Columns of the markdown tables: (metrics quantity, statistic, header).
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("x_e", "max_abs", "x_e m"), ("y_e", "max_abs", "y_e m"), ("z_e", "max_abs", "z_e m"),
    ("x_tilde", "max_abs", "x~ m"), ("y_tilde", "max_abs", "y~ m"), ("z_tilde", "max_abs", "z~ m"),
    ("psi_e", "max_abs", "psi_e deg"), ("u_e", "max_abs", "u_e m/s"), ("u_tilde", "max_abs", "u~"),
    ("v_tilde", "max_abs", "v~"), ("w_tilde", "max_abs", "w~"), ("q_tilde", "max_abs", "q~ rad/s"),
    ("r_tilde", "max_abs", "r~"),
)


def _cell(m: dict[str, Any], q: str, stat: str) -> str:
    entry = m["quantities"].get(q)
    if entry is None or entry.get(stat) is None:
        return "-"
    mark = "" if entry.get("meets") in (True, None) else "*"
    return f"{entry[stat]:.3g}{mark}"


def table(rows: list[dict[str, Any]]) -> str:
    """A markdown table of one group: steady-state max-abs errors; '*' marks a miss of the paper's bound."""
    head = "| variant | met/compared | " + " | ".join(h for _, _, h in COLUMNS) + " | min pitch deg |"
    lines = [head, "|" + "---|" * (len(COLUMNS) + 3)]
    for r in rows:
        m = r["metrics"]
        if not r["completed"]:
            lines.append(f"| {r['name']} | STOPPED: {r['stop_reason'][:60]} |" + " |" * (len(COLUMNS) + 1))
            continue
        s = m["summary"]
        cells = " | ".join(_cell(m, q, st) for q, st, _ in COLUMNS)
        lines.append(f"| {r['name']} | {s['met']}/{s['compared']} | {cells} | {r['extra']['min_pitch_deg']:.1f} |")
    return "\n".join(lines)


def study_main(out: Path, *, jobs: int = 2, only: list[str] | None = None, tables_only: bool = False) -> int:
    """Run the groups (or just print the tables of an earlier run with ``tables_only``)."""
    names = only or list(GROUPS)
    unknown = [n for n in names if n not in GROUPS]
    if unknown:
        raise ValueError(f"unknown study group(s) {unknown}: expected some of {list(GROUPS)}")
    out.mkdir(parents=True, exist_ok=True)
    eig = error_dynamics_eigenvalues()
    (out / "observer_error_eigenvalues.json").write_text(json.dumps(eig, indent=1) + "\n")
    print("open-loop observer velocity-error eigenvalues at cruise (1/s):",
          ", ".join(f"{re:+.4f}{im:+.4f}j" for re, im in eig["eigenvalues"]))
    if not tables_only:
        variants = [v for n in names for v in GROUPS[n]]
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            results = list(pool.map(run_variant, variants))
        for n in names:
            rows = [r for r in results if r["group"] == n]
            (out / f"{n}.json").write_text(json.dumps(rows, indent=1, sort_keys=True) + "\n")
    for n in names:
        rows = json.loads((out / f"{n}.json").read_text())
        print(f"\n### {n}  ({out / (n + '.json')})\n")
        print(table(rows))
    return 0


def error_dynamics_eigenvalues(u: float = 1.005, r: float = -0.00995) -> dict[str, Any]:
    """Eigenvalues of the observer's velocity-error dynamics without injection, linearised at cruise.

    With f = 0 and exact parameters, nu_tilde' = M^-1 (-(C(nu) nu - C(nu_hat) nu_hat) - (D(nu) nu - D(nu_hat) nu_hat))
    (the restoring term uses the measured pose and cancels). Its Jacobian at the helix cruise state, from the
    model functions themselves by central differences, tells whether the estimate converges without f.
    """
    from uuv_common.config import load_yaml
    from uuv_common.model import VehicleParams, coriolis, damping, mass

    coeffs = load_yaml(SCENARIOS.parent / "vehicles" / "do_pan_jiang_2004.yaml")["coefficients"]
    p = VehicleParams(**coeffs)
    nu0 = np.array([u, 0.0, 0.0, 0.0, r])

    def rhs(nu: np.ndarray) -> np.ndarray:
        return (-coriolis(nu, p) - damping(nu, p)) / mass(p)

    h = 1e-6
    jac = np.column_stack([(rhs(nu0 + h * e) - rhs(nu0 - h * e)) / (2 * h) for e in np.eye(5)])
    eig = np.linalg.eigvals(jac)
    order = np.argsort(-eig.real)
    return {"state": nu0.tolist(), "jacobian": np.round(jac, 6).tolist(),
            "eigenvalues": [[float(e.real), float(e.imag)] for e in eig[order]]}
