# Two robots swapping places head-on (issue 20): each drives along y = 1 towards the other's start,
# each seeing the other as a moving obstacle (its hedgehog, its robot radius). Run through the graph
# with `roslaunch launch/sim.launch scenario:=fleet_head_on fleet:=true`.
name: fleet_head_on
description: >
  robot0 from (0, 1) to (2, 1), robot1 from (2, 1) to (0, 1), both on the same line: neither side
  is preferred by the geometry; both must arrive without touching, clearance to each other > 0.
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 40.0
goal_tolerance_m: 0.05
goal_tolerance_deg: 5.0
robots:
  - {name: robot0, address: 1, start: [0.0, 1.0, 0.0], goal: [2.0, 1.0, 0.0]}
  - {name: robot1, address: 2, start: [2.0, 1.0, 3.14159265], goal: [0.0, 1.0, 3.14159265]}
