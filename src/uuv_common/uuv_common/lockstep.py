"""The lockstep machinery shared by the four nodes (design section 4).

* :class:`StepInbox` (pure Python): per-step input slots keyed by stamp. A message is accepted only for
  the expected step or the next ``lookahead`` ones (DDS does not order across topics, so an input of
  step k+1 may legitimately arrive before the last input of step k); a stale, duplicate, off-grid or
  far-future stamp is rejected and counted, never used.
* :class:`LockstepNode` (rclpy): the common parameters (``dt_ns``, ``n_steps``, timeouts, peers), raw
  subscriptions feeding the inbox, publishers that hold their first messages until every expected
  subscriber is matched (a message published before discovery completes is lost), and a wall-clock
  watchdog that ends the run with an error naming the topic it waited for and the node that publishes it.
* :func:`run` is the body of every node's ``main()``: spin until the node finishes, then exit cleanly.

End of a run (``/uuv/status``, std_msgs/String, one JSON object per event, reliable and transient local):
every node announces how it ended: ``completed`` (its last step), ``stopped`` (a runtime guard ended the
run: the plant's pitch guard, the controller's divergence detector), ``failed`` (an error: a timeout, a
malformed input) or ``ended`` (it stopped because another node announced ``stopped`` or ``failed``). Each
announcement carries the node's step, its reason, its rejected-message counts and its counters, so the
recorder can finish the run directory with the reason and the counts. A stalled node that is not the run
owner (the plant) first announces ``waiting`` (which topics, published by whom) after ``step_timeout_s``;
the plant, ``REPORT_GRACE_S`` later, ends the run naming its own missing input and following the
``waiting`` reports to the node that sent none (killed or hung). If the plant itself is gone, every other
node fails by itself ``OWNER_GRACE_S`` after its step timeout.

Exit codes of a node process: 0 completed (or ended by another node), 1 failed, 2 its parameters were
rejected (it never started), 3 stopped by a runtime guard, 130 interrupted (SIGINT, SIGTERM).
"""

from __future__ import annotations

import json
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
import rclpy
from numpy.typing import NDArray
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription
from rclpy.task import Future

from uuv_common.errors import UUVError
from uuv_common.model import COEFFICIENT_NAMES, PERTURBED_NAMES, VehicleParams
from uuv_common.ros_conversions import (
    MEASURED_POSE,
    STATUS,
    STATUS_TYPE,
    TOPIC_TYPES,
    loop_qos,
    message_class,
    stamp_ns,
    status_qos,
)
from uuv_common.steptrace import StepTrace

__all__ = [
    "DEFAULT_EXECUTOR",
    "EXIT_CODES",
    "OWNER_GRACE_S",
    "REPORT_GRACE_S",
    "RUN_OWNER",
    "LockstepError",
    "LockstepNode",
    "StepInbox",
    "decode_status",
    "default_wait_for_subscribers",
    "describe",
    "make_executor",
    "run",
    "spin_until_done",
]

#: The EventsExecutor roughly doubles the multi-process graph's real-time factor over the
#: SingleThreadedExecutor (docs/performance.md, "ROS graph": `python -m bench.measure graph --executor ...`).
#: rclpy 7.1's EventsExecutor needs :func:`spin_until_done` (see there).
DEFAULT_EXECUTOR: Final = "events"

#: Who publishes each section-4 topic (for error messages and the default peer lists).
PUBLISHER_OF: Final[dict[str, str]] = {
    "/clock": "uuv_plant",
    "/uuv/measured_pose": "uuv_plant",
    "/uuv/ground_truth": "uuv_plant",
    "/uuv/reference": "uuv_reference",
    "/uuv/estimate": "uuv_observer",
    "/uuv/observer/injection": "uuv_observer",
    "/uuv/wrench": "uuv_controller",
}

#: Who subscribes to each section-4 topic in the full graph (the recorder records them all).
SUBSCRIBERS_OF: Final[dict[str, tuple[str, ...]]] = {
    "/clock": ("uuv_reference", "uuv_recorder"),
    "/uuv/measured_pose": ("uuv_observer", "uuv_controller", "uuv_recorder"),
    "/uuv/ground_truth": ("uuv_recorder",),
    "/uuv/reference": ("uuv_controller", "uuv_recorder"),
    "/uuv/estimate": ("uuv_controller", "uuv_recorder"),
    "/uuv/observer/injection": ("uuv_controller", "uuv_recorder"),
    "/uuv/wrench": ("uuv_plant", "uuv_observer", "uuv_recorder"),
}


#: The node that steps the run and ends it (on its last step, a guard, or a stall it diagnoses).
RUN_OWNER: Final = "uuv_plant"
#: Wall-clock s the run owner waits after its own step timeout for the others' ``waiting`` reports.
REPORT_GRACE_S: Final = 1.0
#: Wall-clock s any other node waits after its step timeout for the run owner to end the run.
OWNER_GRACE_S: Final = 5.0
#: Process exit code of each way a node ends (see the module docstring).
EXIT_CODES: Final[dict[str, int]] = {"completed": 0, "ended": 0, "failed": 1, "stopped": 3}
EXIT_CONFIG: Final = 2
EXIT_INTERRUPTED: Final = 130
#: Rejection reasons of the step inbox that mean "stamped out of step" (vs. "no-fix", "non-finite").
OUT_OF_STEP: Final = ("stale", "duplicate", "off-grid", "future")


def decode_status(data: str) -> dict[str, Any] | None:
    """A /uuv/status announcement (see the module docstring) as a mapping whose ``node`` and ``event`` are
    strings; None if it is not one."""
    try:
        doc = json.loads(data)
        doc["node"], doc["event"] = str(doc["node"]), str(doc["event"])
    except (ValueError, KeyError, TypeError):
        return None
    return doc if isinstance(doc, dict) else None


def default_wait_for_subscribers(node: str, *, recorder: bool = True) -> list[str]:
    """'TOPIC NODE' entries of every subscriber of the topics ``node`` publishes, in the full graph."""
    return [f"{topic} {sub}" for topic, pub in PUBLISHER_OF.items() if pub == node
            for sub in SUBSCRIBERS_OF[topic] if recorder or sub != "uuv_recorder"]


class LockstepError(UUVError):
    """The lockstep run cannot go on: an input timed out or a peer never matched."""


# ---------------------------------------------------------------------------------------------------------
# the inbox


@dataclass
class _Slot:
    t_ns: int
    raw: bytes


class StepInbox:
    """Input slots for the expected step ``step`` and the next ``lookahead`` steps, keyed by stamp."""

    REASONS: Final = (*OUT_OF_STEP, "no-fix", "non-finite")

    def __init__(self, topics: Iterable[str], *, dt_ns: int, first_step: int = 0, lookahead: int = 1) -> None:
        if dt_ns < 1:
            raise ValueError(f"dt_ns = {dt_ns}: expected >= 1")
        self.topics = tuple(topics)
        self.dt_ns = dt_ns
        self.step = first_step
        self.lookahead = lookahead
        self._slots: dict[tuple[str, int], _Slot] = {}
        self.rejected: Counter[tuple[str, str]] = Counter()
        self.accepted: Counter[str] = Counter()

    def t_ns(self, step: int | None = None) -> int:
        """The stamp of ``step`` (default: the expected step), k * dt_ns."""
        return (self.step if step is None else step) * self.dt_ns

    def offer(self, topic: str, t_ns: int, raw: bytes) -> str | None:
        """Store a message; return ``None`` if accepted, else the reason it was rejected (and counted)."""
        k, rem = divmod(t_ns, self.dt_ns)
        if rem:
            reason = "off-grid"
        elif k < self.step:
            reason = "stale"
        elif k > self.step + self.lookahead:
            reason = "future"
        elif (topic, k) in self._slots:
            reason = "duplicate"
        else:
            self._slots[(topic, k)] = _Slot(t_ns, raw)
            self.accepted[topic] += 1
            return None
        self.rejected[(topic, reason)] += 1
        return reason

    def has(self, *topics: str) -> bool:
        """True if every topic has its message for the expected step."""
        return all((t, self.step) in self._slots for t in topics)

    def get(self, topic: str) -> bytes:
        """The raw message of ``topic`` for the expected step (KeyError if absent)."""
        return self._slots[(topic, self.step)].raw

    def missing(self, topics: Iterable[str]) -> list[str]:
        return [t for t in topics if (t, self.step) not in self._slots]

    def discard(self, topic: str, reason: str) -> None:
        """Reject the expected step's message of ``topic`` after it was stored (e.g. non-finite once decoded):
        counted, and the slot is free again for a valid message of that step."""
        if self._slots.pop((topic, self.step), None) is not None:
            self.accepted[topic] -= 1
        self.rejected[(topic, reason)] += 1

    def count(self, topic: str, reason: str) -> None:
        """Count a rejection the node decided itself (a no-fix pose it keeps as 'no measurement this step')."""
        self.rejected[(topic, reason)] += 1

    def rejected_by(self, topic: str, reasons: Iterable[str]) -> int:
        """How many messages of ``topic`` were rejected for any of ``reasons``."""
        wanted = set(reasons)
        return sum(n for (t, r), n in self.rejected.items() if t == topic and r in wanted)

    def advance(self) -> None:
        """Move to the next step; the expected step's slots are dropped."""
        for t in self.topics:
            self._slots.pop((t, self.step), None)
        self.step += 1

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def rejection_report(self) -> str:
        if not self.rejected:
            return "no message rejected"
        return ", ".join(f"{n} {reason} on {topic}" for (topic, reason), n in sorted(self.rejected.items()))


# ---------------------------------------------------------------------------------------------------------
# parameters


def describe(
    text: str, *, read_only: bool = False, lo: float | None = None, hi: float | None = None, integer: bool = False
) -> ParameterDescriptor:
    """A ParameterDescriptor with a description and, where given, a range (integer or floating point)."""
    d = ParameterDescriptor(description=text, read_only=read_only)
    if lo is not None or hi is not None:
        if integer:
            d.integer_range = [IntegerRange(from_value=int(lo if lo is not None else -(2**62)),
                                            to_value=int(hi if hi is not None else 2**62), step=0)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo if lo is not None else -1e300),
                                                         to_value=float(hi if hi is not None else 1e300), step=0.0)]
    return d


def _peer_list(entries: Sequence[str], what: str) -> list[tuple[str, str]]:
    out = []
    for e in entries:
        parts = e.split()
        if len(parts) != 2 or not parts[0].startswith("/"):
            raise LockstepError(f"{what}: entry {e!r}: expected 'TOPIC NODE', e.g. '/uuv/wrench uuv_plant'")
        out.append((parts[0], parts[1]))
    return out


# ---------------------------------------------------------------------------------------------------------
# the node base


class LockstepNode(Node):
    """Common parameters, raw lockstep inputs, peer-matched publishing and the wall-clock watchdog.

    A subclass passes its input topics, creates its publishers with :meth:`loop_publisher`, implements
    :meth:`on_input` (consume ``self.inbox`` and publish) and :meth:`waiting_for` (the topics it waits on
    now), and calls :meth:`finish` after its last step.
    """

    def __init__(
        self,
        name: str,
        *,
        inputs: Sequence[str],
        wait_for_publishers: Sequence[str] = (),
        context: Context | None = None,
        parameter_overrides: list[Parameter] | None = None,
        cli_args: list[str] | None = None,
    ) -> None:
        super().__init__(name, context=context, parameter_overrides=parameter_overrides, cli_args=cli_args,
                         automatically_declare_parameters_from_overrides=False)
        self.done: Future = Future()
        self.error: LockstepError | None = None
        #: How this node ended (a key of EXIT_CODES) and why; None while running.
        self.end_event: str | None = None
        self.end_reason: str = ""
        #: The latest /uuv/status announcement of every other node.
        self.reports: dict[str, dict[str, Any]] = {}
        #: Node-specific counts, announced with the end of the run (e.g. the plant's injected faults).
        self.counters: Counter[str] = Counter()
        self.is_owner = name == RUN_OWNER
        self._reported_stall: float | None = None
        self.dt_ns: int = self.required("dt_ns", Parameter.Type.INTEGER,
                                   describe("Step of the lockstep loop in ns (the scenario's sim.dt)",
                                            read_only=True, lo=1, integer=True))
        self.n_steps: int = self.required("n_steps", Parameter.Type.INTEGER,
                                     describe("Steps k = 0..n_steps-1 of the run (0: run until stopped)",
                                              read_only=True, lo=0, integer=True))
        self.step_timeout: float = self.param("step_timeout_s", 10.0, describe(
            "Wall-clock time an input of the current step may be missing before the run ends with an error",
            lo=0.01, hi=1e6))
        self.startup_timeout: float = self.param("startup_timeout_s", 60.0, describe(
            "Wall-clock time to wait for the peers to match and for the first input", lo=0.01, hi=1e6))
        self.executor_kind: str = self.param("executor", DEFAULT_EXECUTOR, describe(
            "Executor that spins this node when started as a process: 'events' "
            "(rclpy.experimental.EventsExecutor) or 'single' (SingleThreadedExecutor)", read_only=True))
        wait = self.param("wait_for_peers", True, describe(
            "Hold the first messages until the subscribers/publishers listed in wait_for_subscribers and "
            "wait_for_publishers are matched", read_only=True))
        subs = self.param("wait_for_subscribers", default_wait_for_subscribers(name), describe(
            "'TOPIC NODE' entries: subscriptions that must match this node's publishers before it publishes",
            read_only=True))
        pubs = list(wait_for_publishers)
        if pubs:
            pubs = self.param("wait_for_publishers", pubs, describe(
                "'TOPIC NODE' entries: publishers that must match this node's subscriptions before it starts",
                read_only=True))
        self.trace_file: str = self.param("trace_file", "", describe(
            "Write per-step receive/publish times and the CPU time to this CSV when the node ends "
            "(uuv_common.steptrace; for the benchmarks); empty: off", read_only=True))
        self.trace: StepTrace | None = StepTrace(name) if self.trace_file else None
        self._want_subs = _peer_list(subs, "wait_for_subscribers") if wait else []
        self._want_pubs = _peer_list(pubs, "wait_for_publishers") if wait else []
        self.inbox = StepInbox(inputs, dt_ns=self.dt_ns)
        self._publishers_by_topic: dict[str, Publisher] = {}
        self._subs_by_topic: dict[str, Subscription] = {}
        self._held: list[tuple[Publisher, bytes]] = []
        self._peers_ok = not (self._want_subs or self._want_pubs)
        self._created = time.monotonic()
        self._last_progress: float | None = None
        self.wall_start: float | None = None
        self.wall_end: float | None = None
        for topic in inputs:
            self._subs_by_topic[topic] = self.create_subscription(
                message_class(TOPIC_TYPES[topic]), topic, self._callback(topic), loop_qos(), raw=True)
        self._status_pub = self.create_publisher(message_class(STATUS_TYPE), STATUS, status_qos())
        self.create_subscription(message_class(STATUS_TYPE), STATUS, self._on_status, status_qos())
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._poll_timer = self.create_timer(0.005, self._poll_peers, clock=steady)
        self._watchdog = self.create_timer(0.1, self._check_timeout, clock=steady)
        self.add_post_set_parameters_callback(self._on_parameters_set)

    def _on_parameters_set(self, params: list[Parameter]) -> None:
        """Apply live changes of the timeouts (the only parameters that are not read-only; rclpy has
        already checked their ranges against the descriptors)."""
        for p in params:
            if p.name == "step_timeout_s":
                self.step_timeout = float(p.value)
            elif p.name == "startup_timeout_s":
                self.startup_timeout = float(p.value)

    # -- parameters
    def param(self, name: str, default: Any, descriptor: ParameterDescriptor) -> Any:
        return self.declare_parameter(name, default, descriptor).value

    def required(self, name: str, ptype: Parameter.Type, descriptor: ParameterDescriptor) -> Any:
        """A parameter without default: the params file must set it (no silent defaults for the model)."""
        value = self.declare_parameter(name, ptype, descriptor).value
        if value is None:
            raise LockstepError(
                f"{self.get_name()}: parameter '{name}' is not set ({descriptor.description}); pass it with "
                "--ros-args --params-file FILE (generate one with: python -m uuv_sim.ros_params SCENARIO)")
        return value

    # -- publishing
    def loop_publisher(self, topic: str) -> Publisher:
        pub = self.create_publisher(message_class(TOPIC_TYPES[topic]), topic, loop_qos())
        self._publishers_by_topic[topic] = pub
        return pub

    def publish(self, pub: Publisher, raw: bytes) -> None:
        """Publish now, or hold until the expected subscribers are matched (first messages only)."""
        if self.trace is not None:
            self.trace.pub(pub.topic_name, stamp_ns(raw) // self.dt_ns)
        if self._peers_ok:
            pub.publish(raw)
        else:
            self._held.append((pub, raw))

    def peers_report(self) -> list[str]:
        """What is not matched yet, one line per topic (empty when every expected peer is matched)."""
        problems = []
        for topic in sorted({t for t, _ in self._want_subs}):
            pub = self._publishers_by_topic.get(topic)
            want = sorted({n for t, n in self._want_subs if t == topic})
            if pub is None:
                raise LockstepError(f"{self.get_name()}: waits for subscribers of {topic} but does not publish it")
            infos = self.get_subscriptions_info_by_topic(pub.topic_name)
            problems += self._unmatched(topic, "subscriber", want, infos, pub.get_subscription_count())
        for topic in sorted({t for t, _ in self._want_pubs}):
            sub = self._subs_by_topic[topic]
            want = sorted({n for t, n in self._want_pubs if t == topic})
            infos = self.get_publishers_info_by_topic(sub.topic_name)
            problems += self._unmatched(topic, "publisher", want, infos, sub.get_publisher_count())
        return problems

    def _unmatched(self, topic: str, kind: str, want: list[str], infos: list[Any], matched: int) -> list[str]:
        """[] when every wanted peer is in the graph and every peer in the graph is matched, else one line."""
        infos = [i for i in infos if i.node_name != self.get_name()]
        seen = sorted({i.node_name for i in infos})
        absent = [n for n in want if n not in seen]
        if not absent and matched >= len(infos):
            return []
        return [(f"{topic}: waiting for {kind}(s) {', '.join(absent) or '-'} (in the graph: "
                f"{', '.join(seen) or 'none'}; matched {matched} of {len(infos)})")]

    def _poll_peers(self) -> None:
        if self.done.done():
            self._poll_timer.cancel()
            return
        if not self._peers_ok:
            problems = self.peers_report()
            if problems:
                if time.monotonic() - self._created > self.startup_timeout:
                    self.fail(f"peers did not match within startup_timeout_s = {self.startup_timeout:g} s: "
                              + "; ".join(problems))
                return
            self._peers_ok = True
            held, self._held = self._held, []
            for pub, raw in held:
                pub.publish(raw)
        self._poll_timer.cancel()
        self.on_peers_matched()

    def on_peers_matched(self) -> None:
        """Called once every expected peer is matched (the plant starts stepping here)."""

    # -- inputs
    def _callback(self, topic: str) -> Callable[[bytes], None]:
        def cb(raw: bytes) -> None:
            if self.done.done():
                return
            reason = self.inbox.offer(topic, stamp_ns(raw), raw)
            if reason is not None:
                self.get_logger().warning(
                    f"rejected {topic} stamped {stamp_ns(raw) * 1e-9:.9f} s ({reason}; expected step "
                    f"{self.inbox.step} at {self.inbox.t_ns() * 1e-9:.9f} s)", throttle_duration_sec=1.0)
                return
            if self.trace is not None:
                self.trace.recv(topic, stamp_ns(raw) // self.dt_ns)
            self.progress()
            try:
                self.on_input(topic)
            except UUVError as err:
                self.fail(str(err))
            if self.trace is not None:
                self.trace.handled(topic, stamp_ns(raw) // self.dt_ns)

        return cb

    def on_input(self, topic: str) -> None:
        """Consume the inbox after an accepted message on ``topic`` (publish, integrate, advance)."""
        raise NotImplementedError

    def waiting_for(self) -> list[str]:
        """The topics whose message of the expected step this node is waiting for now."""
        raise NotImplementedError

    def progress(self) -> None:
        now = time.monotonic()
        if self.wall_start is None:
            self.wall_start = now
        self._last_progress = now

    # -- watchdog and completion
    def _check_timeout(self) -> None:
        if self.done.done():
            self._watchdog.cancel()
            return
        if not self._peers_ok:
            return  # _poll_peers reports an unmatched peer
        now = time.monotonic()
        last, limit = ((self._last_progress, self.step_timeout) if self._last_progress is not None
                       else (self._created, self.startup_timeout))
        stalled = now - last
        if stalled <= limit:
            return
        missing = self.waiting_for()
        step = self.inbox.step
        what = ", ".join(f"{t} (published by {PUBLISHER_OF.get(t, '?')})" for t in missing) or "nothing?"
        which = "startup_timeout_s" if self._last_progress is None else "step_timeout_s"
        message = (f"no {what} for step {step} (t = {step * self.dt_ns * 1e-9:.9f} s) within {which} = {limit:g} s"
                   f" of wall-clock time; {self.inbox.rejection_report()}")
        if self._last_progress is None:
            self.fail(message)
        elif self.is_owner:
            if stalled > limit + REPORT_GRACE_S:  # the others' reports are in by now
                self.fail("; ".join([message, *self._diagnose(missing)]))
        else:
            if self._reported_stall != last:
                self._reported_stall = last
                self.get_logger().warning(f"stalled: {message}")
                self._announce("waiting", message, waiting_for=missing)
            if stalled > limit + OWNER_GRACE_S:
                self.fail(f"{message}; the run owner {RUN_OWNER} did not end the run within {OWNER_GRACE_S:g} s more")

    def _diagnose(self, missing: list[str]) -> list[str]:
        """Follow the ``waiting`` reports from the publishers of ``missing`` to the node that sent none."""
        out: list[str] = []
        seen = {self.get_name()}
        queue = list(dict.fromkeys(PUBLISHER_OF[t] for t in missing if t in PUBLISHER_OF))
        in_graph = set(self.get_node_names())
        while queue:
            node = queue.pop(0)
            if node in seen:
                continue
            seen.add(node)
            rep = self.reports.get(node)
            if rep is None or (rep.get("event") == "waiting" and int(rep.get("step", -9)) < self.inbox.step - 1):
                listed = ("it is still listed in the ROS graph, as a killed process is until its DDS lease "
                          "expires" if node in in_graph else "it is gone from the ROS graph")
                out.append(f"{node} sent no report: it is not running, was killed or hangs; {listed}")
                continue
            if rep.get("event") != "waiting":
                out.append(f"{node} has {rep.get('event')}: {rep.get('reason', '')}")
                continue
            topics = [str(t) for t in rep.get("waiting_for", [])]
            pubs = sorted({PUBLISHER_OF.get(t, "?") for t in topics})
            out.append(f"{node} waits for {', '.join(topics) or '?'} (published by {', '.join(pubs)}) of step "
                       f"{rep.get('step')}")
            queue.extend(pubs)
        return out

    def _announce(self, event: str, reason: str, *, waiting_for: Sequence[str] = (),
                  cause: dict[str, str] | None = None) -> None:
        """Publish this node's /uuv/status announcement (one JSON object).

        ``cause`` is the node and reason that ended the run when this node only passes the end on."""
        self.update_counters()
        if MEASURED_POSE in self.inbox.topics:  # the counts the offline runner reports too
            self.counters["rejected_out_of_step"] = self.inbox.rejected_by(MEASURED_POSE, OUT_OF_STEP)
            self.counters["rejected_no_fix"] = self.inbox.rejected_by(MEASURED_POSE, ("no-fix",))
        rejected: dict[str, dict[str, int]] = {}
        for (topic, why), n in sorted(self.inbox.rejected.items()):
            rejected.setdefault(topic, {})[why] = int(n)
        doc = {"node": self.get_name(), "event": event, "step": int(self.inbox.step),
               "t_ns": int(self.inbox.t_ns()), "reason": reason, "waiting_for": list(waiting_for),
               "rejected": rejected, "counters": {k: int(v) for k, v in sorted(self.counters.items())},
               "cause": cause or {"node": self.get_name(), "reason": reason}}
        msg = message_class(STATUS_TYPE)()
        msg.data = json.dumps(doc, sort_keys=True)
        self._status_pub.publish(msg)

    def update_counters(self) -> None:
        """Hook: bring :attr:`counters` up to date before an announcement (the plant's channel counts)."""

    def _on_status(self, msg: Any) -> None:
        doc = decode_status(msg.data)
        if doc is None:
            self.get_logger().warning(f"ignored a malformed {STATUS} message: {msg.data[:200]!r}")
            return
        node, event = doc["node"], doc["event"]
        if node == self.get_name():
            return
        self.reports[node] = doc
        if self.done.done() or event not in ("stopped", "failed"):
            return
        reason = str(doc.get("reason", ""))
        cause = doc.get("cause") if isinstance(doc.get("cause"), dict) else None
        cause = {"node": str((cause or {}).get("node", node)), "reason": str((cause or {}).get("reason", reason))}
        if self.is_owner:  # the owner ends the run the same way, for everybody
            self._end(event, f"{node}: {reason}", error=event == "failed", cause=cause)
        else:
            self._end("ended", f"the run was ended by {node} ({event}): {reason}", error=False, cause=cause)

    def _end(self, event: str, reason: str, *, error: bool, cause: dict[str, str] | None = None) -> None:
        if self.done.done():
            return
        self.end_event, self.end_reason = event, reason
        if error:
            self.error = LockstepError(f"{self.get_name()}: {reason}")
            self.get_logger().error(reason)
        elif reason:
            self.get_logger().warning(f"{event}: {reason}")
        self.wall_end = time.monotonic()
        self._announce(event, reason, cause=cause)
        if self.trace is not None and (problem := self.trace.finish(self.inbox.step, self.trace_file)):
            self.get_logger().warning(problem)
        self.done.set_result(event == "completed")

    def fail(self, message: str) -> None:
        """End the run with an error (exit code 1); the others end too."""
        self._end("failed", message, error=True)

    def stop(self, message: str) -> None:
        """End the run because a runtime guard fired (exit code 3): a clean end of a failed run."""
        self._end("stopped", message, error=False)

    def finish(self) -> None:
        """The last step is done."""
        self._end("completed", "", error=False)

    def wait_for_acks(self, timeout_s: float = 5.0) -> bool:
        """Block until every published message is acknowledged by every matched reader (call after spinning),
        for at most ``timeout_s`` in all (a reader that was killed never acknowledges)."""
        from rclpy.duration import Duration

        ok = True
        deadline = time.monotonic() + timeout_s
        for pub in [*self._publishers_by_topic.values(), self._status_pub]:
            left = max(deadline - time.monotonic(), 0.0)
            ok = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and ok
        return ok

    def summary(self) -> str:
        """One line: steps done, sim time, wall time, real-time factor, rejected messages."""
        steps = self.inbox.step
        sim = steps * self.dt_ns * 1e-9
        wall = (self.wall_end or time.monotonic()) - (self.wall_start or time.monotonic())
        rtf = sim / wall if wall > 0 else float("nan")
        counters = "".join(f"; {k} {v}" for k, v in sorted(self.counters.items()) if v)
        return (f"{steps} steps, {sim:.3f} s of sim time in {wall:.3f} s of wall-clock time: real-time factor "
                f"{rtf:.2f}; {self.inbox.rejection_report()}{counters}")

    @property
    def dt(self) -> float:
        """The step in seconds as the offline runner has it (dt_ns / 1e9 is the double nearest to sim.dt)."""
        return int(self.dt_ns) / 1e9

    def is_last(self, step: int) -> bool:
        return bool(self.n_steps > 0 and step >= self.n_steps - 1)

    def vector(self, name: str, n: int, text: str, *, lo: float | None = None, hi: float | None = None,
               read_only: bool = True) -> NDArray[np.float64]:
        """A required float64 array parameter of length ``n`` (every element within [lo, hi])."""
        value = self.required(name, Parameter.Type.DOUBLE_ARRAY, describe(text, read_only=read_only))
        arr = np.array(value, dtype=np.float64)
        if arr.shape != (n,):
            raise LockstepError(f"{self.get_name()}: parameter '{name}' has {arr.size} values, expected {n} ({text})")
        if not np.all(np.isfinite(arr)):
            raise LockstepError(f"{self.get_name()}: parameter '{name}' = {list(arr)}: expected finite values")
        if (lo is not None and np.any(arr < lo)) or (hi is not None and np.any(arr > hi)):
            raise LockstepError(f"{self.get_name()}: parameter '{name}' = {list(arr)}: expected values in "
                                f"[{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]")
        return arr

    def scalar(self, name: str, text: str, *, lo: float | None = None, hi: float | None = None,
               read_only: bool = True) -> float:
        """A required float64 parameter (range checked by rclpy through the descriptor; finite)."""
        value = float(self.required(name, Parameter.Type.DOUBLE, describe(text, read_only=read_only, lo=lo, hi=hi)))
        if not np.isfinite(value):
            raise LockstepError(f"{self.get_name()}: parameter '{name}' = {value!r}: expected a finite number")
        return value

    def vehicle(self, which: str) -> VehicleParams:
        """The 16 coefficients of eq. (4) from parameters ``vehicle.<name>`` (all read-only)."""
        values = {}
        for name in COEFFICIENT_NAMES:
            positive = name in PERTURBED_NAMES
            values[name] = self.required(f"vehicle.{name}", Parameter.Type.DOUBLE, describe(
                f"{which} coefficient {name} of eq. (4) (SI units)", read_only=True,
                lo=0.0 if positive else -1e6, hi=1e6))
        try:
            return VehicleParams(**values)
        except ValueError as err:
            raise LockstepError(f"{self.get_name()}: {err}") from err


# ---------------------------------------------------------------------------------------------------------
# executors and main()


def make_executor(kind: str, context: Context | None = None) -> Any:
    """'events' -> rclpy.experimental.EventsExecutor, 'single' -> SingleThreadedExecutor."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    if kind == "single":
        return SingleThreadedExecutor(context=context)
    raise LockstepError(f"executor {kind!r}: expected 'events' or 'single'")


def spin_until_done(executor: Any, done: Future, context: Context) -> None:
    """Spin until ``done`` completes or the context shuts down (SIGINT, SIGTERM).

    In slices of 0.5 s: rclpy 7.1's EventsExecutor never returns from ``spin_until_future_complete``
    without a timeout (it busy-waits and ignores SIGINT).
    """
    while not done.done() and context.ok():
        executor.spin_until_future_complete(done, timeout_sec=0.5)


def run(factory: Callable[..., LockstepNode], args: list[str] | None = None) -> int:
    """Start a lockstep node as a process; return its exit code (see EXIT_CODES: 0 completed or ended by
    another node, 1 failed, 2 parameters rejected, 3 stopped by a runtime guard, 130 interrupted)."""
    try:
        rclpy.init(args=args)
    except RuntimeError as err:  # rclpy's RCLError: e.g. a params file that does not parse (with its line)
        print(f"error: cannot start: {err}", file=sys.stderr)
        return EXIT_CONFIG
    node: LockstepNode | None = None
    code = 0
    try:
        try:
            node = factory()
        except (UUVError, ParameterException) as err:  # ours, or rclpy's range / type check of a parameter
            print(f"error: parameters rejected: {err}", file=sys.stderr)
            return EXIT_CONFIG
        executor = make_executor(node.executor_kind)
        executor.add_node(node)
        spin_until_done(executor, node.done, node.context)
        if not node.done.done():
            code = EXIT_INTERRUPTED
            print(f"{node.get_name()}: interrupted: {node.summary()}", file=sys.stderr)
        else:
            code = EXIT_CODES.get(node.end_event or "failed", 1)
            node.wait_for_acks(timeout_s=3.0)  # the recorder gets everything, the end announcement included
            if node.error is not None:
                print(f"{node.get_name()}: error: {node.error}", file=sys.stderr)
            elif node.end_event != "completed":
                print(f"{node.get_name()}: {node.end_event}: {node.end_reason}", file=sys.stderr)
            node.get_logger().info(node.summary())
    except (KeyboardInterrupt, ExternalShutdownException):
        code = EXIT_INTERRUPTED
        if node is not None:
            print(f"{node.get_name()}: interrupted: {node.summary()}", file=sys.stderr)
    except UUVError as err:
        print(f"error: {err}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.try_shutdown()
    return code


def overrides(values: Mapping[str, Any]) -> list[Parameter]:
    """Parameter overrides from a flat mapping (for nodes built in-process, e.g. in tests)."""
    return [Parameter(k, value=v) for k, v in values.items()]
