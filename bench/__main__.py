"""``python -m bench``: run every benchmark (each repeat in a fresh process) and write docs/performance.md."""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
PY = sys.executable


def measure(kind: str, *args: str) -> dict[str, Any]:
    proc = subprocess.run([PY, "-m", "bench.measure", kind, *args], cwd=REPO, capture_output=True, text=True,
                          check=False, timeout=3600)
    if proc.returncode != 0:
        raise SystemExit(f"bench: {kind} {' '.join(args)} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _runs(kind: str, repeats: int, args: tuple[str, ...], key: str) -> list[dict[str, Any]]:
    """``repeats`` fresh-process measurements, each reported on stderr by its ``key`` figure."""
    runs = []
    for _ in range(repeats):
        runs.append(measure(kind, *args))
        value = runs[-1].get(key)
        shown = f"{value:,.1f}" if isinstance(value, (int, float)) else str(value)
        print(f"  {kind} {' '.join(args)}: {shown} {key}", file=sys.stderr, flush=True)
    return runs


def _command(kind: str, args: tuple[str, ...]) -> str:
    return f"python -m bench.measure {kind} {' '.join(args)}".strip()


def repeated(kind: str, repeats: int, *args: str, key: str) -> dict[str, Any]:
    """Median over ``repeats`` fresh processes of every numeric field; ``key`` is the headline figure."""
    runs = _runs(kind, repeats, args, key)
    out = dict(runs[0])
    for k, v in runs[0].items():
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            out[k] = statistics.median(r[k] for r in runs)
    out["repeats"] = [r[key] for r in runs]
    out["command"] = _command(kind, args)
    return out


def median_run(kind: str, repeats: int, *args: str, key: str = "real_time_factor") -> dict[str, Any]:
    """The repeat whose ``key`` is the median of ``repeats`` fresh runs (nested figures such as a trace
    breakdown cannot be median-ed field by field), with every repeat's ``key``."""
    runs = _runs(kind, repeats, args, key)
    ok = [r for r in runs if r.get(key) is not None]
    if not ok:
        raise SystemExit(f"bench: {kind} {' '.join(args)} gave no {key}: {runs[-1].get('tail', '')}")
    out = dict(sorted(ok, key=lambda r: r[key])[len(ok) // 2])
    out["repeats"] = [r.get(key) for r in runs]
    out["command"] = _command(kind, args)
    return out


def machine() -> dict[str, Any]:
    import numpy as np

    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        simd = np._core._multiarray_umath.__cpu_features__  # type: ignore[attr-defined]
        simd_on = [k for k in ("AVX2", "AVX512F", "AVX512_SKX", "AVX512_ICL", "AVX512_SPR") if simd.get(k)]
    except AttributeError:
        simd_on = []
    mem = "unknown"
    try:
        kb = int(next(x for x in Path("/proc/meminfo").read_text().splitlines() if x.startswith("MemTotal")).split()[1])
        mem = f"{kb / 1024 / 1024:.1f} GiB"
    except (OSError, StopIteration, ValueError):
        pass
    return {"cpu": model, "cores": os.cpu_count(), "memory": mem, "python": platform.python_version(),
            "numpy": np.__version__, "numpy_simd": simd_on, "platform": platform.platform(),
            "loadavg_start": Path("/proc/loadavg").read_text().split()[:3]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench", description=__doc__)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--quick", action="store_true", help="short horizons (a smoke run, not for the docs)")
    p.add_argument("--no-graph", action="store_true", help="skip the ROS graph figures")
    p.add_argument("--out", type=Path, default=REPO / "docs" / "performance.md")
    p.add_argument("--note", default="", help="a sentence added to the provisional banner (e.g. idle spot checks)")
    p.add_argument("--render-only", action="store_true", help="only rewrite the report from bench/results.json")
    a = p.parse_args(argv)
    if a.render_only:
        from bench.report import render

        data = json.loads((REPO / "bench" / "results.json").read_text())
        data["note"] = a.note or data.get("note", "")
        a.out.write_text(render(data), encoding="utf-8")
        return 0
    r = a.repeats
    q = a.quick
    res: dict[str, Any] = {"machine": machine(), "started": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
                           "quick": q, "note": a.note}
    print(f"bench: {res['machine']['cpu']}, load {res['machine']['loadavg_start']}", file=sys.stderr)
    res["baseline"] = repeated("baseline", 1, key="peak_rss_mib")
    single_steps = 5_000 if q else 100_000
    res["single"] = repeated("single", r, "--steps", str(single_steps), key="steps_per_s")
    res["profile"] = measure("profile", "--steps", "2000")
    res["profile_batch"] = measure("profile", "--runs", "1000", "--steps", "100" if q else "300")
    bsteps = 300 if q else 1000
    res["batch_runs"] = [repeated("batch", r, "--runs", str(b), "--steps", str(bsteps), key="run_steps_per_s")
                         for b in ((1, 10, 100, 1000) if q else (1, 10, 100, 300, 1000, 3000))]
    res["batch_horizon"] = [repeated("batch", r, "--runs", "1000", "--steps", str(n), key="run_steps_per_s")
                            for n in ((300, 1000) if q else (1000, 3000, 10_000))]
    cdraws, cdur = (10, 10.0) if q else (200, 100.0)
    res["campaign"] = [repeated("campaign", r, "--jobs", str(j), "--draws", str(cdraws), "--duration", str(cdur),
                                key="run_steps_per_s") for j in (1, 2)]
    if not a.no_graph:
        gdur = "20" if q else "100"
        res["graph"] = median_run("graph", r, "--duration", gdur)
        res["graph_traced"] = median_run("graph", 1, "--duration", gdur, "--trace")
        res["graph_single"] = median_run("graph", r, "--duration", gdur, "--executor", "single")
        res["inprocess"] = median_run("inprocess", r, "--duration", gdur)
        res["inprocess_traced"] = median_run("inprocess", 1, "--duration", gdur, "--trace")
        res["hop"] = measure("hop", "--round-trips", "1000" if q else "5000")
        res["codec"] = measure("codec", "--runs", "2000" if q else "20000")
        res["corework"] = measure("corework", "--runs", "500" if q else "3000")
    res["machine"]["loadavg_end"] = Path("/proc/loadavg").read_text().split()[:3]
    previous = REPO / "bench" / "results.json"
    if previous.exists():  # the robustness campaign's own figure is not rerun here (~13 min): keep it
        kept = json.loads(previous.read_text()).get("campaign_robustness")
        if kept:
            res["campaign_robustness"] = kept
    (REPO / "bench" / "results.json").write_text(json.dumps(res, indent=1) + "\n")
    from bench.report import render

    a.out.write_text(render(res), encoding="utf-8")
    print(f"bench: wrote {a.out} and bench/results.json", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
