# Symmetric head-on (issue 10 "Also"): an obstacle approaches along the robot -> goal line.
name: head_on
description: >
  Set-point from (0, 1) to (2, 1) while hedgehog 11 (radius 0.1 m) drives at 0.12 m/s in -x
  exactly along y = 1, the robot's straight path to its goal: neither side is preferred by the
  geometry, so the controller must pick one and pass with clearance >= d_safe.
start: [0.0, 1.0, 0.0]
goal: [2.0, 1.0, 0.0]
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 40.0
goal_tolerance_m: 0.02
goal_tolerance_deg: 2.0
moving_obstacles:
  - address: 11
    radius: 0.1                 # [m]
    start: [2.3, 1.0]           # [m] beyond the goal, on the line
    velocity: [-0.12, 0.0]      # [m/s] towards the robot
    t_start: 0.0                # [s]
    t_stop: 20.0                # [s] rests at (-0.1, 1.0), behind the start
controller:
  v_max: 0.26
  omega_max: 1.8
  d_safe: 0.03
  gamma: 0.1
  Q: [1000.0, 900.0, 10.0]
  R: [0.20, 0.20, 0.15]
