# Paper section V.A.5: square trajectory with the static obstacle at (1.0, 0.25), r = 0.1 m.
name: square_static
description: >
  Tracking the 2 m square at 0.2 m/s past a static obstacle of radius 0.1 m at (1.0, 0.25),
  0.25 m beside the first edge (paper Fig. 8).
start: [0.0, 0.0, 0.0]
path:
  type: square
  origin: [0.0, 0.0]
  side: 2.0
  speed: 0.2
  heading: tangent
  start_corner: 0
  ccw: true
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 60.0
goal_tolerance_m: 0.02
goal_tolerance_deg: 2.0
static_obstacles:
  # Paper values. The robot centre must keep 0.235 + 0.1 + 0.03 = 0.365 m from (1.0, 0.25), so
  # it leaves the edge y = 0 by up to 0.115 m.
  - position: [1.0, 0.25]       # [m]
    radius: 0.1                 # [m]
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
