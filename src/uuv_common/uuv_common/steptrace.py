"""Opt-in per-step timing of a graph process, and its analysis (for the benchmarks; no rclpy).

A :class:`StepTrace` notes when each input message of each step was taken and when each output message
was published, on ``CLOCK_MONOTONIC`` (one clock for all processes of a machine, so a publish in one
process and the receipt in another can be subtracted), and the process CPU time (user + system) from the
first step to the end of the run. The nodes keep one when their ``trace_file`` parameter is set and write
it when they end (``scripts/run.sh --trace``); :func:`breakdown` turns the files of all nodes into the
per-hop latency breakdown of docs/performance.md (``python -m bench.measure graph --trace``). Cost when
on: a clock read, a stamp parse and a list append per event, about 1 us (about 25 us per step over the five
processes); when off the nodes do not create one.

File format (CSV, one row per event): ``node,event,topic,step,t_ns`` with event ``recv`` (an input of step
``step`` accepted: its callback starts), ``handled`` (that callback returned), ``pub`` (an output of step
``step`` handed to rclpy), ``cpu_start`` / ``cpu_end`` (``t_ns`` is then the process CPU time in ns, ``step``
the step reached) and ``peak_rss_kib`` (``t_ns`` is then the process's peak resident set size in KiB).
"""

from __future__ import annotations

import csv
import resource
import time
from dataclasses import dataclass, field
from pathlib import Path

from uuv_common.ros_conversions import INJECTION, MEASURED_POSE, WRENCH

__all__ = ["TRACE_COLUMNS", "StepTrace", "read_trace"]

TRACE_COLUMNS = ("node", "event", "topic", "step", "t_ns")


def _cpu_ns() -> int:
    return time.process_time_ns()  # user + system time of every thread of the process


@dataclass
class StepTrace:
    """Events of one node, in the order they happened."""

    node: str
    events: list[tuple[str, str, int, int]] = field(default_factory=list)
    _started: bool = False
    _ended: bool = False

    def recv(self, topic: str, step: int) -> None:
        if not self._started:
            self._started = True
            self.events.append(("cpu_start", "", step, _cpu_ns()))
        self.events.append(("recv", topic, step, time.monotonic_ns()))

    def handled(self, topic: str, step: int) -> None:
        self.events.append(("handled", topic, step, time.monotonic_ns()))

    def pub(self, topic: str, step: int) -> None:
        self.events.append(("pub", topic, step, time.monotonic_ns()))

    def end(self, step: int) -> None:
        if not self._ended:
            self._ended = True
            self.events.append(("cpu_end", "", step, _cpu_ns()))
            self.events.append(("peak_rss_kib", "", step, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss))

    def finish(self, step: int, path: str | Path) -> str:
        """:meth:`end` and :meth:`write`; returns "" or why the file could not be written (tracing is a
        benchmark aid: it never fails a run)."""
        self.end(step)
        try:
            self.write(path)
        except OSError as err:
            return f"cannot write trace_file {str(path)!r}: {err}"
        return ""

    def write(self, path: str | Path) -> Path:
        """Write the CSV (through a temporary file, renamed into place: never half-written)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        with tmp.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(TRACE_COLUMNS)
            w.writerows((self.node, *e) for e in self.events)
        tmp.replace(path)
        return path


def read_trace(path: str | Path) -> list[tuple[str, str, str, int, int]]:
    """The rows of a trace file as (node, event, topic, step, t_ns); a malformed one is a ValueError naming
    the file and the line."""
    path = Path(path)
    with path.open(newline="") as fh:
        rows = csv.reader(fh)
        header = tuple(next(rows, ()))
        if header != TRACE_COLUMNS:
            raise ValueError(f"{path}: header {header}: expected {TRACE_COLUMNS}")
        out = []
        for line, row in enumerate(rows, start=2):
            try:
                n, e, t, s, ns = row
                out.append((n, e, t, int(s), int(ns)))
            except ValueError as err:
                raise ValueError(f"{path}:{line}: {row!r}: expected {', '.join(TRACE_COLUMNS)} with integer "
                                 f"step and t_ns ({err})") from None
        return out


# ---------------------------------------------------------------------------------------------------------
# analysis: the per-hop breakdown of one lockstep step

#: The critical path of step k -> k+1 in the lockstep graph (design section 4), as (label, start, end) with
#: start/end = (node, event, topic, step offset); "last" = the controller's last input of the step.
_PLANT, _OBS, _CTRL = "uuv_plant", "uuv_observer", "uuv_controller"
_POSE, _INJ, _WRENCH = MEASURED_POSE, INJECTION, WRENCH
CRITICAL_PATH: tuple[tuple[str, tuple[str, str, str, int], tuple[str, str, str, int]], ...] = (
    ("pose hop, plant -> observer", (_PLANT, "pub", _POSE, 0), (_OBS, "recv", _POSE, 0)),
    ("observer: pose in -> estimate and injection out", (_OBS, "recv", _POSE, 0), (_OBS, "pub", _INJ, 0)),
    ("hop to the controller (its last input in)", (_OBS, "pub", _INJ, 0), (_CTRL, "recv", "last", 0)),
    ("controller: last input in -> wrench out", (_CTRL, "recv", "last", 0), (_CTRL, "pub", _WRENCH, 0)),
    ("wrench hop, controller -> plant", (_CTRL, "pub", _WRENCH, 0), (_PLANT, "recv", _WRENCH, 0)),
    ("plant: wrench in -> RK4 -> next pose out", (_PLANT, "recv", _WRENCH, 0), (_PLANT, "pub", _POSE, 1)),
)


def _stats_us(values_ns: list[int]) -> dict[str, float]:
    import numpy as np

    a = np.asarray(values_ns, dtype=np.float64) * 1e-3
    return {"n": int(a.size), "mean_us": round(float(a.mean()), 1), "median_us": round(float(np.median(a)), 1),
            "p90_us": round(float(np.percentile(a, 90)), 1)}


def breakdown(rows: list[tuple[str, str, str, int, int]], *, warmup: int = 100) -> dict[str, object]:
    """The per-hop latency breakdown of the traced steps (steps below ``warmup`` are left out).

    Returns ``critical_path`` (each segment of :data:`CRITICAL_PATH`: mean, median, p90 in us; the means add
    up to the mean step period), ``step_period`` (plant pose out k -> k+1), ``hops`` (every publish ->
    receipt pair of the same topic and step, per subscriber), ``callbacks`` (each node's time inside its
    callback per input topic), ``cpu_us_per_step`` and ``peak_rss_mib`` per node."""
    at: dict[tuple[str, str, str, int], int] = {}
    last_in: dict[int, int] = {}
    cpu: dict[str, dict[str, tuple[int, int]]] = {}
    for node, event, topic, step, t in rows:
        if event in ("cpu_start", "cpu_end", "peak_rss_kib"):
            cpu.setdefault(node, {})[event] = (step, t)
            continue
        at.setdefault((node, event, topic, step), t)
        if node == _CTRL and event == "recv":
            last_in[step] = max(last_in.get(step, t), t)
    for step, t in last_in.items():
        at[(_CTRL, "recv", "last", step)] = t
    steps = sorted({s for (n, e, tp, s) in at if n == _PLANT and e == "pub" and tp == _POSE and s >= warmup})
    segments: dict[str, list[int]] = {label: [] for label, _, _ in CRITICAL_PATH}
    period: list[int] = []
    for k in steps:
        keys = [((a[0], a[1], a[2], k + a[3]), (b[0], b[1], b[2], k + b[3])) for _, a, b in CRITICAL_PATH]
        if not all(a in at and b in at for a, b in keys):
            continue
        for (label, _, _), (a, b) in zip(CRITICAL_PATH, keys, strict=True):
            segments[label].append(at[b] - at[a])
        period.append(at[(_PLANT, "pub", _POSE, k + 1)] - at[(_PLANT, "pub", _POSE, k)])
    pubs = {(tp, s): (n, t) for (n, e, tp, s), t in at.items() if e == "pub" and s >= warmup}
    hops: dict[str, list[int]] = {}
    callbacks: dict[str, list[int]] = {}
    for (n, e, tp, s), t in at.items():
        if s < warmup or tp == "last":
            continue
        if e == "recv" and (tp, s) in pubs:
            src, t0 = pubs[(tp, s)]
            hops.setdefault(f"{tp}: {src} -> {n}", []).append(t - t0)
        elif e == "handled" and (n, "recv", tp, s) in at:
            callbacks.setdefault(f"{n} on {tp}", []).append(t - at[(n, "recv", tp, s)])
    cpu_per_step = {}
    for node, ends in sorted(cpu.items()):
        if "cpu_start" in ends and "cpu_end" in ends:
            (s0, c0), (s1, c1) = ends["cpu_start"], ends["cpu_end"]
            if s1 > s0:
                cpu_per_step[node] = round((c1 - c0) / (s1 - s0) * 1e-3, 1)
    peak_rss = {node: round(ends["peak_rss_kib"][1] / 1024.0, 1) for node, ends in sorted(cpu.items())
                if "peak_rss_kib" in ends}
    return {
        "steps": len(period),
        "step_period": _stats_us(period) if period else {},
        "critical_path": {label: _stats_us(v) for label, v in segments.items() if v},
        "hops": {k: _stats_us(v) for k, v in sorted(hops.items())},
        "callbacks": {k: _stats_us(v) for k, v in sorted(callbacks.items())},
        "cpu_us_per_step": cpu_per_step,
        "peak_rss_mib": peak_rss,
    }
