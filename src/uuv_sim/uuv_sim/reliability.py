"""The closed-loop cost of measurement faults, measured: the table of docs/reliability.md.

Runs the paper helix (config/scenarios/paper_helix.yaml) through the offline runner with the measured-pose
faults of :mod:`uuv_common.faults` (the very channel the plant node applies), and reports the steady-state
tracking and estimation errors per variant, beside the fault-free run::

    python -m uuv_sim.reliability --out docs/reliability [--jobs 2] [--duration 1000]

writes ``DIR/faults.json`` (every variant's metrics, counters and settings) and prints the markdown table.
``--tables`` only prints the table of an earlier run. Each variant is the shipped scenario plus dotted-key
overrides, so any row reruns alone with ``uuv-sim run`` on a scenario copy with the same ``faults:`` values.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from uuv_common.config import load_scenario
from uuv_common.errors import UUVError
from uuv_sim.metrics import compute_metrics
from uuv_sim.setup_run import build_setup
from uuv_sim.simulate import simulate

__all__ = ["VARIANTS", "main", "run_variant", "table"]

SCENARIO = Path(__file__).resolve().parents[3] / "config" / "scenarios" / "paper_helix.yaml"
DEG = math.pi / 180.0

#: (name, overrides). Noise std: x, y, z (m), theta, psi (rad).
VARIANTS: list[tuple[str, dict[str, Any]]] = [
    ("no fault", {}),
    ("pose drop 10 %", {"faults.pose_drop": 0.1}),
    ("pose drop 30 %", {"faults.pose_drop": 0.3}),
    ("pose drop 50 %", {"faults.pose_drop": 0.5}),
    ("pose drop 80 %", {"faults.pose_drop": 0.8}),
    ("pose drop 95 %", {"faults.pose_drop": 0.95}),
    ("noise 0.02 m, 0.1 deg", {"faults.pose_noise_std": [0.02, 0.02, 0.02, 0.1 * DEG, 0.1 * DEG]}),
    ("noise 0.1 m, 0.5 deg", {"faults.pose_noise_std": [0.1, 0.1, 0.1, 0.5 * DEG, 0.5 * DEG]}),
    ("noise 0.5 m, 1 deg", {"faults.pose_noise_std": [0.5, 0.5, 0.5, 1.0 * DEG, 1.0 * DEG]}),
    ("drop 30 % + noise 0.1 m, 0.5 deg", {"faults.pose_drop": 0.3,
                                          "faults.pose_noise_std": [0.1, 0.1, 0.1, 0.5 * DEG, 0.5 * DEG]}),
    ("delay 10 % by 0.1 s + duplicate 10 %", {"faults.pose_delay": 0.1, "faults.delay_steps": 10,
                                              "faults.pose_duplicate": 0.1}),
]

#: Columns: (header, quantity, statistic) of the metrics; "pos" is |p - p_R| computed here.
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("RMS \\|p-p_R\\| m", "pos", "rms"), ("max \\|p-p_R\\| m", "pos", "max_abs"),
    ("max\\|x_e\\| m", "x_e", "max_abs"), ("max\\|y_e\\| m", "y_e", "max_abs"), ("max\\|z_e\\| m", "z_e", "max_abs"),
    ("max\\|psi_e\\| deg", "psi_e", "max_abs"), ("RMS x~ m", "x_tilde", "rms"),
    ("max\\|u~\\| m/s", "u_tilde", "max_abs"), ("max\\|r~\\| rad/s", "r_tilde", "max_abs"),
)


def run_variant(item: tuple[str, dict[str, Any], float]) -> dict[str, Any]:
    name, overrides, duration = item
    sc = load_scenario(SCENARIO, overrides={**overrides, "sim.duration": duration})
    setup = build_setup(sc, source=str(SCENARIO))
    t0 = time.perf_counter()
    result = simulate(setup)
    wall = time.perf_counter() - t0
    rec = result.record
    start = min(sc.metrics.steady_state_start, 0.3 * duration)
    window = (start, None)
    metrics = compute_metrics(rec, window=window, paper_case="no_current", completed=result.completed,
                              stop_reason=result.stop_reason)
    mask = rec.t_ns >= round(start * 1e9)
    pos = np.linalg.norm(rec.eta_true[mask, :3] - rec.ref[mask, :3], axis=1)
    metrics["quantities"]["pos"] = {
        "max_abs": float(pos.max()) if pos.size else None,
        "rms": float(np.sqrt(np.mean(pos * pos))) if pos.size else None,
    }
    return {"name": name, "overrides": overrides, "duration_s": duration, "window_s": [start, duration],
            "completed": result.completed, "stop_reason": result.stop_reason, "counters": result.counters,
            "wall_s": wall, "metrics": metrics}


def _cell(m: dict[str, Any], q: str, stat: str) -> str:
    v = (m["quantities"].get(q) or {}).get(stat)
    return "-" if v is None else f"{v:.3g}"


def table(rows: list[dict[str, Any]]) -> str:
    """The markdown table: one row per variant, steady-state errors over the window."""
    head = "| variant | pose no-fix / rejected | " + " | ".join(h for h, _, _ in COLUMNS) + " |"
    lines = [head, "|" + "---|" * (len(COLUMNS) + 2)]
    for r in rows:
        c = r["counters"]
        lost = f"{c.get('rejected_no_fix', 0)} / {c.get('rejected_out_of_step', 0)}" if c else "0 / 0"
        if not r["completed"]:
            lines.append(f"| {r['name']} | {lost} | STOPPED: {r['stop_reason'][:80]} |" + " |" * (len(COLUMNS) - 1))
            continue
        m = r["metrics"]
        lines.append(f"| {r['name']} | {lost} | " + " | ".join(_cell(m, q, s) for _, q, s in COLUMNS) + " |")
    w = rows[0]["window_s"] if rows else [0, 0]
    lines.append("")
    lines.append(f"Window {w[0]:g} .. {w[1]:g} s of a {rows[0]['duration_s']:g} s run (paper helix, seed 2024, "
                 "fault seed = scenario seed)." if rows else "")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m uuv_sim.reliability", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="directory of faults.json")
    ap.add_argument("--jobs", type=int, default=2, help="parallel processes (default 2)")
    ap.add_argument("--duration", type=float, default=1000.0, help="sim time of each run (s, default 1000)")
    ap.add_argument("--tables", action="store_true", help="only print the table of an earlier run in --out")
    args = ap.parse_args(argv)
    path = args.out / "faults.json"
    try:
        if not args.tables:
            if args.jobs < 1 or not (math.isfinite(args.duration) and args.duration > 0):
                raise UUVError(f"--jobs {args.jobs} (>= 1), --duration {args.duration} (> 0): rejected")
            items = [(name, ov, float(args.duration)) for name, ov in VARIANTS]
            with ProcessPoolExecutor(max_workers=args.jobs) as pool:
                rows = list(pool.map(run_variant, items))
            args.out.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(".faults.json.tmp")
            tmp.write_text(json.dumps(rows, indent=1, sort_keys=True) + "\n", encoding="utf-8")
            tmp.replace(path)
        rows = json.loads(path.read_text(encoding="utf-8"))
    except (UUVError, OSError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
