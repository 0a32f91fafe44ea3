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
    load = (f"load average {' / '.join(m['loadavg_start'])} at the start, {' / '.join(m['loadavg_end'])} at the end "
            "(which counts the benchmarks' own processes)")
    # the end figure includes the benchmarks' own processes (2-process campaigns, the graph's 5 processes)
    shared = float(m["loadavg_start"][0]) > 0.5
    L: list[str] = []
    a = L.append
    a("# Performance" + quick)
    a("")
    a(f"Measured {res['started']} by `bash bench/run.sh` (`python -m bench`; every speed figure is the median of "
      f"{len(s['repeats'])} repeats, each in a fresh process, except the traced graph runs, the profiles, the "
      "ping-pong (one run of 5,000 round trips), the codec and core-work timings (best of 3 within one process) "
      "and the robustness campaign (its own command, kept from its last run); per-figure commands below). Raw "
      "numbers: `bench/results.json`.")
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
          f"{_n(rob['run_steps_per_s'])} | {rob['runs']} runs x 1000 s in {rob['wall_s'] / 60:.1f} min, {rob['load']} |")
    if g and g.get("real_time_factor"):
        a(f"| ROS graph, real-time factor, nodes in separate processes | >= 20x | {g['real_time_factor']:.1f}x | "
          f"{'met' if g['real_time_factor'] >= 20 else '**missed**'} |")
        ip = res.get("inprocess")
        if ip and ip.get("real_time_factor"):
            a(f"| ROS graph, real-time factor, every node and the recorder in one process | - | "
              f"{ip['real_time_factor']:.1f}x | - |")
    else:
        a("| ROS graph, real-time factor | >= 20x | not measured (`--no-graph`) | - |")
    a("")
    a("## Offline single run (`uuv_sim.simulate.simulate`)")
    a("")
    a(f"`{s['command']}`: {_n(s['steps'])} steps of `paper_helix` in {s['wall_s']:.1f} s = "
      f"**{_n(s['steps_per_s'])} steps/s** (repeats: {', '.join(_n(x) for x in s['repeats'])}); peak RSS "
      f"{s['peak_rss_mib']:.0f} MiB (an interpreter with the stack imported and set up: "
      f"{res['baseline']['peak_rss_mib']:.0f} MiB; the record of a 1000 s run is 100,000 x 53 floats = 42 MB).")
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
    pb = res.get("profile_batch")
    if pb:
        a(f"Profile (`python -m bench.measure profile --runs {pb['runs']} --steps {pb['steps']}`): "
          f"{pb['profiled_s_per_step'] * 1e3:.1f} ms per batched step of {pb['runs']} runs under the profiler. "
          "Top functions by own time:")
        a("")
        a("```")
        a(pb["text"])
        a("```")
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
          f"processes with chunks of {rob['chunk_runs']} runs, {rob['load']} ({rob.get('total_wall_s', 0) / 60:.1f} "
          "min with the worst-run reruns and figures). Big chunks matter (the batch table: run-steps/s grow with B "
          "up to B ~ 1000), so the local default gives each worker two chunks of up to 1000 runs; with fewer runs "
          "than that, as in the 400-run rows above, two processes each get a smaller batch.")
        a("")
    a(CAMPAIGN_NOTES)
    a("")
    if g:
        L.extend(render_graph(res))
    a(OPEN)
    a("")
    return "\n".join(L) + "\n"


PROFILE_CMD = "python -m bench.measure profile --steps 2000"


def _us(st: dict[str, Any]) -> str:
    return f"{st['mean_us']:,.0f} | {st['median_us']:,.0f} | {st['p90_us']:,.0f}"


def render_graph(res: dict[str, Any]) -> list[str]:
    """The ROS graph section: real-time factors, the per-hop breakdown, CPU and memory per process, and
    the per-message costs that bound it."""
    g, gs, ip, hop, codec = (res.get(k) for k in ("graph", "graph_single", "inprocess", "hop", "codec"))
    gt, it_ = res.get("graph_traced") or g, res.get("inprocess_traced") or ip
    L: list[str] = []
    a = L.append
    a('<a id="ros-graph"></a>')
    a("## ROS graph (lockstep, the 1000 s paper helix's first 100 s)")
    a("")
    a("| configuration | real-time factor | repeats | command |")
    a("|---|---|---|---|")
    for label, x in (("separate processes (scripts/run.sh), EventsExecutor", g),
                      ("the same, traced (`--trace`: the breakdown below)", res.get("graph_traced")),
                      ("separate processes, SingleThreadedExecutor", gs),
                      ("one process, one EventsExecutor (nodes + recorder)", ip),
                      ("the same, traced", res.get("inprocess_traced"))):
        if x:
            reps = ", ".join(f"{v:.2f}" for v in x["repeats"] if v is not None)
            a(f"| {label} | **{x['real_time_factor']:.2f}** | {reps} | `{x['command']}` |")
    a("")
    t = gt["trace"]
    cp, period = t["critical_path"], t["step_period"]
    a(f"### Where a step goes (separate processes, traced: `{gt['command']}`; {t['steps']:,} steps after the "
      "first 100)")
    a("")
    a("Every node traced its receipts and publishes on CLOCK_MONOTONIC (`scripts/run.sh --trace`, "
      "uuv_common/steptrace.py); a step k -> k+1 is the chain below, and the segment means add up to the "
      "mean step period.")
    a("")
    a("| segment of the critical path | mean us | median us | p90 us |")
    a("|---|---|---|---|")
    for label, st in cp.items():
        a(f"| {label} | {_us(st)} |")
    a(f"| **step period** (plant: pose k out -> pose k+1 out) | **{_us(period)}** |")
    a("")
    cpu, rss = t["cpu_us_per_step"], t.get("peak_rss_mib", {})
    a("CPU time (user + system, all threads) per step and peak RSS of each process:")
    a("")
    a("| process | CPU us per step | peak RSS MiB |")
    a("|---|---|---|")
    for node, c in cpu.items():
        a(f"| {node} | {c:,.0f} | {rss.get(node, float('nan')):.0f} |")
    a(f"| **all five** | **{sum(cpu.values()):,.0f}** | {sum(rss.values()):.0f} |")
    a("")
    a("Every hop (publish in one process -> the subscriber's callback starts in another), us:")
    a("")
    a("| topic: publisher -> subscriber | median | p90 |")
    a("|---|---|---|")
    for k, st in t["hops"].items():
        a(f"| {k} | {st['median_us']:,.0f} | {st['p90_us']:,.0f} |")
    a("")
    a("Time inside each node's callback (wall clock: it includes being preempted by the other processes):")
    a("")
    a("| node on input | median us | p90 us |")
    a("|---|---|---|")
    for k, st in t["callbacks"].items():
        a(f"| {k} | {st['median_us']:,.0f} | {st['p90_us']:,.0f} |")
    a("")
    if it_ and it_.get("trace", {}).get("critical_path"):
        it = it_["trace"]
        a(f"One process, traced (`{it_['command']}`): step period {_us(it['step_period'])} (mean | median | p90 "
          f"us); the process uses {max(it['cpu_us_per_step'].values()):,.0f} us of CPU per step, peak RSS "
          f"{it_['peak_rss_mib']:.0f} MiB. Critical path means: "
          + "; ".join(f"{k} {v['mean_us']:,.0f}" for k, v in it["critical_path"].items()) + " us.")
        a("")
    if hop:
        a(f"### The cost of one message (`python -m bench.measure hop --round-trips {hop['round_trips']}`)")
        a("")
        a("Two processes ping-pong a pre-serialized nav_msgs/Odometry over raw subscriptions with the "
          "EventsExecutor (bench/alternatives/dds_hop.py), which is what the nodes do; CPU is both processes' "
          "user + system time per one-way message.")
        a("")
        a("| transport / QoS | one-way latency us (median) | CPU us per message |")
        a("|---|---|---|")
        for v in hop["variants"]:
            a(f"| {v['variant']} | {v['one_way_latency_us']:.0f} | {v['cpu_us_per_message']:.0f} |")
        a("")
    if codec:
        a("Building a message (`python -m bench.measure codec`), us per message:")
        a("")
        a("| operation | us |")
        a("|---|---|")
        for k, v in codec["per_message_us"].items():
            a(f"| {k} | {v:.1f} |")
        a("")
    work = (res.get("corework") or {}).get("per_call_us", {})
    if work:
        a("The numpy work of each node per step (`python -m bench.measure corework`), us per call:")
        a("")
        a("| call | us |")
        a("|---|---|")
        for k, v in work.items():
            a(f"| {k} | {v:.1f} |")
        a("")
    msg = min(v["cpu_us_per_message"] for v in hop["variants"]) if hop else float("nan")
    codec_us = 0.0
    if codec:
        c = codec["per_message_us"]  # per step: 3 Odometry and 1 pose encoded ~ Odometry; 4 decoded; 2 wrenches
        codec_us = 4 * c["Odometry, ours: encode"] + 4 * c["Odometry, ours: decode"] + 2 * (
            c["WrenchStamped, ours: encode"] + c["WrenchStamped, ours: decode"])
    cores = sum(work.values()) + codec_us
    floor = 22 * msg / 2 + cores  # 7 publishes + 15 receipts at half a one-way message each, plus the numpy work
    costs = [v["cpu_us_per_message"] for v in hop["variants"]] if hop else [float("nan")]
    a(GRAPH_NOTES.format(cpu_total=sum(cpu.values()), msg=msg, half=msg / 2, messaging=22 * msg / 2, cores=cores,
                         floor=floor, ratio=sum(cpu.values()) / floor, ceiling=2 * 10_000 / floor,
                         lo=min(costs), hi=max(costs), need=sum(cpu.values()) / 1000.0,
                         busy=sum(cpu.values()) / period["mean_us"]))
    a("")
    return L

ALTERNATIVES = """### Why the single run misses, and the routes measured

A step is the lockstep loop of design section 4: measured pose (quaternion round trip), reference,
observer outputs, control law, then RK4 of the plant and of the observer (4 + 4 evaluations of eq. (51)
and (28)) and the controller's Euler step. Written once, with numpy, over leading axes, a step is the ~400
Python calls of the profile and, inside them, well over a thousand numpy operations on 3- to 20-element
arrays, each costing ~0.2-1 us of interpreter and ufunc dispatch whatever the arithmetic: the
floating-point work of a step is a few thousand flops (~1 us), the rest is overhead. The single run is
bound by call overhead (the same step on 1,000 runs at once costs under 4 us per run, see below).
Routes evaluated:

| route | measured | verdict |
|---|---|---|
| vectorized numpy as is (shipped) | the figure above | one definition of every law, shared with the ROS nodes; misses 100k steps/s (summary table) |
| numba `njit` on the SAME core source (`bench/alternatives/numba_probe.py`, numba 0.68.1 in a scratch venv) | leaf terms compile unchanged and speed up 5-11x per call (`body_to_ned` 6.8 -> 0.6 us); everything above them fails to compile: `np.concatenate` of a list with `axis=-1` (plant and observer derivatives), the lambda closure handed to `integrate` ("cannot capture the non-constant value ... p"), the generator unpacking `xe, ye, ... = (e[..., i] for i in range(5))` (controller), dataclass parameters (`VehicleParams`, `ControlOutput`) | making it compile (NamedTuple parameters, no closures or generators) is not enough: jitted array code still allocates a temporary per operation on 3- to 20-element arrays, so the targets need per-element loop kernels, i.e. every law rewritten in that style, and used by the nodes too (else graph and offline would differ: numba calls libm's `pow`/`atan2` where numpy uses its SIMD kernels, so `sig^alpha` of (39) already differs in the last bits, measured), with every documented figure regenerated. It is the one route that can meet both targets; not done in this issue (see "Open" below) |
| pure-scalar CPython (`math` on floats; `bench/alternatives/scalar_probe.py`, plant only) | the plant's RK4 step alone 13 us; with the observer's RK4 (more terms), controller, reference and pose round trip a step would be ~45 us, i.e. ~20,000 steps/s | a second implementation of every law (which the design forbids), still 5x short of the target, and not bit-identical either (libm vs numpy SIMD as above); not taken |

So the shipped numpy cores miss 100,000 steps/s for one run (summary table), and the target is
**missed**, stated as such. Meeting it needs the laws as compiled per-element kernels (numba, above), shared by the nodes and
the offline runner; until then the batched path below is how throughput is obtained (a reproduction study
or a campaign runs many runs at once, each bit-identical to it alone)."""

BATCH_NOTES = """Throughput grows with B until the per-call overhead is amortized (B ~ 300-1000) and is then bound by
numpy's per-element cost; the horizon does not change it (the reference table is built once per process,
0.35 s for 10,000 steps). Memory does not grow with the horizon either: the batch keeps O(B) state and
online statistics, not the records, so 1000 runs x 100,000 steps need the same few tens of MiB as 1000 runs
x 1,000 steps (the rows at 1,000 to 10,000 steps; the robustness campaign ran 2000 x 100,000 steps in chunks
of 500 runs; worker peak RSS in the campaign table below).
Runs that stop are dropped from the arrays, so they cost nothing afterwards, and a stop costs O(B): the
remaining rows of the stacked parameters are taken. (Before issue 5's last commits every stop restacked the
parameters of every remaining run from its scenario, which made the cost quadratic in B: 130,390
run-steps/s at B = 1000 and 70,863 at B = 3000, measured just before the fix and kept in
`git show 5740c97:docs/performance.md`.)

**The 1,000,000 run-steps/s target is missed** (best row above). The profile of the batched step below
shows why: the time is spread over the same ~40 small functions as the single run, each now a numpy
operation over B elements; `ned_to_body` / `body_to_ned` lead (each evaluates cos and sin of theta and psi,
which numpy runs at libm speed per element, and reads the components `x[..., i]` with a stride, the batch
axis leading), then the observer's and plant's right-hand sides and `wrap`; about 2,000 numpy operations
per step in all, each a full pass over memory. A contiguous component axis (a column-major batch state)
would make those reads unit-stride but changes which numpy inner loops run, so the batch-equals-single
bit identity would have to be re-proven; not tried (ned_to_body is a tenth of the step). Reaching 1e6 needs fused per-element
kernels (numba or C), the route of the single-run section."""

CAMPAIGN_NOTES = """The local default is a process pool over batch chunks on every core (no cluster to set up); `--cluster
tcp://HOST:PORT` runs the same chunks on a Dask distributed cluster (tested against a real
`distributed.LocalCluster` in test/uuv_sim/test_campaign.py). Dask rather than Ray: pure-Python wheels
pinned with the rest of the stack, a scheduler and workers that start with `dask scheduler` /
`dask worker ADDRESS` (or in-process for tests) in about a second, and futures whose `as_completed` drives
the progress bar and the incremental table; the work is independent numpy chunks, so Ray's actors,
object store and GPU scheduling would add weight and start-up time and buy nothing."""

OPEN = """## Open: what would meet the missed targets

- **One run >= 100,000 steps/s, batched >= 1,000,000 run-steps/s**: the laws as compiled per-element
  kernels (numba loops over the batch axis, or C), called by the nodes, the offline runner and the batch
  alike, so that graph = offline = batch stays bit for bit; every documented figure would then be
  regenerated (their last bits change with the math library). Not done in issue 5: it is a rewrite of every
  core and of the batch loop. What it would buy, measured on the plant alone
  (`bench/alternatives/numba_kernel_probe.py`, numba 0.68.1 in a scratch venv, one run of the probe): the
  plant's RK4 step takes 1.0 us called from Python for one run (the numpy step: about 130 us, core-work table) and
  0.37 us per run-step looped over 1000 runs inside one compiled call. The plant is about a quarter of a
  step's numpy work, so both targets come within reach only with the whole step compiled, the loop
  included: at ~1 us of Python dispatch per compiled call, a step that makes a handful of calls from Python
  already costs most of the 10 us that 100,000 steps/s allow.
- **Graph >= 20x on 2 cores**: fewer messages per step than design section 4's 7 topics to 15
  subscriptions, a cheaper per-message path than rclpy (C++ nodes), or more cores (the floor above).
- **2 campaign processes on 2 cores scale 1.3x, not 2x**: each process gets half the runs, so half the batch
  size, and pays its own start-up and reference table; with campaigns of a few hundred runs the bigger
  batch of one process wins back most of the second core."""

GRAPH_NOTES = """### Why the graph misses 20x, and what was cut

The multi-process graph is limited by CPU: the five processes together use {cpu_total:,.0f} us of CPU per
step (traced run, table above; {busy:.1f} of the 2 cores busy on average), and 2 cores give
2 x 10 ms / 20 = 1,000 us of CPU per step at 20x real time. Per step the
contract of design section 4 moves 7 messages to 15 subscriptions (/clock -> reference, recorder; the
pose -> observer, controller, recorder; ground truth -> recorder; reference, estimate and injection ->
controller, recorder; the wrench -> plant, observer, recorder). One message between two rclpy processes
costs at least {msg:.0f} us of CPU, publish and receipt together, even with the machine to itself
(ping-pong table: the cheapest transport and QoS tried). Counting a publish and a receipt at half of that each, the 7
publishes and 15 receipts of a step need about 22 x {half:.0f} = {messaging:,.0f} us, and the nodes' numpy
work and codec about {cores:,.0f} us more (tables above): an estimate of about {floor:,.0f} us of CPU per
step, i.e. about {ceiling:.0f}x real time on 2 perfectly shared cores, before any contention. (An estimate,
not a bound: a subscriber that takes several messages per wake-up, as the recorder and the controller may,
pays less than the ping-pong's one wake-up per message.) The graph uses {ratio:.1f}x that estimate: with 5 busy processes on 2 cores every publish wakes a reader that preempts the publisher, and each receipt crosses two threads
(Fast DDS's receive thread, then the executor's). **20x is missed, and by this estimate is out of reach
on this machine with rclpy and Fast DDS under the section-4 topics**: it would need fewer messages per step (a contract
change, e.g. the recorder fed by one multiplexed topic), nodes with a cheaper per-message path than rclpy
(C++; rclcpp is not in the PyPI set here, so not measured), or more cores. In one process (first table) the nodes share one core, and Fast DDS delivers their messages
intra-process, without the transport.

The levers the issue names, each measured:
- **Executor**: the EventsExecutor (shipped) against the SingleThreadedExecutor, first table.
- **Message construction**: nodes publish pre-serialized bytes built by a struct codec and take raw bytes
  (`raw=True`), never rclpy message objects (codec table: several times cheaper than rclpy's classes).
- **QoS and transport**: reliable KEEP_ALL (shipped) against KEEP_LAST, and Fast DDS's transports under
  localhost discovery (shipped) and subnet discovery (its builtin SHM + UDP), and XML profiles with SHM +
  loopback UDP or loopback UDP only (bench/alternatives/fastdds_*.xml): {lo:.0f}-{hi:.0f} us of CPU per message across all of them
  (ping-pong table), a spread of tens of per cent where 20x needs the per-step cost divided by about
  {need:.0f}. Reliable KEEP_ALL stays (section 4 asks for reliable; KEEP_ALL never drops a sample for a slow
  recorder), and so does localhost discovery (runs stay private to the machine).
- **Hops per step**: already the minimum of the contract (no node publishes or subscribes to anything the
  contract does not name); the observer's and the plant's RK4 both start on the wrench and overlap. What a
  hop costs beyond the ping-pong latency is waiting for a core (every-hop table).

Determinism is unaffected by any of this: the lockstep inbox orders by stamp, and the graph's bag equals
the offline run bit for bit (test/ros/test_ros_graph.py, test/ros/test_ros_run_script.py)."""


if __name__ == "__main__":
    data = json.loads(Path(sys.argv[1] if len(sys.argv) > 1 else "bench/results.json").read_text())
    sys.stdout.write(render(data))
