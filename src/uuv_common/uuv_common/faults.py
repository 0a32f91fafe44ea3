"""The measured-pose channel with injected faults: ONE definition for the offline runner and the plant node.

The plant node publishes, and :func:`uuv_sim.simulate.simulate` feeds its observer and controller, exactly
the messages :meth:`MeasurementChannel.emit` returns for each step, in that order. With the same seed both
get the same messages, so a faulty run is as reproducible, and as equal between graph and offline
runner, as a clean one.

Per step k the channel draws three uniforms (u_drop, u_delay, u_dup) and five standard normals from its
own generator, whatever the outcome (so the noise sequence does not depend on the rates, and the steps a
10 % drop rate drops are among those a 30 % rate drops). Then, for a faultable step (below):

* ``u_drop < pose_drop``: a no-fix. The step's message is published with a NaN pose (a sensor that has no
  fix still says so at its rate: lockstep consumers cannot tell "dropped" from "late" without a
  wall-clock timeout, so the step's slot is always filled).
* else ``u_delay < pose_delay``: delayed. The step is published as a no-fix and the real message, with its
  old stamp, goes out ``delay_steps`` steps later, before that step's own message: consumers reject it as
  out of step.
* else ``u_dup < pose_duplicate``: the same stamped message is published twice; the second is rejected.

Measurement noise ``eta + noise_std * n`` is applied to every pose, step 0 included, before the channel
carries it (and before the attitude is encoded as a quaternion). Faultable steps are
``max(1, start_step) <= k <= n_steps - 2``: the step-0 pose is never dropped or delayed (the observer starts
from the first fix), and nothing extra goes out at the last step (a consumer that has finished its last
step no longer reads its inputs, so a rejection there could not be counted deterministically); a late copy
due at the last step or after it is never sent.

:func:`receive` is the consumer's rule on one step's messages (the ROS nodes apply the same rule through
their step inbox): the first message stamped k is the step's; any other is rejected as out of step; a pose
with a NaN or infinite component is rejected as a no-fix. Rejected messages are counted, never integrated.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["FAULT_STREAM", "FaultParams", "MeasurementChannel", "PoseMessage", "Received", "receive"]

Array = NDArray[np.float64]

#: Mixed into the seed, so the fault generator never replays the perturbation draw's numbers.
FAULT_STREAM = 0x6661756C  # "faul"

_NO_FIX = np.full(5, np.nan)


@dataclass(frozen=True)
class FaultParams:
    """What the channel injects. Fractions in [0, 1]; ``noise_std`` (5,) = x, y, z (m), theta, psi (rad)."""

    seed: int
    pose_drop: float = 0.0
    pose_delay: float = 0.0
    delay_steps: int = 10
    pose_duplicate: float = 0.0
    noise_std: Array = field(default_factory=lambda: np.zeros(5))
    start_step: int = 0

    def __post_init__(self) -> None:
        for name in ("pose_drop", "pose_delay", "pose_duplicate"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"FaultParams.{name} = {v!r}: expected a fraction in [0, 1]")
        std = np.asarray(self.noise_std, dtype=np.float64)
        if std.shape != (5,) or not np.all(np.isfinite(std)) or np.any(std < 0):
            raise ValueError(f"FaultParams.noise_std = {self.noise_std!r}: expected 5 finite values >= 0")
        if self.delay_steps < 1 or self.start_step < 0 or self.seed < 0:
            raise ValueError(f"FaultParams: delay_steps = {self.delay_steps} (>= 1), start_step = "
                             f"{self.start_step} (>= 0), seed = {self.seed} (>= 0)")

    @property
    def enabled(self) -> bool:
        return bool(self.pose_drop or self.pose_delay or self.pose_duplicate or np.any(self.noise_std))


@dataclass(frozen=True)
class PoseMessage:
    """One measured-pose message: its stamp as a step number, and eta (NaN for a no-fix)."""

    step: int
    eta: Array

    @property
    def no_fix(self) -> bool:
        return not bool(np.all(np.isfinite(self.eta)))


class MeasurementChannel:
    """The faulty channel between the vehicle's true pose and the pose consumers, step by step.

    ``n_steps`` is the run's length (0: unbounded; then every step from ``start_step`` on is faultable).
    :attr:`counts` has ``dropped``, ``delayed``, ``duplicated``, ``late_sent`` (delayed copies sent),
    ``late_unsent`` (delayed copies due at or after the last step) and ``messages`` (all sent).
    """

    def __init__(self, params: FaultParams, *, n_steps: int = 0) -> None:
        self.params = params
        self.n_steps = int(n_steps)
        self._rng = np.random.default_rng([params.seed, FAULT_STREAM])
        self._late: dict[int, list[PoseMessage]] = {}
        self._noise = bool(np.any(params.noise_std))
        self._std = np.asarray(params.noise_std, dtype=np.float64)
        self._first = max(1, params.start_step)
        self.counts: Counter[str] = Counter(dropped=0, delayed=0, duplicated=0, late_sent=0, late_unsent=0,
                                            messages=0)

    def _faultable(self, k: int) -> bool:
        return k >= self._first and (self.n_steps <= 0 or k <= self.n_steps - 2)

    def emit(self, k: int, eta: Array) -> list[PoseMessage]:
        """The messages to publish at step ``k`` for the true pose ``eta`` (5,), in publishing order.

        Call it exactly once per step, k = 0, 1, 2, ... (the generator advances by one draw per call).
        """
        p = self.params
        u = self._rng.random(3)
        n = self._rng.standard_normal(5)
        value = np.array(eta[:5], dtype=np.float64)
        if self._noise:
            value = value + self._std * n
        out = self._late.pop(k, [])
        self.counts["late_sent"] += len(out)
        own = PoseMessage(k, value)
        if self._faultable(k) and u[0] < p.pose_drop:
            out.append(PoseMessage(k, _NO_FIX.copy()))
            self.counts["dropped"] += 1
        elif self._faultable(k) and u[1] < p.pose_delay:
            out.append(PoseMessage(k, _NO_FIX.copy()))
            self.counts["delayed"] += 1
            due = k + p.delay_steps
            if self.n_steps <= 0 or due <= self.n_steps - 2:
                self._late.setdefault(due, []).append(own)
            else:
                self.counts["late_unsent"] += 1
        else:
            out.append(own)
            if self._faultable(k) and u[2] < p.pose_duplicate:
                out.append(PoseMessage(k, value.copy()))
                self.counts["duplicated"] += 1
        self.counts["messages"] += len(out)
        return out


@dataclass(frozen=True)
class Received:
    """A consumer's view of one step: the step's pose (None for a no-fix) and what it rejected."""

    eta: Array | None
    out_of_step: int
    no_fix: int


def receive(k: int, messages: list[PoseMessage]) -> Received:
    """The consumer's rule on the messages published at step ``k`` (see the module docstring)."""
    own: PoseMessage | None = None
    out_of_step = 0
    for m in messages:
        if m.step != k or own is not None:
            out_of_step += 1
        else:
            own = m
    if own is None:
        raise ValueError(f"step {k}: the channel published no message stamped for this step")
    if own.no_fix:
        return Received(None, out_of_step, 1)
    return Received(own.eta, out_of_step, 0)
