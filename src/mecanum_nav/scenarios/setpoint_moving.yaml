# Paper section V.A.3: set-point (0, 0) -> (2, 2) among three obstacles moving on straight lines.
name: setpoint_moving
description: >
  Set-point navigation from (0, 0) to (2, 2) while three obstacles (hedgehogs 11, 12, 13)
  cross the robot's path on straight lines (paper Fig. 6).
start: [0.0, 0.0, 0.0]
goal: [2.0, 2.0, 0.0]
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 40.0
goal_tolerance_m: 0.02
goal_tolerance_deg: 2.0
moving_obstacles:
  # Each obstacle crosses the straight line start -> goal at the moment the robot, driving at
  # v_max on both axes, would be there: 11 at (0.6, 0.6) at t = 2.3 s moving diagonally
  # down-right, 12 at (1.09, 1.09) at t = 4.2 s moving in -x, 13 at (1.61, 1.61) at t = 6.2 s
  # moving in -y. Speeds 0.15 m/s, 0.15 m/s, 0.12 m/s: slower than the robot, so it can yield.
  - address: 11
    radius: 0.1                 # [m] a small mobile platform carrying a hedgehog
    start: [0.356, 0.844]       # [m] position at t_start
    velocity: [0.106, -0.106]   # [m/s] map frame
    t_start: 0.0                # [s] rests at start before
    t_stop: 20.0                # [s] rests where it is afterwards
  - address: 12
    radius: 0.1
    start: [1.72, 1.09]
    velocity: [-0.15, 0.0]
    t_start: 0.0
    t_stop: 12.0
  - address: 13
    radius: 0.1
    start: [1.61, 2.354]
    velocity: [0.0, -0.12]
    t_start: 0.0
    t_stop: 20.0
controller:
  homotopy_candidates: 1        # [-] the paper's controller: one warm start, no alternatives
  v_max: 0.26
  omega_max: 1.8
  d_safe: 0.03
  gamma: 0.1
  Q: [1000.0, 900.0, 10.0]      # paper Q_tr, weights on x, y, theta errors
  R: [0.20, 0.20, 0.15]         # paper R_tr = [0.20, 0.15, 0.01]: v weight on v_long and v_lat, omega weight 0.15
# The paper's controller, stated explicitly: a goal elsewhere gets the path layer and three
# homotopy candidates (what mpc_dcbf does with a goal clicked in RViz).
planner:
  enabled: false
