"""One measurement per process (so peak RSS is that measurement's): ``python -m bench.measure KIND [options]``.

Prints one JSON object on stdout. Kinds: ``baseline`` (imports and setup only), ``single`` (simulate()),
``batch`` (simulate_batch with online metrics, one core), ``campaign`` (uuv-sim campaign end to end),
``profile`` (cProfile of simulate()), ``graph`` (scripts/run.sh --trace, the multi-process ROS graph),
``inprocess`` (the same nodes and the recorder in one process).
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


def profile(steps: int, runs: int = 1) -> dict[str, Any]:
    """cProfile of simulate() (``runs`` = 1) or of simulate_batch() over ``runs`` runs (online metrics)."""
    prof = cProfile.Profile()
    if runs == 1:
        from uuv_sim.simulate import simulate

        [setup] = _setups(1)
        prof.enable()
        simulate(setup, n_steps=steps)
        prof.disable()
    else:
        from uuv_sim.batch import MetricsAccumulator, reference_table, simulate_batch

        setups = _setups(runs)
        reference_table(setups[0].trajectory, setups[0].dt_ns, steps)
        prof.enable()
        simulate_batch(setups, n_steps=steps, recorder=MetricsAccumulator(window=(0.0, None)))
        prof.disable()
    buf = io.StringIO()
    stats = pstats.Stats(prof, stream=buf)
    stats.sort_stats("tottime").print_stats(14)
    text = buf.getvalue()
    body = text[text.index("ncalls"):] if "ncalls" in text else text
    body = re.sub(r"\S*/(src|site-packages)/", "", body)
    total = sum(v[2] for v in stats.stats.values())  # type: ignore[attr-defined]
    calls = sum(v[1] for v in stats.stats.values())  # type: ignore[attr-defined]
    return {"steps": steps, "runs": runs, "text": body.rstrip(), "function_calls_per_step": calls / steps,
            "profiled_s_per_step": total / steps}


def baseline() -> dict[str, Any]:
    _setups(1)
    import uuv_sim.batch
    import uuv_sim.simulate  # noqa: F401

    return {"peak_rss_mib": _rss_mib()}


def _traced(trace_dir: Path) -> dict[str, Any]:
    from uuv_common.steptrace import breakdown, read_trace

    rows = [r for f in sorted(trace_dir.glob("trace_*.csv")) for r in read_trace(f)]
    return breakdown(rows) if rows else {}


def graph(duration: float, executor: str = "events", trace: bool = False) -> dict[str, Any]:
    """scripts/run.sh (one process per node and the recorder): the real-time factor the plant reports; with
    ``trace`` (run.sh --trace) also the per-hop breakdown, CPU per step and peak RSS of every process."""
    run_sh = REPO / "scripts" / "run.sh"
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        cmd = ["bash", str(run_sh), str(HELIX), "--out", f"{tmp}/run", "--duration", str(duration),
               "--executor", executor, *(["--trace"] if trace else [])]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1800, check=False)
        wall = time.perf_counter() - t0
        traced = _traced(Path(tmp) / "run" / "logs") if trace else {}
    text = proc.stdout + proc.stderr
    m = re.search(r"uuv_plant: .*real[- ]time factor ([0-9.]+)", text)
    return {"available": proc.returncode == 0, "returncode": proc.returncode, "duration_s": duration, "wall_s": wall,
            "executor": executor, "real_time_factor": float(m.group(1)) if m else None,
            "traced": trace, "peak_rss_children_mib": _rss_mib(resource.RUSAGE_CHILDREN), "trace": traced,
            "tail": text[-1500:]}


#: Transport / QoS variants of the two-process ping-pong (bench/alternatives/dds_hop.py): (label, env, qos).
HOP_VARIANTS: tuple[tuple[str, dict[str, str], str], ...] = (
    ("shipped: localhost discovery, reliable KEEP_ALL", {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}, "keep_all"),
    ("reliable KEEP_LAST(100)", {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}, "keep_last"),
    ("subnet discovery (Fast DDS builtin transports: SHM + UDP)", {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"},
     "keep_all"),
    ("XML profile: SHM + loopback UDP", {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                                        "FASTRTPS_DEFAULT_PROFILES_FILE": "bench/alternatives/fastdds_shm.xml"},
     "keep_all"),
    ("XML profile: loopback UDP only", {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                                       "FASTRTPS_DEFAULT_PROFILES_FILE": "bench/alternatives/fastdds_udp.xml"},
     "keep_all"),
)


def corework(n: int) -> dict[str, Any]:
    """The numpy work each node does per step, as the node calls it (us per call, best of 3 x ``n``)."""
    import timeit

    import numpy as np

    from uuv_controller.controller import control
    from uuv_observer.observer import initial_state, outputs
    from uuv_observer.observer import step as observer_step
    from uuv_plant.plant import step as plant_step
    from uuv_reference.reference import reference_state

    [s] = _setups(1)
    r = reference_state(s.trajectory, 12.34)
    ref = np.array([*r.p, r.theta, r.psi, r.u, r.q, r.r])
    tau = np.array([10.0, 1.0, 1.0])
    x_o = initial_state(s.x0[:5], nu_hat0=np.zeros(5), gamma2_hat0=np.zeros(5))
    cases = {
        "plant: RK4 step (uuv_plant.plant.step)": lambda: plant_step(s.x0, tau, 0.0, s.dt, s.plant),
        "observer: RK4 step (uuv_observer.observer.step)": lambda: observer_step(x_o, s.x0[:5], tau, 0.0, s.dt,
                                                                                 s.observer),
        "observer: outputs": lambda: outputs(x_o, s.x0[:5]),
        "controller: control law (44)": lambda: control(np.zeros(6), s.x0[:5], np.zeros(5), np.zeros(5), ref,
                                                        s.controller),
        "reference: reference_state": lambda: reference_state(s.trajectory, 12.34),
    }
    return {"per_call_us": {k: round(min(timeit.repeat(f, number=n, repeat=3)) / n * 1e6, 1)
                            for k, f in cases.items()}}


def codec(n: int) -> dict[str, Any]:
    """Cost of building one loop message: our struct CDR codec (uuv_common.ros_conversions) against rclpy's
    message classes and (de)serialization, per message in us (nav_msgs/Odometry and WrenchStamped)."""
    import timeit

    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message

    from uuv_common import ros_conversions as rc

    eta, lin, ang = [1.0, 2.0, 3.0, 0.1, 0.2], [1.5, 0.0, 0.0], [0.0, 0.01, 0.02]

    def rclpy_odometry() -> bytes:
        m = Odometry()
        m.header.stamp.sec, m.header.frame_id, m.child_frame_id = 1, "world_ned", "base_link_frd"
        m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z = eta[:3]
        m.twist.twist.linear.x, m.twist.twist.angular.y, m.twist.twist.angular.z = lin[0], ang[1], ang[2]
        return serialize_message(m)

    raw_o = rc.encode_odometry(10**9, eta, lin, ang)
    raw_w = rc.encode_wrench(10**9, lin, ang)
    cases = {
        "Odometry, ours: encode": lambda: rc.encode_odometry(10**9, eta, lin, ang),
        "Odometry, ours: decode": lambda: rc.decode_odometry(raw_o),
        "Odometry, rclpy: construct + serialize": rclpy_odometry,
        "Odometry, rclpy: deserialize": lambda: deserialize_message(raw_o, Odometry),
        "WrenchStamped, ours: encode": lambda: rc.encode_wrench(10**9, lin, ang),
        "WrenchStamped, ours: decode": lambda: rc.decode_wrench(raw_w),
        "WrenchStamped, rclpy: deserialize": lambda: deserialize_message(raw_w, WrenchStamped),
    }
    return {"per_message_us": {k: round(min(timeit.repeat(f, number=n, repeat=3)) / n * 1e6, 2)
                               for k, f in cases.items()}}


def hop(n: int) -> dict[str, Any]:
    """The per-message cost of rclpy + Fast DDS, two processes, raw pre-serialized Odometry, per variant."""
    import os

    out = []
    for label, env, qos in HOP_VARIANTS:
        full = {k: v for k, v in os.environ.items() if k != "FASTRTPS_DEFAULT_PROFILES_FILE"}
        full.update({k: str(REPO / v) if k == "FASTRTPS_DEFAULT_PROFILES_FILE" else v for k, v in env.items()})
        full["ROS_DOMAIN_ID"] = str(150 + os.getpid() % 60)
        proc = subprocess.run([sys.executable, str(REPO / "bench" / "alternatives" / "dds_hop.py"), "--n", str(n),
                               "--qos", qos], capture_output=True, text=True, env=full, timeout=600, check=True)
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        out.append({"variant": label, "one_way_latency_us": r["one_way_latency_us_median"],
                    # both processes' CPU per one-way message: one publish in one, one receipt in the other
                    "cpu_us_per_message": round(r["cpu_us_per_hop_ping"] + r["cpu_us_per_hop_pong"], 1)})
    return {"round_trips": n, "variants": out}


def inprocess(duration: float, trace: bool = False) -> dict[str, Any]:
    """The same graph with every node and the recorder in ONE process on one EventsExecutor (no finishing
    of the run directory: the bag is closed, metrics and figures are not computed); ``trace`` as for graph."""
    import os

    import rclpy
    from rclpy.context import Context

    from uuv_common.lockstep import make_executor
    from uuv_controller.node import ControllerNode
    from uuv_observer.node import ObserverNode
    from uuv_plant.node import PlantNode
    from uuv_reference.node import ReferenceNode
    from uuv_sim.recorder import RecorderNode
    from uuv_sim.ros_params import load_setup, node_parameters, write_params

    overrides = {"sim.duration": duration}
    setup = load_setup(HELIX, overrides)
    with tempfile.TemporaryDirectory() as tmp:
        params = write_params(Path(tmp) / "params.yaml", node_parameters(
            setup, scenario_file=HELIX, overrides=overrides, run_dir=Path(tmp) / "run",
            trace_dir=tmp if trace else None))
        ctx = Context()
        rclpy.init(context=ctx, domain_id=150 + os.getpid() % 60, args=["--ros-args", "--params-file", str(params)])
        executor = make_executor("events", ctx)
        nodes = [PlantNode(context=ctx), ReferenceNode(context=ctx), ObserverNode(context=ctx),
                 ControllerNode(context=ctx)]
        recorder = RecorderNode(context=ctx)
        for n in [*nodes, recorder]:
            executor.add_node(n)
        t0 = time.perf_counter()
        while not (all(n.done.done() for n in nodes) and recorder.done.done()) and time.perf_counter() - t0 < 1800:
            executor.spin_once(timeout_sec=0.1)
        recorder.close()
        plant = nodes[0]
        sim = plant.inbox.step * plant.dt_ns * 1e-9
        loop_wall = (plant.wall_end or 0.0) - (plant.wall_start or 0.0)
        ok = all(n.end_event == "completed" for n in nodes)
        executor.shutdown()
        for n in [*nodes, recorder]:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
        traced = _traced(Path(tmp)) if trace else {}
    return {"available": ok, "duration_s": duration, "loop_wall_s": loop_wall, "traced": trace,
            "real_time_factor": sim / loop_wall if loop_wall > 0 else None, "peak_rss_mib": _rss_mib(),
            "trace": traced}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.measure")
    p.add_argument("kind", choices=("baseline", "single", "batch", "campaign", "profile", "graph", "inprocess", "hop",
                                      "codec", "corework"))
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--runs", type=int, default=1000)
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--draws", type=int, default=100)
    p.add_argument("--duration", type=float, default=100.0)
    p.add_argument("--round-trips", type=int, default=5000)
    p.add_argument("--executor", choices=("events", "single"), default="events")
    p.add_argument("--trace", action="store_true", help="graph / inprocess: trace every process (the per-hop "
                   "breakdown; costs about 1 us per message)")
    a = p.parse_args(argv)
    a.runs_given = "--runs" in (argv if argv is not None else sys.argv[1:])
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
        out = profile(a.steps, a.runs if a.runs_given else 1)
    elif a.kind == "corework":
        out = corework(a.runs)
    elif a.kind == "codec":
        out = codec(a.runs)
    elif a.kind == "hop":
        out = hop(a.round_trips)
    elif a.kind == "inprocess":
        out = inprocess(a.duration, a.trace)
    else:
        out = graph(a.duration, a.executor, a.trace)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
