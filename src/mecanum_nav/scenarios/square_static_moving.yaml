# Paper section V.A.6: square trajectory with the static obstacle and a moving obstacle.
name: square_static_moving
description: >
  Tracking the 2 m square at 0.2 m/s past the static obstacle at (1.0, 0.25) while a moving
  obstacle (hedgehog 11) crosses the right edge of the square (paper Fig. 9).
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
duration: 65.0
goal_tolerance_m: 0.02
goal_tolerance_deg: 2.0
static_obstacles:
  - position: [1.0, 0.25]       # [m] paper value, 0.25 m beside the first edge (y = 0)
    radius: 0.1                 # [m] paper value
moving_obstacles:
  # Hedgehog 11 waits outside the square at (2.7, 1.0), starts at t = 8 s and walks in -x at
  # 0.1 m/s, crossing the right edge (x = 2) at t = 15 s, exactly when the reference passes
  # (2, 1); it stops at t = 26 s at (0.9, 1.0), 0.9 m from the left edge, clear of the path.
  - address: 11
    radius: 0.1                 # [m]
    start: [2.7, 1.0]           # [m]
    velocity: [-0.1, 0.0]       # [m/s]
    t_start: 8.0                # [s]
    t_stop: 26.0                # [s]
controller:
  homotopy_candidates: 1        # [-] the paper's controller: one warm start, no alternatives
  v_max: 0.26
  omega_max: 1.8
  d_safe: 0.03
  gamma: 0.1
  Q: [1000.0, 900.0, 10.0]      # paper Q_tr, weights on x, y, theta errors
  R: [0.15, 0.15, 0.20]         # paper R_tr = [0.15, 0.20, 0.01] for this scenario: v weight 0.15, omega weight 0.20
# The paper's controller, stated explicitly: a goal elsewhere gets the path layer and three
# homotopy candidates (what mpc_dcbf does with a goal clicked in RViz).
planner:
  enabled: false
