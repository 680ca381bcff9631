# Path layer (README "Path layer"): the goal lies straight behind a static obstacle. The bare
# set-point MPC-DCBF stops at the obstacle's safety circle (a CBF equilibrium on the boundary).
name: goal_behind_obstacle
description: >
  Set-point (0, 1) -> (2.1, 1) with a static obstacle of 0.15 m radius at (1.4, 1), on the
  straight line, 0.7 m before the goal; the path layer plans around it.
start: [0.0, 1.0, 0.0]
goal: [2.1, 1.0, 0.0]
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 40.0
goal_tolerance_m: 0.02
goal_tolerance_deg: 2.0
static_obstacles:
  - position: [1.4, 1.0]        # [m]
    radius: 0.15                # [m]
controller:
  v_max: 0.26
  omega_max: 1.8
  d_safe: 0.03
  gamma: 0.1
  Q: [1000.0, 900.0, 10.0]
  R: [0.20, 0.20, 0.15]
planner:
  enabled: true
  clearance_margin_m: 0.05      # [m]
  speed_fraction: 0.8           # [-] of v_max
  heading: goal
