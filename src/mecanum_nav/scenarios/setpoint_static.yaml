# Paper section V.A.2: set-point (0, 0) -> (2, 1) past a 0.1 m-diameter static obstacle on the path.
name: setpoint_static
description: >
  Set-point navigation from (0, 0) to (2, 1) past a static obstacle of 0.1 m diameter
  placed on the path the unconstrained controller takes (paper Fig. 5).
start: [0.0, 0.0, 0.0]
goal: [2.0, 1.0, 0.0]
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 30.0
goal_tolerance_m: 0.02
goal_tolerance_deg: 2.0
static_obstacles:
  # On the straight line start -> goal; the unconstrained MPC drives through it (its robot
  # disc overlaps the obstacle), so the barrier has to act.
  - position: [1.0, 0.5]        # [m]
    radius: 0.05                # [m] (0.1 m diameter)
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
