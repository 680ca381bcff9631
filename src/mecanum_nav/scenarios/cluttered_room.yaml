# A room with more furniture than the controller has obstacle slots, and two people walking.
name: cluttered_room
description: >
  Ten static obstacles (furniture) and two moving ones across a 3 x 3 m arena, start and goal in
  opposite corners. More obstacles than the controller's eight slots: the path layer plans around
  all of them, the controller's slots go to the most threatening each step. Reached without
  collision, offline and through the node graph.
start: [0.0, 0.0, 0.0]
goal: [2.0, 2.0, 0.0]
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 45.0
static_obstacles:
  - {position: [0.9, -0.3], radius: 0.10}
  - {position: [1.7, 0.3], radius: 0.12}
  - {position: [0.4, 0.9], radius: 0.10}
  - {position: [2.3, 1.0], radius: 0.10}
  - {position: [1.2, 1.1], radius: 0.12}
  - {position: [-0.3, 1.9], radius: 0.10}
  - {position: [0.9, 2.3], radius: 0.10}
  - {position: [2.3, -0.3], radius: 0.10}
  - {position: [1.6, 1.9], radius: 0.08}
  - {position: [-0.3, 0.5], radius: 0.08}
moving_obstacles:
  - {address: 11, radius: 0.10, start: [2.2, 1.6], velocity: [-0.12, 0.0], bounce: true,
     bounds: [-0.4, 2.4, -0.4, 2.4]}
  - {address: 12, radius: 0.10, start: [0.2, 2.2], velocity: [0.0, -0.1], bounce: true,
     bounds: [-0.4, 2.4, -0.4, 2.4]}
