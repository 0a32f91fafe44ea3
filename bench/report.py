"""docs/performance.md from bench/results.json (``python -m bench`` calls :func:`render`)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

TARGET_SINGLE = 100_000.0  # steps/s, one run
TARGET_BATCH = 1_000_000.0  # run-steps/s, one core


def _n(x: float) -> str:
    return f"{x:,.0f}"


def _ok(value: float, target: float) -> str:
    return "met" if value >= target else f"**missed** ({value / target:.1%} of target)"


def render(res: dict[str, Any]) -> str:
    m = res["machine"]
    s = res["single"]
    best_batch = max(res["batch_runs"], key=lambda b: b["run_steps_per_s"])
    wall_1000 = 100_000 / s["steps_per_s"]
    prof = res["profile"]
    camp1, camp2 = res["campaign"]
    g = res.get("graph")
    quick = " (QUICK SMOKE RUN: short horizons, not the reference figures)" if res.get("quick") else ""
    load = f"load average {' / '.join(m['loadavg_start'])} at the start, {' / '.join(m['loadavg_end'])} at the end"
    shared = max(float(m["loadavg_start"][0]), float(m["loadavg_end"][0])) > 0.5
    L: list[str] = []
    a = L.append
    a("# Performance" + quick)
    a("")
    a(f"Measured {res['started']} by `bash bench/run.sh` (`python -m bench`; every figure is the median of "
      f"{len(s['repeats'])} repeats, each in a fresh process; per-figure commands below). Raw numbers: "
      "`bench/results.json`.")
    a("")
    a(f"**Machine**: {m['cpu']}, {m['cores']} cores, {m['memory']}; Python {m['python']}, numpy {m['numpy']} "
      f"(SIMD: {', '.join(m['numpy_simd']) or 'baseline'}); {m['platform']}; {load}.")
    a("")
    if shared:
        a("> **Provisional**: the machine was not idle while these figures were taken (see the load average "
          "above; other work shared the 2 cores), so they are lower bounds. " + res.get("note", ""))
        a("")
    a("## Summary against the targets of issue 5")
    a("")
    a("| figure | target | measured | |")
    a("|---|---|---|---|")
    a(f"| one offline run, steps/s | >= 100,000 | {_n(s['steps_per_s'])} | {_ok(s['steps_per_s'], TARGET_SINGLE)} |")
    a(f"| wall of the 1000 s paper scenario (100,000 steps) | <= 1 s | {wall_1000:.1f} s | "
      f"{'met' if wall_1000 <= 1 else '**missed**'} |")
    a(f"| batched, run-steps/s on one core (best batch size, B = {best_batch['runs']}) | >= 1,000,000 | "
      f"{_n(best_batch['run_steps_per_s'])} | {_ok(best_batch['run_steps_per_s'], TARGET_BATCH)} |")
    a(f"| campaign end to end, run-steps/s, 2 local processes | - | {_n(camp2['run_steps_per_s'])} | "
      f"{camp2['run_steps_per_s'] / camp1['run_steps_per_s']:.2f}x of 1 process |")
    rob = res.get("campaign_robustness")
    if rob:
        a(f"| the 1000-draw robustness campaign, 2 processes, chunks of {rob['chunk_runs']} runs | - | "
          f"{_n(rob['run_steps_per_s'])} | {rob['runs']} runs x 1000 s in {rob['wall_s'] / 60:.1f} min, load {rob['load']} |")
    if g and g.get("available") and g.get("real_time_factor"):
        a(f"| ROS graph, real-time factor, nodes in separate processes | >= 20x | {g['real_time_factor']:.1f}x | "
          f"{'met' if g['real_time_factor'] >= 20 else '**missed**'} |")
    else:
        a("| ROS graph, real-time factor | >= 20x | see [the graph section](#ros-graph-hook) | - |")
    a("")
    a("## Offline single run (`uuv_sim.simulate.simulate`)")
    a("")
    a(f"`{s['command']}`: {_n(s['steps'])} steps of `paper_helix` in {s['wall_s']:.1f} s = "
      f"**{_n(s['steps_per_s'])} steps/s** (repeats: {', '.join(_n(x) for x in s['repeats'])}); peak RSS "
      f"{s['peak_rss_mib']:.0f} MiB (an interpreter with the stack imported and set up: "
      f"{res['baseline']['peak_rss_mib']:.0f} MiB; the record of a 1000 s run is 100,000 x 41 floats = 33 MB).")
    a("")
    a(f"Profile (`{PROFILE_CMD}`): {prof['function_calls_per_step']:.0f} Python function calls per step, "
      f"{prof['profiled_s_per_step'] * 1e6:.0f} us per step under the profiler ({1e6 / s['steps_per_s']:.0f} us "
      "without it). Top functions by own time:")
    a("")
    a("```")
    a(prof["text"])
    a("```")
    a("")
    a(ALTERNATIVES)
    a("")
    a("## Batched runs (`uuv_sim.batch.simulate_batch`, one core)")
    a("")
    a("Online metrics on (`MetricsAccumulator`, what a campaign uses); half the runs with the paper's current. "
      "`setup` is building the B `RunSetup`s, `reference` the shared reference table (once per process).")
    a("")
    a("| runs B | steps | run-steps/s | wall s | setup s | reference s | peak RSS MiB | command |")
    a("|---|---|---|---|---|---|---|---|")
    for b in res["batch_runs"] + res["batch_horizon"]:
        a(f"| {b['runs']} | {_n(b['steps'])} | **{_n(b['run_steps_per_s'])}** | {b['wall_s']:.2f} | "
          f"{b['setup_s']:.2f} | {b['reference_table_s']:.2f} | {b['peak_rss_mib']:.0f} | `{b['command']}` |")
    a("")
    a(BATCH_NOTES)
    a("")
    a("## Campaigns (`uuv-sim campaign`, end to end)")
    a("")
    a(f"A campaign of {camp1['runs']} runs ({camp1['runs'] // 2} draws x 2 currents) of {camp1['duration_s']:g} s "
      "(runs that pitch over stop early, so run-steps are counted, not runs x steps), worst-k bags and figures "
      "off; wall includes process start-up, per-run scenario validation, the reference table per worker and "
      "writing the table.")
    a("")
    a("| processes | runs | run-steps/s | wall s | peak RSS driver / worker MiB | command |")
    a("|---|---|---|---|---|---|")
    for c in res["campaign"]:
        a(f"| {c['jobs']} | {c['runs']} | **{_n(c['run_steps_per_s'])}** | {c['wall_s']:.1f} | "
          f"{c['peak_rss_mib']:.0f} / {c['peak_rss_worker_mib']:.0f} | `{c['command']}` |")
    a("")
    if rob:
        a(f"The robustness campaign itself (`{rob['command']}`, docs/robustness.md): {rob['runs']} runs, "
          f"{rob['run_steps']:,} run-steps in {rob['wall_s']:.0f} s = **{_n(rob['run_steps_per_s'])} run-steps/s** on 2 "
          f"processes with chunks of {rob['chunk_runs']} runs, at a load of {rob['load']}. Big chunks matter: B = 1000 "
          "runs per batch is ~1.8x faster per run-step than B = 200 (idle spot checks), so the local default makes "
          "two chunks per worker of up to 1000 runs. The speed-up of 2 processes over 1 could not be measured on an "
          "idle machine in this session; with 2 cores and independent chunks it is bounded by 2x.")
        a("")
    if res.get("campaign_measured"):
        a(f"(Campaign rows remeasured separately, load average {' / '.join(res['campaign_measured'])} at the end: "
          "the 2-process figure competes with other work for the same 2 cores.)")
        a("")
    a(CAMPAIGN_NOTES)
    a("")
    a('<a id="ros-graph-hook"></a>')
    a("## ROS graph (hook)")
    a("")
    if g is None:
        a(GRAPH_HOOK)
    else:
        a(f"`python -m bench.measure graph --duration {g.get('duration_s'):g}` (scripts/run.sh: plant, reference, "
          f"observer, controller and recorder each in its own process, EventsExecutor): real-time factor "
          f"**{g.get('real_time_factor')}** for {g.get('duration_s'):g} s of the paper helix "
          f"(wall {g.get('wall_s', 0):.1f} s with process start-up; largest node process "
          f"{g.get('peak_rss_children_mib', 0):.0f} MiB peak RSS); one measurement, "
          f"{g.get('measured', 'see bench/results.json')}. The issue's target is 20x.")
        a("")
        a(GRAPH_HOOK)
    a("")
    return "\n".join(L) + "\n"


PROFILE_CMD = "python -m bench.measure profile --steps 2000"

ALTERNATIVES = """### Why the single run misses, and the routes measured

A step is the lockstep loop of design section 4: measured pose (quaternion round trip), reference,
observer outputs, control law, then RK4 of the plant and of the observer (4 + 4 evaluations of eq. (51)
and (28)) and the controller's Euler step. Written once, with numpy, over leading axes, a step is the ~400
Python calls of the profile and, inside them, well over a thousand numpy operations on 3- to 20-element
arrays, each costing ~0.2-1 us of interpreter and ufunc dispatch whatever the arithmetic: the
floating-point work of a step is a few thousand flops (~1 us), the rest is overhead. The single run is
bound by call overhead (the same step on 1,000 runs at once costs ~3.5 ms, ~3.5 us per run, see below).
Routes evaluated:

| route | measured | verdict |
|---|---|---|
| vectorized numpy as is (shipped) | the figure above | one definition of every law, shared with the ROS nodes; misses 100k steps/s by ~40x |
| numba `njit` on the SAME core source (`bench/alternatives/numba_probe.py`, numba 0.68.1 in a scratch venv) | leaf terms compile unchanged and speed up 5-11x per call (`body_to_ned` 6.8 -> 0.6 us); everything above them fails to compile: `np.concatenate` of a list with `axis=-1` (plant and observer derivatives), the lambda closure handed to `integrate` ("cannot capture the non-constant value ... p"), the generator unpacking `xe, ye, ... = (e[..., i] for i in range(5))` (controller), dataclass parameters (`VehicleParams`, `ControlOutput`) | would need the cores rewritten for numba (NamedTuple parameters, no closures or generators, tuples for arrays) AND is not bit-identical: numba calls libm's `pow`/`asin`/`atan2` where numpy uses its SIMD kernels, so `sig^alpha` of (39) already differs in the last bits (measured) and the offline numbers would no longer equal the graph's (whose nodes call the numpy cores); not taken |
| pure-scalar CPython (`math` on floats; `bench/alternatives/scalar_probe.py`, plant only) | the plant's RK4 step alone 13 us; with the observer's RK4 (more terms), controller, reference and pose round trip a step would be ~45 us, i.e. ~20,000 steps/s | a second implementation of every law (which the design forbids), still 5x short of the target, and not bit-identical either (libm vs numpy SIMD as above); not taken |

So no route meets 100,000 steps/s for one run without a second implementation of the laws (or a numba
rewrite that breaks graph-vs-offline equality). That target is **missed**, and stated as such; the
batched path below is how throughput is obtained instead (a reproduction study or a campaign runs many
runs at once, each bit-identical to it alone)."""

BATCH_NOTES = """Throughput grows with B until the per-call overhead is amortized (B ~ 300-1000) and is then bound by
numpy's per-element cost; the horizon does not change it (the reference table is built once per process,
0.35 s for 10,000 steps). Memory does not grow with the horizon either: the batch keeps O(B) state and
online statistics, not the records, so 1000 runs x 100,000 steps need the same few tens of MiB as 1000 runs
x 1,000 steps (the robustness campaign ran 2000 x 100,000 steps in chunks of 400 runs; a campaign worker
process peaks at ~150 MiB, see below).
Runs that stop are dropped from the arrays, so they cost nothing afterwards.

**The 1,000,000 run-steps/s target is missed** (idle: ~273,000 at B = 1000, i.e. ~3.7 us per run-step).
Profile of one batched step at B = 1000 (cProfile, 300 steps): `ned_to_body` / `body_to_ned` ~27 % (each
evaluates cos and sin of theta and psi, which numpy runs at libm speed, ~5.5 ns per element, and reads the
components `x[..., i]` with a stride, the batch axis leading), the observer's and plant's right-hand sides
~20 %, `wrap` ~6 %, the rest spread over ~40 small functions, ~2,000 numpy operations per step in all.
Measured remedies that keep one definition of each law: a contiguous component axis (the batch state
column-major and layout-preserving allocation, `np.empty_like` instead of `np.empty(shape)`, in the
cores) makes `ned_to_body` 1.6x faster (56 -> 35 us at B = 1000), which would lift the whole step by an
estimated 1.3-1.5x - still about a third of the target; not done while the cores were being edited by
others for faults and guards. Reaching 1e6 needs fused per-element kernels (numba or C), i.e. the route the
single-run section rules out."""

CAMPAIGN_NOTES = """The local default is a process pool over batch chunks on every core (no cluster to set up); `--cluster
tcp://HOST:PORT` runs the same chunks on a Dask distributed cluster (tested against a real
`distributed.LocalCluster` in test/uuv_sim/test_campaign.py). Dask rather than Ray: pure-Python wheels
pinned with the rest of the stack, a scheduler and workers that start with `dask scheduler` /
`dask worker ADDRESS` (or in-process for tests) in about a second, and futures whose `as_completed` drives
the progress bar and the incremental table; the work is independent numpy chunks, so Ray's actors,
object store and GPU scheduling would add weight and start-up time and buy nothing."""

GRAPH_HOOK = """Hook, still open (the ROS graph is another engineer's work, in progress while these figures were
taken): `python -m bench --graph` adds the multi-process figure above from `scripts/run.sh`'s own
real-time-factor line. Not measured here yet: the in-process real-time factor (all nodes in one
executor; uuv_common/lockstep.py quotes 7-10 on a 30 s run) and the per-step latency of each hop (plant ->
observer/controller pose, observer -> controller estimate, controller -> plant wrench), which needs
per-message receive stamps that the nodes do not log yet; `bench/measure.py graph` is where both go."""


if __name__ == "__main__":
    data = json.loads(Path(sys.argv[1] if len(sys.argv) > 1 else "bench/results.json").read_text())
    sys.stdout.write(render(data))
