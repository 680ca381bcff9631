# Liveness and safety (issue 11): two obstacles cross the robot's line from opposite sides.
name: two_crossers
description: >
  Set-point from (0, 1) to (2, 1); hedgehog 11 crosses from below (1.0, 0.0) upwards and hedgehog
  12 from above (1.4, 2.0) downwards, both at 0.12 m/s, timed to meet the robot's straight path
  near the middle of the arena.
start: [0.0, 1.0, 0.0]
goal: [2.0, 1.0, 0.0]
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 40.0
goal_tolerance_m: 0.02
goal_tolerance_deg: 2.0
moving_obstacles:
  - address: 11
    radius: 0.1                 # [m]
    start: [1.0, 0.0]           # [m]
    velocity: [0.0, 0.12]       # [m/s] upwards across y = 1
    t_start: 0.0                # [s]
    t_stop: 20.0                # [s] rests at (1.0, 2.4)
  - address: 12
    radius: 0.1                 # [m]
    start: [1.4, 2.0]           # [m]
    velocity: [0.0, -0.12]      # [m/s] downwards across y = 1
    t_start: 0.0                # [s]
    t_stop: 20.0                # [s] rests at (1.4, -0.4)
controller:
  homotopy_candidates: 3        # [-] K warm starts: own plan, the other side, wait
