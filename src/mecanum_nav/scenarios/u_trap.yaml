# Path layer (README "Path layer"): a U of static obstacles opening toward the robot, the goal
# behind the U's bottom. The straight line leads into the U, where the bare MPC-DCBF is trapped.
name: u_trap
description: >
  Set-point (0, 1) -> (2, 1); seven static obstacles of 0.1 m radius form a U open toward the
  start: its bottom at x = 1.4 (y = 0.6, 1.0, 1.4), its arms at y = 0.45 and 1.55 (x = 0.6, 1.0).
  The safety circles overlap into a closed wall; inside, the straight line ends at the bottom.
  The path layer plans around the outside.
start: [0.0, 1.0, 0.0]
goal: [2.0, 1.0, 0.0]
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 50.0
goal_tolerance_m: 0.02
goal_tolerance_deg: 2.0
static_obstacles:
  - position: [1.4, 0.6]        # [m] bottom of the U
    radius: 0.1                 # [m]
  - position: [1.4, 1.0]
    radius: 0.1
  - position: [1.4, 1.4]
    radius: 0.1
  - position: [1.0, 0.45]       # [m] lower arm
    radius: 0.1
  - position: [0.6, 0.45]
    radius: 0.1
  - position: [1.0, 1.55]       # [m] upper arm
    radius: 0.1
  - position: [0.6, 1.55]
    radius: 0.1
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
