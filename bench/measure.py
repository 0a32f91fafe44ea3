"""One measurement per process (so peak RSS is that measurement's): ``python -m bench.measure KIND [options]``.

Prints one JSON object on stdout. Kinds: ``baseline`` (imports and setup only), ``single`` (simulate()),
``batch`` (simulate_batch with online metrics, one core), ``campaign`` (uuv-sim campaign end to end),
``profile`` (cProfile of simulate()), ``graph`` (scripts/run.sh, the multi-process ROS graph).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import pstats
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
HELIX = REPO / "config" / "scenarios" / "paper_helix.yaml"
CURRENT = REPO / "config" / "scenarios" / "paper_helix_current.yaml"


def _rss_mib(who: int = resource.RUSAGE_SELF) -> float:
    return resource.getrusage(who).ru_maxrss / 1024.0  # Linux: KiB


def _setups(runs: int) -> list[Any]:
    from uuv_common.config import load_scenario
    from uuv_sim.setup_run import build_setup

    # half without and half with the paper's current, a different perturbation draw each
    return [build_setup(load_scenario(HELIX if i % 2 == 0 else CURRENT, overrides={"seed": 1000 + i}),
                        check_feasibility=False) for i in range(runs)]


def single(steps: int) -> dict[str, Any]:
    from uuv_sim.simulate import simulate

    [setup] = _setups(1)
    t0 = time.perf_counter()
    res = simulate(setup, n_steps=steps)
    wall = time.perf_counter() - t0
    assert res.completed, res.stop_reason
    return {"steps": steps, "wall_s": wall, "steps_per_s": steps / wall, "peak_rss_mib": _rss_mib()}


def batch(runs: int, steps: int) -> dict[str, Any]:
    from uuv_sim.batch import MetricsAccumulator, reference_table, simulate_batch

    t0 = time.perf_counter()
    setups = _setups(runs)
    t1 = time.perf_counter()
    reference_table(setups[0].trajectory, setups[0].dt_ns, steps)  # shared by every batch of a process
    t2 = time.perf_counter()
    rss_before = _rss_mib()
    acc = MetricsAccumulator(window=(0.0, None))
    res = simulate_batch(setups, n_steps=steps, recorder=acc)
    wall = time.perf_counter() - t2
    run_steps = int(res.steps.sum())
    return {"runs": runs, "steps": steps, "run_steps": run_steps, "wall_s": wall, "run_steps_per_s": run_steps / wall,
            "setup_s": t1 - t0, "reference_table_s": t2 - t1, "failed": int((~res.completed).sum()),
            "peak_rss_mib": _rss_mib(), "rss_before_loop_mib": rss_before}


def campaign(jobs: int, draws: int, duration: float) -> dict[str, Any]:
    from uuv_sim.campaign import run_campaign

    cfg = {"name": "bench", "base": str(HELIX), "seed": 5000, "draws": draws,
           "currents": {"kind": "grid", "speed": [0.0, 0.75], "direction_deg": [60.0]}, "duration": duration,
           "metrics": {"steady_state_start": min(300.0, duration / 2)}, "worst_k": 0, "failed_k": 0}
    import yaml

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.yaml"
        path.write_text(yaml.safe_dump(cfg))
        t0 = time.perf_counter()
        res = run_campaign(path, Path(tmp) / "out", jobs=jobs, figures=False, quiet=True)
        wall = time.perf_counter() - t0
        steps = res.summary["timing"]["this_invocation"]["run_steps"]
    return {"jobs": jobs, "runs": res.runs, "draws": draws, "duration_s": duration, "run_steps": steps, "wall_s": wall,
            "run_steps_per_s": steps / wall,
            "failed": res.failed, "peak_rss_mib": _rss_mib(), "peak_rss_worker_mib": _rss_mib(resource.RUSAGE_CHILDREN)}


def profile(steps: int) -> dict[str, Any]:
    from uuv_sim.simulate import simulate

    [setup] = _setups(1)
    prof = cProfile.Profile()
    prof.enable()
    simulate(setup, n_steps=steps)
    prof.disable()
    buf = io.StringIO()
    stats = pstats.Stats(prof, stream=buf)
    stats.sort_stats("tottime").print_stats(14)
    text = buf.getvalue()
    body = text[text.index("ncalls"):] if "ncalls" in text else text
    body = re.sub(r"\S*/(src|site-packages)/", "", body)
    total = sum(v[2] for v in stats.stats.values())  # type: ignore[attr-defined]
    calls = sum(v[1] for v in stats.stats.values())  # type: ignore[attr-defined]
    return {"steps": steps, "text": body.rstrip(), "function_calls_per_step": calls / steps,
            "profiled_s_per_step": total / steps}


def baseline() -> dict[str, Any]:
    _setups(1)
    import uuv_sim.batch
    import uuv_sim.simulate  # noqa: F401

    return {"peak_rss_mib": _rss_mib()}


def graph(duration: float) -> dict[str, Any]:
    run_sh = REPO / "scripts" / "run.sh"
    if not run_sh.exists():
        return {"available": False, "why": "scripts/run.sh does not exist"}
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        proc = subprocess.run(["bash", str(run_sh), str(HELIX), "--out", f"{tmp}/run", "--duration", str(duration)],
                              capture_output=True, text=True, timeout=1800, check=False)
        wall = time.perf_counter() - t0
    text = proc.stdout + proc.stderr
    m = re.search(r"real[- ]time factor[^0-9]*([0-9.,]+)", text, re.IGNORECASE)
    return {"available": proc.returncode == 0, "returncode": proc.returncode, "duration_s": duration, "wall_s": wall,
            "real_time_factor": float(m.group(1).replace(",", "")) if m else None,
            "peak_rss_children_mib": _rss_mib(resource.RUSAGE_CHILDREN), "tail": text[-1500:]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.measure")
    p.add_argument("kind", choices=("baseline", "single", "batch", "campaign", "profile", "graph"))
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--runs", type=int, default=1000)
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--draws", type=int, default=100)
    p.add_argument("--duration", type=float, default=100.0)
    a = p.parse_args(argv)
    out: dict[str, Any]
    if a.kind == "baseline":
        out = baseline()
    elif a.kind == "single":
        out = single(a.steps)
    elif a.kind == "batch":
        out = batch(a.runs, a.steps)
    elif a.kind == "campaign":
        out = campaign(a.jobs, a.draws, a.duration)
    elif a.kind == "profile":
        out = profile(a.steps)
    else:
        out = graph(a.duration)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
