# Robustness of the shipped tuning over the +/-20% parameter uncertainty the paper assumes (docs/robustness.md).
# 1000 seeded perturbation draws (every inertia and hydrodynamic coefficient x (1 + d), d ~ U(-0.2, 0.2)),
# each run under the paper's two current cases: 2000 runs of the 1000 s helix (53) at 0.01 s.
# Draw d uses scenario seed `seed + d`: `uuv-sim run config/scenarios/paper_helix.yaml --seed <seed + d>`
# reproduces a no-current run alone (paper_helix_current.yaml the current case, whose direction is 60 deg).
name: paper_robustness
description: 1000 draws within +/-20% x {no current, 0.75 m/s at 60 deg}, 1000 s helix, shipped gains.
base: ../scenarios/paper_helix.yaml
seed: 100000                  # draws use seeds 100000 .. 100999 (the shipped scenarios use 2024)
draws: 1000
perturbation_bound: 0.2
currents:
  kind: grid
  speed: [0.0, 0.75]          # m/s; a zero speed is run once, whatever the direction
  direction_deg: [60.0]
duration: 1000.0
metrics:
  steady_state_start: 300.0   # the paper's bounds are steady-state bounds
worst_k: 5                    # full bags (rerun alone with simulate()) of the 5 completed runs farthest out of bounds
failed_k: 2                   # ... and of the 2 runs that stopped earliest
envelope_every_s: 1.0
