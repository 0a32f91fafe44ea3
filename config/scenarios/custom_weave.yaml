# A trajectory written in YAML only: a northbound weave with a sinusoidal depth profile.
# Each axis is a sum of terms {kind: poly, coeffs: [c0, c1, ...]} and {kind: sin, amplitude, omega, phase};
# derivatives are exact, so (10) and (14) need no numerical differentiation.
name: custom_weave
description: Weave x = t, y = 100 + 20 sin(0.02 t), z = 10 + 0.05 t + 3 sin(0.01 t); same vehicle and gains.
seed: 2024                       # seeds the uniform perturbation draw (recorded in run.yaml)
vehicle:
  file: ../vehicles/do_pan_jiang_2004.yaml
perturbation:
  mode: uniform                  # every inertia and hydrodynamic coefficient x (1 + d), |d| <= bound
  bound: 0.2
current:
  speed: 0.0
  direction_deg: 60.0
reference:
  type: custom
  x:
    - {kind: poly, coeffs: [0.0, 1.0]}
  y:
    - {kind: poly, coeffs: [100.0]}
    - {kind: sin, amplitude: 20.0, omega: 0.02, phase: 0.0}
  z:
    - {kind: poly, coeffs: [10.0, 0.05]}
    - {kind: sin, amplitude: 3.0, omega: 0.01, phase: 0.0}
limits:
  min_turn_radius: 10.0
  max_pitch_deg: 30.0
  pitch_guard_deg: 85.0
initial:
  eta: [-10.0, 100.0, 11.6, 0.0, 0.0]   # x, y, z (m), theta, psi (rad)
  nu: [0.0, 0.0, 0.0, 0.0, 0.0]         # at rest
observer:                        # printed values (section IV)
  gamma1: [8.0, 20.0, 8.0, 0.1, 1.8]
  eps0: [0.5, 0.5, 0.5, 0.1, 0.1]
  eps1: [1.0, 1.0, 1.0, 4.0, 8.0]
  T0: [0.04, 0.04, 0.04, 0.04, 0.04]
  nu_hat0: [0.0, 0.0, 0.0, 0.0, 0.0]
  gamma2_hat0: [0.0, 0.0, 0.0, 0.0, 0.0]
controller:                      # printed values except the shunting filter (35), see docs/reproduction.md
  kx: 0.6
  ktheta: 4.9
  kpsi: 3.9
  # Printed A = 0.08, B = 0.5, "C" (= D) = 0.3 bound delta*_u to [-0.3, 0.5] m/s: the 1.005 m/s helix
  # cannot be tracked. B_u - A_u = u_R makes the surge filter's steady-state gain 1 at the helix speed;
  # A = B gives the q and r filters unit small-signal gain. Measured in docs/reproduction.md.
  A: [1.0, 1.0, 1.0]     # (u, q, r)
  B: [2.005, 1.0, 1.0]
  D: [1.0, 1.0, 1.0]
  lambda: [0.8, 0.7, 0.6]   # printed 'lambda_u = 0.6' the second time: read as lambda_r
  alpha: [0.1, 0.12, 0.2]   # printed values (the text says alpha in (1, 2)); both measured
  eta: [0.1, 0.8, 0.5]
  uncertainty_bound: 0.2
sim:
  dt: 0.01
  duration: 1000.0
  integrator: rk4
  substeps: 1
  observer_integrator: rk4
  observer_substeps: 1
metrics:
  steady_state_start: 300.0
