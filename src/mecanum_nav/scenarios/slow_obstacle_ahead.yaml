# Liveness (issue 11): a slow obstacle ahead on the robot's own line, going the same way.
name: slow_obstacle_ahead
description: >
  Set-point from (0, 1) to (2.2, 1) while hedgehog 12 (radius 0.1 m) walks at 0.05 m/s in +x
  along y = 1, 0.6 m ahead of the robot. The paper's controller trails it at d_safe; with the
  homotopy candidates the robot passes it on one side and reaches the goal first.
start: [0.0, 1.0, 0.0]
goal: [2.2, 1.0, 0.0]
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 40.0
goal_tolerance_m: 0.02
goal_tolerance_deg: 2.0
moving_obstacles:
  - address: 12
    radius: 0.1                 # [m]
    start: [0.6, 1.0]           # [m] ahead of the robot, on its line
    velocity: [0.05, 0.0]       # [m/s] the same way, slowly
    t_start: 0.0                # [s]
    t_stop: 40.0                # [s] never rests within the run
controller:
  homotopy_candidates: 3        # [-] K warm starts: own plan, the other side, wait
