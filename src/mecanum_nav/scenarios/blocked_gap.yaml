# Path layer (README "Path layer"): two static obstacles whose safety circles overlap across the
# straight line start -> goal. The bare set-point MPC-DCBF parks at the circles for ever.
name: blocked_gap
description: >
  Set-point (0, 1) -> (2, 1) with two static obstacles of 0.1 m radius 0.4 m apart straddling the
  straight line at x = 1: their safety circles (0.365 m) overlap across it, so there is no gap;
  the path layer plans around the pair.
start: [0.0, 1.0, 0.0]
goal: [2.0, 1.0, 0.0]
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 40.0
goal_tolerance_m: 0.02
goal_tolerance_deg: 2.0
static_obstacles:
  - position: [1.0, 0.8]        # [m]
    radius: 0.1                 # [m]
  - position: [1.0, 1.2]        # [m]
    radius: 0.1                 # [m]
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
