# Node-mode safety (issue 10): the robot starts at its goal and stays parked while an obstacle
# drives through the robot's position; the barrier must make it yield and come back.
name: parked_rammed
description: >
  The robot is parked at its goal (1, 1). Hedgehog 11 (radius 0.1 m) starts 0.8 m to the left at
  t = 2 s and drives at 0.15 m/s in +x along y = 1.05, i.e. straight through the robot's
  footprint (5 cm off its centre, so the side to yield to is not a tie), and stops 0.7 m to the
  right at t = 12 s. Judged from ground truth: clearance >= d_safe throughout, back at the goal.
start: [1.0, 1.0, 0.0]
goal: [1.0, 1.0, 0.0]
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 30.0
stop_when_reached: false     # offline: run the whole 30 s (the robot starts at its goal)
goal_tolerance_m: 0.05
goal_tolerance_deg: 6.0
moving_obstacles:
  - address: 11
    radius: 0.1                 # [m]
    start: [0.2, 1.05]          # [m] 0.8 m from the robot: outside r + r_obs + d_safe = 0.365 m
    velocity: [0.15, 0.0]       # [m/s] slower than the robot (v_max 0.26 m/s), so it can yield
    t_start: 2.0                # [s]
    t_stop: 12.0                # [s] rests at (1.7, 1.05), 0.7 m from the goal
controller:
  v_max: 0.26
  omega_max: 1.8
  d_safe: 0.03
  gamma: 0.1
  Q: [1000.0, 900.0, 10.0]
  R: [0.20, 0.20, 0.15]
