"""Per-hop cost of the graph's message path, measured on a two-process ping-pong (an experiment).

``python bench/alternatives/dds_hop.py [--n 5000] [--qos keep_all|keep_last] [--executor events|single]``
starts a ponger process and pings it with pre-serialized nav_msgs/Odometry bytes over raw subscriptions
(what the lockstep nodes do). Prints one JSON line: round trips, median one-way latency (half the round
trip), and the CPU time per one-way hop of each process (user + system of all threads, process_time;
the ponger's from its first ping on).
Run it under different ROS_AUTOMATIC_DISCOVERY_RANGE / FASTRTPS_DEFAULT_PROFILES_FILE settings to compare
transports (docs/performance.md, "ROS graph").
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np


def _qos(kind: str):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    if kind == "keep_all":
        return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def _executor(kind: str):
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor()


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=5000)
    ap.add_argument("--qos", default="keep_all", choices=("keep_all", "keep_last"))
    ap.add_argument("--executor", default="events", choices=("events", "single"))
    ap.add_argument("--role", default="ping", choices=("ping", "pong"))
    a = ap.parse_args()

    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from rclpy.task import Future

    rclpy.init()
    node = rclpy.create_node(f"hop_{a.role}")
    qos = _qos(a.qos)
    done = Future()
    if a.role == "pong":
        pub = node.create_publisher(Odometry, "/hop/pong", qos)
        started: list[float] = []  # CPU time at the first ping: discovery and start-up are not counted

        def echo(raw: bytes) -> None:
            if not started:
                started.append(time.process_time())
            pub.publish(raw)
            if raw[-1] == 1:
                done.set_result(True)
        node.create_subscription(Odometry, "/hop/ping", echo, qos, raw=True)
        ex = _executor(a.executor)
        ex.add_node(node)
        while not done.done():
            ex.spin_until_future_complete(done, timeout_sec=0.5)
        cpu = time.process_time() - started[0]
        time.sleep(0.2)
        print(json.dumps({"cpu_s": cpu}), flush=True)
        return 0

    env = dict(os.environ)
    pong = subprocess.Popen([sys.executable, __file__, "--role", "pong", "--qos", a.qos, "--executor", a.executor],
                            stdout=subprocess.PIPE, text=True, env=env)
    pub = node.create_publisher(Odometry, "/hop/ping", qos)
    msg = serialize_message(Odometry())
    last = msg[:-1] + b"\x01"
    stamps: list[int] = []
    state = {"i": 0}

    def back(raw: bytes) -> None:
        stamps.append(time.perf_counter_ns())
        state["i"] += 1
        if state["i"] >= a.n:
            done.set_result(True)
            return
        pub.publish(last if state["i"] == a.n - 1 else msg)
    node.create_subscription(Odometry, "/hop/pong", back, qos, raw=True)
    ex = _executor(a.executor)
    ex.add_node(node)
    while pub.get_subscription_count() < 1 or node.count_publishers("/hop/pong") < 1:
        ex.spin_once(timeout_sec=0.05)
    time.sleep(0.5)
    c0 = time.process_time()
    stamps.append(time.perf_counter_ns())
    pub.publish(msg if a.n > 1 else last)
    while not done.done():
        ex.spin_until_future_complete(done, timeout_sec=0.5)
    c1 = time.process_time()
    out = json.loads(pong.communicate(timeout=30)[0].strip().splitlines()[-1])
    rt = np.diff(np.array(stamps)) * 1e-3
    hops = 2 * a.n
    print(json.dumps({
        "discovery_range": os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", ""),
        "profiles_file": os.path.basename(os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE", "")),
        "qos": a.qos, "executor": a.executor, "round_trips": a.n,
        "one_way_latency_us_median": round(float(np.median(rt)) / 2, 1),
        "cpu_us_per_hop_ping": round((c1 - c0) / hops * 1e6, 1),
        "cpu_us_per_hop_pong": round(out["cpu_s"] / hops * 1e6, 1),
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
