# Silent obstacles (issue 18): an obstacle's hedgehog stops reporting while the obstacle drives
# on and parks on the robot's line; it must stay an obstacle (a growing disc, then a hold).
name: silent_parked
description: >
  The robot drives from (0.2, 1.0) to (2.2, 1.0). Hedgehog 11 (radius 0.1 m) crosses from below
  at 0.2 m/s along x = 1.4; its hedgehog goes silent at t = 3 s (at y = 0.3) while the obstacle
  drives on and parks at (1.4, 1.0), on the robot's line, at t = 6.5 s. The tracker keeps it as a
  still disc at its last fix growing at 0.5 m/s (1 s of constant-velocity prediction before);
  after 2 s without a fix mpc_dcbf holds ("obstacle silent"). It reports again at t = 12 s,
  parked on the line, and the robot goes round it. Judged from ground truth: clearance >=
  d_safe - 5 mm throughout, the goal reached.
start: [0.2, 1.0, 0.0]
goal: [2.2, 1.0, 0.0]
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 40.0
goal_tolerance_m: 0.05
goal_tolerance_deg: 6.0
moving_obstacles:
  - address: 11
    radius: 0.1                 # [m]
    start: [1.4, -0.3]          # [m]
    velocity: [0.0, 0.2]        # [m/s] slower than the robot (v_max 0.26 m/s)
    t_stop: 6.5                 # [s] parks at (1.4, 1.0), on the robot's line
    silent: [[3.0, 12.0]]       # [s] its hedgehog does not report from 3 s (at y = 0.3) to 12 s
plant:
  localisation: marvelmind      # offline too: the silence is the simulated Marvelmind system's
controller:
  v_max: 0.26
  omega_max: 1.8
  d_safe: 0.03
  gamma: 0.1
