# Paper section V.A.1: set-point navigation without obstacles, (0, 0) -> (2, 2).
name: setpoint_free
description: >
  Set-point navigation from (0, 0) to (2, 2) in the empty 3 x 3 m arena
  (paper Fig. 4). v_max = 0.26 m/s, omega_max = 1.8 rad/s, d_safe = 0.03 m.
start: [0.0, 0.0, 0.0]          # x [m], y [m], theta [rad]
goal: [2.0, 2.0, 0.0]           # heading 0: the paper gives none; keep the start heading
arena: [-0.5, 2.5, -0.5, 2.5]   # robot-centre bounds x_min, x_max, y_min, y_max [m]
duration: 25.0                  # [s], upper bound; the run stops 1 s after the goal is reached
goal_tolerance_m: 0.02
goal_tolerance_deg: 2.0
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
