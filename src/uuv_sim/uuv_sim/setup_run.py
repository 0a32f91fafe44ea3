"""Turn a validated :class:`~uuv_common.config.Scenario` into the cores' parameter objects, once."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uuv_common.config import Scenario
from uuv_common.errors import ConfigError
from uuv_common.faults import FaultParams
from uuv_common.model import VehicleParams
from uuv_controller.controller import ControllerParams, DivergenceGuard
from uuv_observer.observer import ObserverParams
from uuv_plant.plant import PlantParams, draw_perturbation
from uuv_reference.reference import check_feasible
from uuv_reference.trajectory import Axis, Polynomial, Sinusoid, Trajectory, helix, line

__all__ = [
    "RunSetup",
    "build_setup",
    "check_reference",
    "divergence_guard_of",
    "faults_of",
    "perturbation_of",
    "trajectory_of",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RunSetup:
    """Everything the closed loop needs, resolved from a scenario."""

    scenario: Scenario
    nominal: VehicleParams
    delta: dict[str, float]
    plant: PlantParams
    observer: ObserverParams
    controller: ControllerParams
    trajectory: Trajectory
    x0: Array
    dt: float
    dt_ns: int
    n_steps: int


def faults_of(scenario: Scenario) -> FaultParams | None:
    """The measurement channel's faults (None when the scenario configures none): the seed is
    ``faults.seed`` or the scenario seed, the start time a step number (the first step with t_k >= start_s)."""
    f = scenario.faults
    if not f.enabled:
        return None
    dt_ns = scenario.dt_ns
    start_step = -(-round(f.start_s * 1e9) // dt_ns)  # ceil, in integer nanoseconds
    return FaultParams(
        seed=scenario.seed if f.seed is None else f.seed, pose_drop=f.pose_drop, pose_delay=f.pose_delay,
        delay_steps=f.delay_steps, pose_duplicate=f.pose_duplicate, noise_std=np.array(f.pose_noise_std),
        start_step=start_step,
    )


def divergence_guard_of(scenario: Scenario) -> DivergenceGuard | None:
    """The divergence detector of ``guards`` (None when ``max_position_error_m`` is null)."""
    g = scenario.guards
    return None if g.max_position_error_m is None else DivergenceGuard(g.max_position_error_m, g.grace_s)


def perturbation_of(scenario: Scenario) -> dict[str, float]:
    """The actual draw d of this run: empty (nominal), the fixed mapping, or a seeded uniform draw."""
    pert = scenario.perturbation
    if pert.mode == "none":
        return {}
    if pert.mode == "fixed":
        return dict(pert.delta)
    return draw_perturbation(scenario.seed, pert.bound)


def trajectory_of(scenario: Scenario) -> Trajectory:
    ref = scenario.reference
    if ref.type == "helix":
        return helix(radius=ref.radius, omega=ref.omega, climb=ref.climb, z0=ref.z0)
    if ref.type == "line":
        return line(start=tuple(ref.start), velocity=tuple(ref.velocity))  # type: ignore[arg-type]

    def axis(terms: list) -> Axis:  # type: ignore[type-arg]
        return Axis(tuple(Polynomial(tuple(t.coeffs)) if t.kind == "poly" else Sinusoid(t.amplitude, t.omega, t.phase)
                          for t in terms))

    return Trajectory(axis(ref.x), axis(ref.y), axis(ref.z))


def check_reference(scenario: Scenario, trajectory: Trajectory | None = None, *, source: str = "scenario") -> None:
    """Raise ConfigError if the scenario's reference violates the feasibility condition (5) over its duration."""
    trajectory = trajectory_of(scenario) if trajectory is None else trajectory
    lim = scenario.limits
    feasible = check_feasible(trajectory, duration=scenario.sim.duration, min_turn_radius=lim.min_turn_radius,
                              max_pitch=float(np.deg2rad(lim.max_pitch_deg)))
    if not feasible.ok:
        raise ConfigError(
            f"{source}: reference violates the feasibility condition (5) first at t = {feasible.first_violation:g} s: "
            f"{feasible.reason} (limits.min_turn_radius = {lim.min_turn_radius:g} m, "
            f"limits.max_pitch_deg = {lim.max_pitch_deg:g} deg)"
        )


def build_setup(scenario: Scenario, *, source: str = "scenario", check_feasibility: bool = True) -> RunSetup:
    """Resolve a scenario; a reference that violates the feasibility condition (5) is a ConfigError.

    ``check_feasibility=False`` skips that check (about 0.2 s for 1000 s) for a caller that has made it once
    for many scenarios sharing reference, limits and duration (a campaign)."""
    assert scenario.vehicle.coefficients is not None
    trajectory = trajectory_of(scenario)
    if check_feasibility:
        check_reference(scenario, trajectory, source=source)
    nominal = VehicleParams(**scenario.vehicle.coefficients)

    delta = perturbation_of(scenario)
    true = nominal.perturbed(delta)
    cur = scenario.current
    plant = PlantParams(
        vehicle=true,
        current_n=PlantParams.current_from(cur.speed, np.deg2rad(cur.direction_deg)),
        pitch_guard=float(np.deg2rad(scenario.limits.pitch_guard_deg)),
    )
    o = scenario.observer
    observer = ObserverParams(
        vehicle=nominal, gamma1=np.array(o.gamma1), eps0=np.array(o.eps0), eps1=np.array(o.eps1), T0=np.array(o.T0)
    )
    c = scenario.controller
    controller = ControllerParams(
        vehicle=nominal, kx=c.kx, ktheta=c.ktheta, kpsi=c.kpsi, A=np.array(c.A), B=np.array(c.B), D=np.array(c.D),
        lam=np.array(c.lam), alpha=np.array(c.alpha), eta_reach=np.array(c.eta), bound=c.uncertainty_bound,
    )
    x0 = np.array(scenario.initial.eta + scenario.initial.nu, dtype=np.float64)
    return RunSetup(
        scenario=scenario, nominal=nominal, delta=delta, plant=plant, observer=observer, controller=controller,
        trajectory=trajectory, x0=x0, dt=scenario.sim.dt, dt_ns=scenario.dt_ns, n_steps=scenario.n_steps,
    )
