# Paper section V.A.4: square trajectory tracking without obstacles.
name: square_free
description: >
  Tracking a 2 m square (corners (0, 0), (2, 0), (2, 2), (0, 2), counter-clockwise, heading
  along the path) at 0.2 m/s in the empty arena (paper Fig. 7).
start: [0.0, 0.0, 0.0]
path:
  type: square
  origin: [0.0, 0.0]            # lower-left corner [m]
  side: 2.0                     # [m]
  speed: 0.2                    # [m/s] along the path, below v_max so the robot can catch up
  heading: tangent
  start_corner: 0
  ccw: true
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 55.0                  # the lap takes 40 s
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
