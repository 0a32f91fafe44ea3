"""Many independent runs advanced in one array step: the cores of :func:`uuv_sim.simulate.simulate` with a batch axis.

:func:`simulate_batch` takes B resolved scenarios (:class:`~uuv_sim.setup_run.RunSetup`) that share the
reference, the step, the duration and the integrators, and differ in anything else the cores take as a
parameter: the perturbation draw (true vehicle), the current, the initial state, the pitch guard, the
observer and controller gains. Their parameters are stacked along a leading batch axis (a field that is
the same for every run stays as it is) and the SAME core functions as the single run advance all B runs
at once: every model term, law and integrator broadcasts over leading axes (``x[..., i]``), so there is
one definition of each. Per run, the numbers are bit-identical to running that scenario alone with
:func:`~uuv_sim.simulate.simulate` (test/uuv_sim/test_batch.py checks every recorded array).

A run that stops - the divergence guard (``guards``), a non-finite command, or a plant state that leaves the
model's domain (non-finite, or the pitch guard) - is recorded with the same stop reason and the same last
step as :func:`~uuv_sim.simulate.simulate` and dropped from the arrays; the others go on. Faults in
the measurement channel (``faults``) are not batched: such scenarios run with ``simulate()``.

What is kept per step is up to a recorder: :class:`FullRecorder` keeps every run's whole
:class:`~uuv_sim.record.RunRecord` (tests, small batches), :class:`MetricsAccumulator` keeps only what the
metrics need - the steady-state statistics of every quantity of :mod:`uuv_sim.metrics`, accumulated
online, and a decimated min/max envelope per group of runs - so 1000 runs x 100k steps fit in memory.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields, is_dataclass
from typing import Any, ClassVar, Protocol

import numpy as np
from numpy.typing import NDArray

from uuv_common.errors import UUVError
from uuv_controller import controller as ctl
from uuv_observer import observer as obs
from uuv_plant import plant
from uuv_reference.reference import reference_state
from uuv_reference.trajectory import Trajectory
from uuv_sim.metrics import QUANTITIES, PaperCase, assemble_metrics, error_series
from uuv_sim.record import RunRecord
from uuv_sim.setup_run import RunSetup, divergence_guard_of, faults_of
from uuv_sim.simulate import SimResult, carried, measured

__all__ = [
    "BatchError",
    "BatchResult",
    "BatchStep",
    "FullRecorder",
    "MetricsAccumulator",
    "Recorder",
    "reference_table",
    "simulate_batch",
    "stack_params",
]

Array = NDArray[np.float64]


class BatchError(UUVError):
    """The scenarios of a batch cannot share one array step (different reference, step, duration, integrator)."""


# --------------------------------------------------------------------------------------------------------
# stacking parameters along the batch axis


def _same(values: Sequence[Any]) -> bool:
    """True if every value has the same type and the same bytes (so 0.0 and -0.0 differ, as they may)."""
    first = values[0]
    if isinstance(first, np.ndarray):
        return all(isinstance(v, np.ndarray) and v.shape == first.shape and v.dtype == first.dtype
                   and v.tobytes() == first.tobytes() for v in values[1:])
    if isinstance(first, float | int | np.floating | np.integer):
        b = np.float64(first).tobytes()
        return all(type(v) is type(first) and np.float64(v).tobytes() == b for v in values[1:])
    return all(v == first for v in values[1:])


def stack_params(objs: Sequence[Any]) -> Any:
    """One parameter object for B runs: a field equal in every run is kept as it is, others get a batch axis.

    Works on the cores' frozen dataclasses, recursively (``PlantParams.vehicle``): a float that differs
    becomes a (B,) array, an array of shape S becomes (B, *S). The cores broadcast either form.
    """
    return _stack(objs)[0]


def _stack(objs: Sequence[Any]) -> tuple[Any, Any]:
    """:func:`stack_params` and which leaves got a batch axis (a tree of bools, dicts for dataclasses)."""
    first = objs[0]
    if is_dataclass(first) and not isinstance(first, type):
        parts = {f.name: _stack([getattr(o, f.name) for o in objs]) for f in fields(first) if f.init}
        return type(first)(**{k: v for k, (v, _) in parts.items()}), {k: m for k, (_, m) in parts.items()}
    if _same(objs):
        return first, False
    if isinstance(first, np.ndarray | float | int | np.floating | np.integer):
        return np.stack([np.asarray(o, dtype=np.float64) for o in objs]), True
    raise BatchError(f"cannot stack differing values of type {type(first).__name__} along the batch axis")


def _take(p: Any, batched: Any, keep: NDArray[np.bool_]) -> Any:
    """The rows ``keep`` of stacked parameters ``p`` (``batched`` from :func:`_stack`): the runs still going.

    Indexing instead of restacking from the scenarios keeps a stop O(B) (restacking compares every field of
    every remaining run); a field that became equal in every remaining run keeps its batch axis, which the
    cores' elementwise arithmetic cannot tell from the shared value."""
    if isinstance(batched, dict):
        return type(p)(**{k: _take(getattr(p, k), m, keep) for k, m in batched.items()})
    return p[keep] if batched else p


@functools.lru_cache(maxsize=4)
def reference_table(trajectory: Trajectory, dt_ns: int, n: int) -> tuple[Array, Array]:
    """The (n, 8) reference r_k of steps k = 0..n-1, exactly as :func:`~uuv_sim.simulate.simulate` computes it,
    and the (n, 4) quaternions its messages carry.

    The reference does not depend on the state, so one table serves every run of a batch (and, cached
    per process, every batch of a campaign)."""
    table = np.empty((n, 8))
    quats = np.empty((n, 4))
    for k in range(n):
        ref = reference_state(trajectory, k * dt_ns * 1e-9).as_array()
        ref[:5], quats[k] = carried(ref[:5])
        table[k] = ref
    table.setflags(write=False)
    quats.setflags(write=False)
    return table, quats


# --------------------------------------------------------------------------------------------------------
# recorders


@dataclass(frozen=True)
class BatchStep:
    """What the topics carry at step k for the runs still going (arrays (R, w); ``ref`` (8,) is shared).

    ``rows[j]`` is the index in the batch of the run whose values are row j (runs that stopped are gone).
    ``q_eta`` (R, 4) and ``q_ref`` (4,) are the quaternions the pose (and ground truth) and the reference
    messages carry (see :class:`~uuv_sim.record.RunRecord`).
    """

    k: int
    t_ns: int
    eta: Array
    nu_true: Array
    ref: Array
    eta_hat: Array
    nu_hat: Array
    f: Array
    tau: Array
    rows: NDArray[np.intp]
    q_eta: Array
    q_ref: Array


class Recorder(Protocol):
    """Receives every step of a batch; :func:`simulate_batch` calls ``start`` once, then ``record`` per step."""

    def start(self, batch: int, n_steps: int, dt_ns: int) -> None: ...

    def record(self, step: BatchStep) -> None: ...


class FullRecorder:
    """Keeps the whole :class:`~uuv_sim.record.RunRecord` of every run (memory: B x N x 53 floats)."""

    _WIDTHS: ClassVar[dict[str, int]] = {
        "eta": 5, "eta_true": 5, "nu_true": 5, "ref": 8, "eta_hat": 5, "nu_hat": 5, "f": 5, "tau": 3,
        "q_eta": 4, "q_true": 4, "q_ref": 4,
    }

    def __init__(self) -> None:
        self.arrays: dict[str, Array] = {}
        self.t_ns: NDArray[np.int64] = np.zeros(0, dtype=np.int64)

    def start(self, batch: int, n_steps: int, dt_ns: int) -> None:
        self.arrays = {k: np.full((batch, n_steps, w), np.nan) for k, w in self._WIDTHS.items()}
        self.t_ns = np.zeros(n_steps, dtype=np.int64)

    def record(self, s: BatchStep) -> None:
        a, k, r = self.arrays, s.k, s.rows
        self.t_ns[k] = s.t_ns
        a["eta"][r, k] = s.eta
        a["eta_true"][r, k] = s.eta  # ground truth carries the same quaternion-encoded attitude
        a["nu_true"][r, k] = s.nu_true
        a["ref"][r, k] = s.ref
        a["eta_hat"][r, k] = s.eta_hat
        a["nu_hat"][r, k] = s.nu_hat
        a["f"][r, k] = s.f
        a["tau"][r, k] = s.tau
        a["q_eta"][r, k] = s.q_eta
        a["q_true"][r, k] = s.q_eta
        a["q_ref"][r, k] = s.q_ref

    def records(self, steps: NDArray[np.int64]) -> list[RunRecord]:
        """Run i's record: its first ``steps[i]`` steps (a stopped run keeps the step that stopped it)."""
        out = []
        for i, n in enumerate(steps):
            n = int(n)
            out.append(RunRecord(t_ns=self.t_ns[:n].copy(), **{k: v[i, :n].copy() for k, v in self.arrays.items()}))
        return out


#: The quantities whose envelope (min/max over the runs of a group, vs time) a :class:`MetricsAccumulator`
#: keeps, besides every metrics quantity: the position itself, for the trajectory envelope.
ENVELOPE_EXTRA: tuple[str, ...] = ("x", "y", "z")


class MetricsAccumulator:
    """Steady-state statistics of every :data:`~uuv_sim.metrics.QUANTITIES` entry, accumulated online, and
    a decimated envelope; memory O(B x quantities), independent of the number of steps.

    Per run and quantity it keeps the window's sample count, sum of squares, min, max and max-abs over the
    finite samples - the statistics :func:`~uuv_sim.metrics.compute_metrics` takes over the whole record,
    with the same error definitions (:func:`~uuv_sim.metrics.error_series` is applied to the batch axis).
    max-abs, min, max and the sample count are exact; the RMS sums the squares in step order instead of
    numpy's pairwise order, so it agrees to rounding (relative 1e-12).

    ``groups[i]`` labels run i (e.g. its paper case); every ``envelope_every`` steps the min and the max
    over the active runs of each group are kept for every quantity and for x, y, z.
    """

    def __init__(
        self,
        *,
        window: tuple[float, float | None],
        groups: Sequence[str] | None = None,
        envelope_every: int = 100,
    ) -> None:
        self.window = (float(window[0]), None if window[1] is None else float(window[1]))
        self.names = tuple(QUANTITIES)
        self.env_names = (*self.names, *ENVELOPE_EXTRA)
        self.group_labels = list(groups) if groups is not None else None
        self.envelope_every = max(1, int(envelope_every))

    def start(self, batch: int, n_steps: int, dt_ns: int) -> None:
        q = len(self.names)
        self.dt_ns = dt_ns
        self.n_steps = n_steps
        self.start_ns = round(self.window[0] * 1e9)
        self.end_ns = None if self.window[1] is None else round(self.window[1] * 1e9)
        self.count = np.zeros((q, batch), dtype=np.int64)
        self.sum_sq = np.zeros((q, batch))
        self.min = np.full((q, batch), np.inf)
        self.max = np.full((q, batch), -np.inf)
        self.max_abs = np.full((q, batch), -np.inf)
        self.window_steps = np.zeros(batch, dtype=np.int64)
        self.min_pitch = np.full(batch, np.inf)
        self.max_abs_tau = np.full((batch, 3), -np.inf)
        labels = self.group_labels if self.group_labels is not None else ["all"] * batch
        if len(labels) != batch:
            raise BatchError(f"MetricsAccumulator: {len(labels)} group labels for a batch of {batch}")
        self.groups = sorted(set(labels))
        self.group_masks = {g: np.array([lab == g for lab in labels]) for g in self.groups}
        n_env = (n_steps - 1) // self.envelope_every + 1
        self.env_t_ns = np.arange(n_env, dtype=np.int64) * self.envelope_every * dt_ns
        shape = (n_env, len(self.env_names))
        self.env_min = {g: np.full(shape, np.nan) for g in self.groups}
        self.env_max = {g: np.full(shape, np.nan) for g in self.groups}

    def record(self, s: BatchStep) -> None:
        in_window = s.t_ns >= self.start_ns and (self.end_ns is None or s.t_ns <= self.end_ns)
        on_envelope = s.k % self.envelope_every == 0
        r: slice | NDArray[np.intp] = slice(None) if len(s.rows) == len(self.min_pitch) else s.rows
        self.min_pitch[r] = np.fmin(self.min_pitch[r], s.eta[:, 3])
        if not (in_window or on_envelope):
            return
        b = s.eta.shape[0]
        rec = RunRecord(t_ns=np.full(b, s.t_ns), eta=s.eta, eta_true=s.eta, nu_true=s.nu_true,
                        ref=np.broadcast_to(s.ref, (b, 8)), eta_hat=s.eta_hat, nu_hat=s.nu_hat, f=s.f, tau=s.tau)
        series = error_series(rec)  # each quantity over the batch axis
        vals = np.stack([series[n] for n in self.names])  # (Q, R)
        if in_window:
            ok = np.isfinite(vals)
            self.window_steps[r] += 1
            self.count[:, r] += ok
            self.sum_sq[:, r] += np.where(ok, vals * vals, 0.0)
            self.min[:, r] = np.fmin(self.min[:, r], np.where(ok, vals, np.inf))
            self.max[:, r] = np.fmax(self.max[:, r], np.where(ok, vals, -np.inf))
            self.max_abs[:, r] = np.fmax(self.max_abs[:, r], np.where(ok, np.abs(vals), -np.inf))
            self.max_abs_tau[r] = np.fmax(self.max_abs_tau[r], np.abs(s.tau))  # NaN (no wrench) is ignored
        if on_envelope:
            j = s.k // self.envelope_every
            env = np.concatenate([vals, s.eta[:, :3].T], axis=0)  # (Q + 3, R)
            env = np.where(np.isfinite(env), env, np.nan)
            for g, m in self.group_masks.items():
                cols = env[:, m[s.rows]]
                if cols.shape[1]:
                    self.env_min[g][j] = np.nanmin(cols, axis=1) if np.isnan(cols).any() else np.min(cols, axis=1)
                    self.env_max[g][j] = np.nanmax(cols, axis=1) if np.isnan(cols).any() else np.max(cols, axis=1)

    def stats(self, i: int) -> dict[str, dict[str, Any]]:
        """Run i's window statistics in the form of :func:`~uuv_sim.metrics.compute_metrics`'s."""
        out: dict[str, dict[str, Any]] = {}
        for q, name in enumerate(self.names):
            n = int(self.count[q, i])
            if n == 0:
                out[name] = {"samples": 0, "max_abs": None, "rms": None, "min": None, "max": None}
                continue
            out[name] = {
                "samples": n,
                "max_abs": _num(self.max_abs[q, i]),
                "rms": _num(np.sqrt(self.sum_sq[q, i] / n)),
                "min": _num(self.min[q, i]),
                "max": _num(self.max[q, i]),
            }
        return out

    def metrics(
        self, i: int, *, steps: int, paper_case: PaperCase, completed: bool, stop_reason: str
    ) -> dict[str, Any]:
        """Run i's metrics document, as :func:`~uuv_sim.metrics.compute_metrics` would write it."""
        dt = self.dt_ns / 1e9
        t_end = (steps - 1) * self.dt_ns / 1e9 if steps else None
        start = self.window[0]
        end = self.window[1] if self.window[1] is not None else (t_end if t_end is not None else start)
        return assemble_metrics(
            self.stats(i), paper_case=paper_case, steps=steps, t_start=0.0 if steps else None, t_end=t_end,
            dt=dt if steps > 1 else 0.0, window=(start, end), window_steps=int(self.window_steps[i]),
            completed=completed, stop_reason=stop_reason,
        )


def _num(x: Any) -> float | None:
    v = float(x)
    return v if np.isfinite(v) else None


# --------------------------------------------------------------------------------------------------------
# the batched loop


class _DivergenceGuards:
    """The divergence detector of every run (:class:`uuv_controller.controller.DivergenceGuard`, None if off).

    The decision and its message are the guard's own ``check``; a vectorized prefilter with a 0.1% margin
    only spares calling it for the runs whose position error is clearly inside the threshold. Returns the
    stopped rows (indices into the arrays given) with their reasons."""

    def __init__(self, guards: Sequence[ctl.DivergenceGuard | None]) -> None:
        self.guards = list(guards)
        on = [g for g in guards if g is not None]
        self.any = bool(on)
        self.grace = min((g.grace_s for g in on), default=np.inf)
        self.thr2 = np.array([(0.999 * g.max_error) ** 2 if g is not None else np.inf for g in guards])

    def take(self, keep: NDArray[np.bool_]) -> _DivergenceGuards:
        """The guards of the rows ``keep`` (the runs still going)."""
        return _DivergenceGuards([g for g, k in zip(self.guards, keep, strict=True) if k])

    def stopped(self, eta: Array, ref: Array, t: float) -> dict[int, str]:
        if not self.any or t < self.grace:
            return {}
        d = eta[:, :3] - ref[:3]
        err2 = np.sum(d * d, axis=-1)
        out = {}
        for i in np.flatnonzero(~(err2 <= self.thr2)):  # NaN is a candidate too
            g = self.guards[i]
            why = g.check(eta[i], ref, t) if g is not None else ""
            if why:
                out[int(i)] = why
        return out


@dataclass
class BatchResult:
    """Per run: whether it completed, why it stopped ("" if it did not), and how many steps it recorded."""

    completed: NDArray[np.bool_]
    stop_reasons: list[str]
    steps: NDArray[np.int64]
    recorder: Recorder | None

    def __len__(self) -> int:
        return len(self.stop_reasons)

    def sim_results(self) -> list[SimResult]:
        """Each run as the :class:`~uuv_sim.simulate.SimResult` ``simulate`` returns (needs a FullRecorder)."""
        if not isinstance(self.recorder, FullRecorder):
            raise BatchError("sim_results() needs the batch to have been run with a FullRecorder")
        records = self.recorder.records(self.steps)
        return [SimResult(record=r, completed=bool(c), stop_reason=s)
                for r, c, s in zip(records, self.completed, self.stop_reasons, strict=True)]


def _check_compatible(setups: Sequence[RunSetup]) -> None:
    for i, s in enumerate(setups):
        if faults_of(s.scenario) is not None:
            raise BatchError(f"batch run {i} ({s.scenario.name}): measurement faults are not batched; "
                             "run this scenario with simulate()")
    first = setups[0]
    sim0 = first.scenario.sim
    for i, s in enumerate(setups[1:], start=1):
        sim = s.scenario.sim
        checks = {
            "dt_ns": (s.dt_ns, first.dt_ns),
            "n_steps": (s.n_steps, first.n_steps),
            "sim.integrator": (sim.integrator, sim0.integrator),
            "sim.substeps": (sim.substeps, sim0.substeps),
            "sim.observer_integrator": (sim.observer_integrator, sim0.observer_integrator),
            "sim.observer_substeps": (sim.observer_substeps, sim0.observer_substeps),
            "reference": (s.trajectory, first.trajectory),
        }
        for what, (a, b) in checks.items():
            if a != b:
                raise BatchError(f"batch run {i} ({s.scenario.name}): {what} {a!r} differs from run 0's {b!r}; "
                                 "the runs of a batch share reference, step, duration and integrators")


def simulate_batch(
    setups: Sequence[RunSetup],
    *,
    n_steps: int | None = None,
    recorder: Recorder | None = None,
    progress: Callable[[int], None] | None = None,
) -> BatchResult:
    """Run B closed loops side by side for ``n_steps`` (default: the shared duration); see the module docstring.

    The step order is :func:`~uuv_sim.simulate.simulate`'s (the lockstep contract of design section 4).
    """
    if not setups:
        raise BatchError("simulate_batch: no scenarios given")
    _check_compatible(setups)
    first = setups[0]
    n = first.n_steps if n_steps is None else n_steps
    sc = first.scenario.sim
    b = len(setups)
    x = np.stack([s.x0 for s in setups])
    x_o = np.stack([  # the observer starts from the first measured pose, as in simulate()
        obs.initial_state(measured(s.x0), nu_hat0=np.array(s.scenario.observer.nu_hat0),
                          gamma2_hat0=np.array(s.scenario.observer.gamma2_hat0))
        for s in setups
    ])
    x_c = np.stack([ctl.initial_state() for _ in setups])
    refs, ref_quats = reference_table(first.trajectory, first.dt_ns, n)
    dt, dt_ns = first.dt, first.dt_ns
    live = np.arange(b)  # batch index of each row of the arrays: the runs still going
    steps = np.full(b, n, dtype=np.int64)
    reasons = [""] * b
    if recorder is not None:
        recorder.start(b, n, dt_ns)

    (pp, pp_b), (op, op_b), (cp, cp_b) = (_stack([getattr(s, part) for s in setups])
                                          for part in ("plant", "observer", "controller"))
    pitch_guards = np.broadcast_to(np.asarray(pp.pitch_guard, dtype=np.float64), (b,))
    divergence = _DivergenceGuards([divergence_guard_of(s.scenario) for s in setups])
    for k in range(n):
        t_ns = k * dt_ns
        t = t_ns * 1e-9
        eta, q = carried(x[:, :5])
        ref = refs[k]
        eta_hat, nu_hat, f = obs.outputs(x_o, eta)
        stopped = divergence.stopped(eta, ref, t)  # checked before tau_k, as in simulate(); row -> reason
        out = ctl.control(x_c, eta, nu_hat, f, ref, cp)
        tau = out.tau
        for row in np.flatnonzero(~np.all(np.isfinite(tau), axis=-1)):  # recorded, never integrated
            stopped.setdefault(int(row), f"non-finite command tau = {tau[row].tolist()} at t = {t:.3f} s: rejected, "
                                       "never integrated")
        if recorder is not None:
            tau_rec = tau
            diverged = [j for j, why in stopped.items() if not why.startswith("non-finite command")]
            if diverged:  # a run stopped by the divergence guard records its last step without a wrench
                tau_rec = tau.copy()
                tau_rec[diverged] = np.nan
            recorder.record(BatchStep(k=k, t_ns=t_ns, eta=eta, nu_true=x[:, 5:], ref=ref, eta_hat=eta_hat,
                                      nu_hat=nu_hat, f=f, tau=tau_rec, rows=live, q_eta=np.stack(q, axis=-1),
                                      q_ref=ref_quats[k]))
        x_next = plant.advance(x, tau, t, dt, pp, method=sc.integrator, substeps=sc.substeps)
        for row in np.flatnonzero(plant.out_of_domain(x_next, pp.pitch_guard)):
            stopped.setdefault(int(row), plant.stop_reason(x_next[row], t + dt, float(pitch_guards[row])))
        x_o_next = obs.step(x_o, eta, tau, t, dt, op, method=sc.observer_integrator, substeps=sc.observer_substeps)
        x_c_next = ctl.step(x_c, out.x_c_dot, dt)
        if progress is not None:
            progress(k)
        if stopped:
            for j, why in stopped.items():
                reasons[live[j]] = why
                steps[live[j]] = k + 1  # step k is recorded, as simulate() records the step that stops it
            keep = np.ones(len(live), dtype=bool)
            keep[list(stopped)] = False
            live = live[keep]
            if live.size == 0:
                break
            x, x_o, x_c = x_next[keep], x_o_next[keep], x_c_next[keep]
            pp, op, cp = _take(pp, pp_b, keep), _take(op, op_b, keep), _take(cp, cp_b, keep)
            pitch_guards, divergence = pitch_guards[keep], divergence.take(keep)
        else:
            x, x_o, x_c = x_next, x_o_next, x_c_next
    return BatchResult(completed=np.array([not r for r in reasons]), stop_reasons=reasons, steps=steps,
                       recorder=recorder)
