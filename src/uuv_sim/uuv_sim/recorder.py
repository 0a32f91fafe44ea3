"""The recorder node: every section-4 topic, received as CDR bytes, written straight into the run's bag.

It subscribes to the seven topics with ``raw=True`` (no deserialization) and reliable KEEP_ALL QoS,
buffers the messages by stamp and writes each complete step in the lockstep topic order, with log time
= sim time (the stamp), through :class:`uuv_sim.bag.BagWriter` (rosbag2, MCAP). It writes ``run.yaml``
when it starts, closes the bag at the end of the run (it knows ``n_steps``), on SIGINT or on SIGTERM so
that the bag always stays readable, and then finishes the run directory: ``metrics.json`` and
``figures/`` computed from the bag as read back, and ``run.yaml`` updated with what the graph did.

It also listens to ``/uuv/status`` (see :mod:`uuv_common.lockstep`): when a node announces the end of the
run (a runtime guard stopped it, or it failed) the recorder keeps recording until the graph has been quiet
for ``QUIET_S`` (messages still in flight are kept), then closes the bag and writes the reason into
run.yaml and metrics.json (``stop_reason``), with every node's end, rejected-message counts and counters.
A message that is stale, off-grid or a duplicate of a recorded stamp (a late or duplicated pose) is not
recorded, and counted (``not_recorded``): the bag holds one message per topic per step, as offline.

On SIGINT or SIGTERM (as a process) it does not stop taking messages at once: the nodes are being stopped
at the same moment, and what they published before is already on its way. It drains (keeps recording
until no message came for ``QUIET_S``, at most ``CLOSE_AFTER_S``), then closes the bag. A second signal
stops it at once (the bag is still finalized).

    python -m uuv_sim.recorder --ros-args --params-file PARAMS.yaml
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.task import Future
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from uuv_common import ros_conversions as rc
from uuv_common.errors import UUVError
from uuv_common.lockstep import (
    DEFAULT_EXECUTOR,
    PUBLISHER_OF,
    decode_status,
    describe,
    make_executor,
    spin_until_done,
)
from uuv_common.steptrace import StepTrace
from uuv_sim.bag import TOPICS, BagWriter, load_bag
from uuv_sim.record import RunRecord
from uuv_sim.ros_params import load_setup
from uuv_sim.setup_run import RunSetup
from uuv_sim.simulate import SimResult

__all__ = ["KEEP_ALL_QOS", "RecorderNode", "finish_run_dir", "main"]

#: The nodes of the loop (each announces its end on /uuv/status).
LOOP_NODES = tuple(dict.fromkeys(PUBLISHER_OF.values()))
#: After the end of the run is announced: close once no message came for this long (wall-clock s) and every
#: loop node has announced its end, or once no message came for CLOSE_AFTER_S whatever the announcements.
QUIET_S = 0.5
CLOSE_AFTER_S = 3.0
#: After the last step is recorded: wait at most this long for the nodes' final announcements (counts).
FINAL_REPORTS_S = 2.0
_FINAL = ("completed", "stopped", "failed", "ended")

#: The offered QoS of every loop topic as rosbag2 metadata records it (see ros_conversions.loop_qos).
KEEP_ALL_QOS = Qos(
    history=QosHistory.KEEP_ALL, depth=0, reliability=QosReliability.RELIABLE, durability=QosDurability.VOLATILE,
    deadline=QosTime(0, 0), lifespan=QosTime(0, 0), liveliness=QosLiveliness.AUTOMATIC,
    liveliness_lease_duration=QosTime(0, 0), avoid_ros_namespace_conventions=False,
)


class RecorderNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("uuv_recorder", **kwargs)
        p = {
            "run_dir": self.declare_parameter("run_dir", "", describe("Run directory to write (must not exist)",
                                                                       read_only=True)).value,
            "scenario_file": self.declare_parameter("scenario_file", "", describe(
                "Scenario the graph runs (for run.yaml and the metrics)", read_only=True)).value,
            "overrides": self.declare_parameter("overrides", "{}", describe(
                "JSON mapping of the dotted scenario overrides", read_only=True)).value,
        }
        self.dt_ns = int(self.declare_parameter("dt_ns", 10_000_000, describe(
            "Step in ns", read_only=True, lo=1, integer=True)).value)
        self.n_steps = int(self.declare_parameter("n_steps", 0, describe(
            "Steps of the run; the recorder finishes once it has them all (0: until stopped)",
            read_only=True, lo=0, integer=True)).value)
        self.executor_kind = self.declare_parameter("executor", DEFAULT_EXECUTOR, describe(
            "'events' or 'single'")).value
        self.idle_timeout = float(self.declare_parameter("step_timeout_s", 10.0, describe(
            "Stop recording when no message came for this long (wall-clock s) after the first one",
            lo=0.01, hi=1e6)).value)
        self.startup_timeout = float(self.declare_parameter("startup_timeout_s", 60.0, describe(
            "... or before the first one", lo=0.01, hi=1e6)).value)
        self.finish_files = bool(self.declare_parameter("finish_run_dir", True, describe(
            "Write metrics.json and figures/ after closing the bag")).value)
        self.trace_file = str(self.declare_parameter("trace_file", "", describe(
            "Write per-step receive times and the CPU time to this CSV when the bag is closed "
            "(uuv_common.steptrace; for the benchmarks); empty: off", read_only=True)).value)
        self.trace: StepTrace | None = StepTrace("uuv_recorder") if self.trace_file else None
        if not p["run_dir"]:
            raise UUVError("uuv_recorder: parameter 'run_dir' is not set")
        self.run_dir = Path(p["run_dir"])
        self.setup: RunSetup | None = None
        if p["scenario_file"]:
            self.setup = load_setup(p["scenario_file"], json.loads(p["overrides"]))
        self.done: Future = Future()
        self.pending: dict[int, dict[str, bytes]] = {}
        self.next_step = 0  # the first step not yet written
        self.counts = dict.fromkeys(TOPICS, 0)
        self.rejected = 0
        self.reports: dict[str, dict[str, Any]] = {}  # the latest /uuv/status announcement of every node
        self.end_announced: float | None = None  # when a node announced the end of the run
        self.all_recorded: float | None = None  # when the last step was written
        self.interrupted = False
        self.draining: float | None = None  # when SIGINT / SIGTERM asked it to stop (main() only)
        self.idle = False
        self.wall_start: float | None = None
        self.wall_end: float | None = None
        self.run_dir.mkdir(parents=True, exist_ok=True)
        if (self.run_dir / "bag").exists():
            raise UUVError(f"uuv_recorder: {self.run_dir / 'bag'} exists already; give a new run_dir")
        self.write_run_yaml(None)
        custom = {"uuv_sim.source": "ROS 2 graph (uuv_recorder)", "uuv_sim.dt_ns": str(self.dt_ns)}
        if self.setup is not None:
            custom.update({"uuv_sim.scenario": self.setup.scenario.name, "uuv_sim.seed": str(self.setup.scenario.seed)})
        self.writer = BagWriter(self.run_dir / "bag", custom_data=custom, qos=KEEP_ALL_QOS).open()
        for topic, msgtype in TOPICS.items():
            self.create_subscription(rc.message_class(msgtype), topic, self._callback(topic), rc.loop_qos(), raw=True)
        self.create_subscription(rc.message_class(rc.STATUS_TYPE), rc.STATUS, self._on_status, rc.status_qos())
        self.created = time.monotonic()
        self.idle = False
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.5, self._check_idle, clock=steady)
        self.create_timer(0.05, self._check_closing, clock=steady)

    def _on_status(self, msg: Any) -> None:
        doc = decode_status(msg.data)
        if doc is None:
            self.get_logger().warning(f"ignored a malformed {rc.STATUS} message")
            return
        node, event = doc["node"], doc["event"]
        self.reports[node] = doc
        if event in ("stopped", "failed") and self.end_announced is None:
            self.end_announced = time.monotonic()
            self.get_logger().info(f"{node} {event}: {doc.get('reason', '')}; recording what is still in flight")

    def _finals(self) -> bool:
        return all(self.reports.get(n, {}).get("event") in _FINAL for n in LOOP_NODES)

    def _check_closing(self) -> None:
        if self.done.done():
            return
        now = time.monotonic()
        if self.draining is not None:
            quiet = now - max(self.draining, self.wall_end or 0.0)
            if quiet > QUIET_S or now - self.draining > CLOSE_AFTER_S:
                self.done.set_result(False)
            return
        if self.all_recorded is not None:
            if self._finals() or now - self.all_recorded > FINAL_REPORTS_S:
                self.done.set_result(True)
            return
        if self.end_announced is not None:
            quiet = now - max(self.end_announced, self.wall_end or 0.0)
            if (quiet > QUIET_S and self._finals()) or quiet > CLOSE_AFTER_S:
                self.done.set_result(True)

    def stop_reason(self) -> str:
        """Why the run ended early ("" if it completed): the cause the nodes announced, else what was seen.

        A runtime guard's reason is the cause's own text (the offline runner's ``stop_reason``, word for word);
        a failure is prefixed with ``failed:`` and the node that detected it."""
        if self.n_steps and self.steps >= self.n_steps:
            return ""
        plant = self.reports.get("uuv_plant", {})
        ends = [plant] if plant.get("event") in ("stopped", "failed") else []
        ends += [r for r in self.reports.values() if r.get("event") in ("stopped", "failed")]
        if ends:
            first = ends[0]
            cause = first.get("cause") or {"node": first.get("node"), "reason": first.get("reason")}
            if first.get("event") == "stopped":
                return str(cause.get("reason", ""))
            return f"failed: {cause.get('node')}: {cause.get('reason', '')}"
        what = f"after {self.steps} of {self.n_steps or '?'} steps"
        if self.interrupted:
            return f"interrupted (SIGINT or SIGTERM) {what}"
        if self.idle:
            return f"the graph went quiet {what} (no message for {self.idle_timeout:g} s; see the node logs)"
        return f"the graph stopped {what} (see the node logs)"

    def counters(self) -> dict[str, int]:
        """The offline runner's counters (SimResult.counters) as the nodes announced them (empty without faults)."""
        plant = (self.reports.get("uuv_plant") or {}).get("counters") or {}
        if not plant:
            return {}
        out = {k: int(v) for k, v in sorted(plant.items())}
        obs = (self.reports.get("uuv_observer") or {}).get("counters") or {}
        for k in ("rejected_out_of_step", "rejected_no_fix"):
            if k in obs:
                out[k] = int(obs[k])
        return out

    def _check_idle(self) -> None:
        """End the recording if the graph went quiet (a node failed or was stopped): the bag is kept."""
        if self.done.done():
            return
        last, limit = ((self.wall_end, self.idle_timeout) if self.wall_end is not None
                       else (self.created, self.startup_timeout))
        if time.monotonic() - last > limit:
            self.get_logger().error(f"no message for {limit:g} s of wall-clock time after {self.steps} complete "
                                    f"steps of {self.n_steps or 'unbounded'}: stopping the recording")
            self.idle = True
            self.done.set_result(False)

    def _callback(self, topic: str) -> Callable[[bytes], None]:
        def cb(raw: bytes) -> None:
            t_ns = rc.stamp_ns(raw)
            k, rem = divmod(t_ns, self.dt_ns)
            step = self.pending.setdefault(k, {}) if (not rem and k >= self.next_step) else None
            if step is None or topic in step:
                self.rejected += 1
                self.get_logger().warning(f"not recorded: {topic} stamped {t_ns} ns (stale, off-grid or duplicate)",
                                          throttle_duration_sec=1.0)
                return
            if self.trace is not None:
                self.trace.recv(topic, k)
            now = time.monotonic()
            self.wall_start = self.wall_start if self.wall_start is not None else now
            self.wall_end = now
            step[topic] = bytes(raw)
            self.counts[topic] += 1
            while len(self.pending.get(self.next_step, ())) == len(TOPICS):
                self._write(self.next_step)
            if self.n_steps and self.next_step >= self.n_steps and self.all_recorded is None:
                self.all_recorded = now

        return cb

    def _write(self, k: int) -> None:
        msgs = self.pending.pop(k)
        for topic in TOPICS:  # lockstep order
            if topic in msgs:
                self.writer.write_raw(topic, k * self.dt_ns, msgs[topic])
        self.next_step = max(self.next_step, k + 1)

    def close(self) -> None:
        """Write what is buffered (incomplete steps too, in order) and finalize the bag. Safe to call twice."""
        if self.writer.closed:
            return
        for k in sorted(self.pending):
            self._write(k)
        self.writer.close()
        if self.trace is not None and (problem := self.trace.finish(self.next_step, self.trace_file)):
            self.get_logger().warning(problem)

    @property
    def steps(self) -> int:
        return min(self.counts.values())

    def summary(self) -> str:
        wall = (self.wall_end or 0.0) - (self.wall_start or 0.0)
        sim = max(self.steps - 1, 0) * self.dt_ns * 1e-9
        rtf = f"{sim / wall:.2f}" if wall > 0 else "n/a"
        return (f"recorded {sum(self.counts.values())} messages ({self.steps} complete steps of "
                f"{self.n_steps or 'unbounded'}) in {wall:.3f} s of wall-clock time: real-time factor {rtf}; "
                f"{self.rejected} not recorded")

    def graph_info(self) -> dict[str, Any]:
        wall = (self.wall_end or 0.0) - (self.wall_start or 0.0)
        sim = max(self.steps - 1, 0) * self.dt_ns * 1e-9
        return {
            "source": "ROS 2 graph (uuv_plant, uuv_reference, uuv_observer, uuv_controller; uuv_recorder)",
            "messages": dict(self.counts),
            "not_recorded": self.rejected,
            "wall_time_s": wall,
            "real_time_factor": (sim / wall) if wall > 0 else None,
            "nodes": {name: {k: r.get(k) for k in ("event", "step", "reason", "rejected", "counters")}
                      for name, r in sorted(self.reports.items())},
        }

    def write_run_yaml(self, record: RunRecord | None, *, stop_reason: str = "") -> None:
        """run.yaml: the resolved scenario (uuv_sim.rundir.run_metadata) and what the graph recorded."""
        from uuv_sim.rundir import run_metadata, write_run_yaml

        if self.setup is None:
            meta: dict[str, Any] = {"scenario": None}
        else:
            rec = record if record is not None else RunRecord.empty(0)
            completed = record is not None and len(rec) >= self.setup.n_steps and not stop_reason
            reason = stop_reason if record is not None else "running (the graph has not finished)"
            meta = run_metadata(self.setup, SimResult(rec, completed, "" if completed else reason,
                                                      counters=self.counters()))
        meta.setdefault("run", {}).update(self.graph_info())
        write_run_yaml(self.run_dir, meta)


def finish_run_dir(node: RecorderNode, *, figures: bool = True) -> dict[str, Any]:
    """After the bag is closed: read it back, update run.yaml, write metrics.json and figures/."""
    from uuv_sim.rundir import write_results

    rec = load_bag(node.run_dir / "bag").record
    node.write_run_yaml(rec, stop_reason=node.stop_reason())
    title = node.setup.scenario.name + " (ROS 2 graph)" if node.setup is not None else "ROS 2 graph"
    return write_results(node.run_dir, rec, figures=figures and len(rec) > 0, title=title)[0]


def main(args: list[str] | None = None) -> int:
    """Record until the run's last step, SIGINT or SIGTERM; then close the bag and finish the run directory.

    Exit codes: 0 recorded to the end of the run (completed, or ended early by the nodes: the reason is in
    run.yaml), 1 the graph went quiet without announcing an end or the run directory could not be finished,
    2 the parameters or the scenario were rejected (nothing written), 130 interrupted."""
    from rclpy.signals import SignalHandlerOptions

    try:  # SIGINT / SIGTERM are ours (drain, then close), not rclpy's (which would stop taking messages at once)
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as err:  # rclpy's RCLError: e.g. a params file that does not parse
        print(f"error: cannot start: {err}", file=sys.stderr)
        return 2
    node: RecorderNode | None = None
    code = 0

    def on_signal(signum: int, frame: Any) -> None:
        if node is None or node.draining is not None or node.done.done():
            raise KeyboardInterrupt  # a second signal: stop now (the bag is still finalized)
        node.interrupted = True
        node.draining = time.monotonic()
        node.get_logger().warning(f"{signal.Signals(signum).name}: recording what is still in flight, then "
                                  "closing the bag")

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        try:
            node = RecorderNode()
        except UUVError as err:
            print(f"error: {err}", file=sys.stderr)
            if rclpy.ok():
                rclpy.try_shutdown()
            return 2
        executor = make_executor(node.executor_kind)
        executor.add_node(node)
        node.get_logger().info(f"recording to {node.run_dir / 'bag'}")
        spin_until_done(executor, node.done, node.context)
        if node.interrupted or not node.done.done():
            code = 130  # SIGINT / SIGTERM
            node.interrupted = True
        elif node.idle:
            code = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 130
        if node is not None:
            node.interrupted = True
    except UUVError as err:
        print(f"error: {err}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            _close_bag(node)
    if node is not None:
        print(f"uuv_recorder: {node.summary()}", flush=True)
        if node.finish_files:
            try:
                finish_run_dir(node)
                print(f"uuv_recorder: finished {node.run_dir} (run.yaml, metrics.json, figures/)", flush=True)
            except UUVError as err:
                print(f"error: uuv_recorder: cannot finish {node.run_dir}: {err}", file=sys.stderr)
                code = code or 1
            except KeyboardInterrupt:
                print("uuv_recorder: interrupted while writing metrics.json and figures/", file=sys.stderr)
                code = 130
        node.destroy_node()
    if rclpy.ok():
        rclpy.try_shutdown()
    return code


def _close_bag(node: RecorderNode) -> None:
    """Close the bag with SIGINT and SIGTERM held off, so that it is always finalized (index, metadata)."""
    main_thread = threading.current_thread() is threading.main_thread()
    if main_thread:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        node.close()
    except KeyboardInterrupt:  # raised by BagWriter.close after it finalized the bag
        pass
    finally:
        if main_thread:  # from here on the default behaviour: Ctrl-C interrupts the finishing
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            signal.signal(signal.SIGINT, signal.default_int_handler)


if __name__ == "__main__":
    sys.exit(main())
