# Four robots swapping antipodally (issue 20): on a 1 m circle round the arena centre (1, 1), each to
# the opposite point, all crossing the centre; robot radius 0.235 m and the paper's limits (the
# controller defaults). Target: all arrive, no contact, makespan <= 30 s.
#   roslaunch launch/sim.launch scenario:=fleet_swap4 fleet:=true
name: fleet_swap4
description: >
  Four robots at (2, 1), (1, 2), (0, 1), (1, 0), each driving to the point opposite through the
  centre, each avoiding the three others as moving obstacles.
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 60.0
goal_tolerance_m: 0.05
goal_tolerance_deg: 5.0
robots:
  - {name: robot0, address: 1, start: [2.0, 1.0, 3.14159265], goal: [0.0, 1.0, 3.14159265]}
  - {name: robot1, address: 2, start: [1.0, 2.0, -1.57079633], goal: [1.0, 0.0, -1.57079633]}
  - {name: robot2, address: 3, start: [0.0, 1.0, 0.0], goal: [2.0, 1.0, 0.0]}
  - {name: robot3, address: 4, start: [1.0, 0.0, 1.57079633], goal: [1.0, 2.0, 1.57079633]}
