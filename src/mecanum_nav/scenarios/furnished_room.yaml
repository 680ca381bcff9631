# A furnished room (issue 19): 30 static obstacles and 5 people in the paper's 3 x 3 m arena.
name: furnished_room
description: >
  Thirty static obstacles (a bookshelf and a sofa against the walls, a table with four legs, two
  chairs, plant pots, a lamp and bins) and five people walking (0.06-0.12 m/s, bouncing; two
  cross the robot's way) in the
  paper's arena, start (0, 0) and goal (2, 2). Far more obstacles than the controller's eight
  slots: the path layer plans around all thirty, the navigator's threat ranking fills the slots
  each step. Reached without collision, offline and through the node graph.
start: [0.0, 0.0, 0.0]
goal: [2.0, 2.0, 0.0]
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 60.0
static_obstacles:
  # bookshelf against the top wall (centres beyond the robot-centre arena, 0.08 m)
  - {position: [-0.3, 2.65], radius: 0.08}
  - {position: [0.1, 2.65], radius: 0.08}
  - {position: [0.5, 2.65], radius: 0.08}
  - {position: [0.9, 2.65], radius: 0.08}
  - {position: [1.3, 2.65], radius: 0.08}
  - {position: [1.7, 2.65], radius: 0.08}
  # sofa against the left wall
  - {position: [-0.65, 0.6], radius: 0.10}
  - {position: [-0.65, 0.9], radius: 0.10}
  - {position: [-0.65, 1.2], radius: 0.10}
  - {position: [-0.65, 1.5], radius: 0.10}
  - {position: [-0.65, 1.8], radius: 0.10}
  # table legs
  - {position: [1.1, 0.9], radius: 0.04}
  - {position: [1.5, 0.9], radius: 0.04}
  - {position: [1.1, 1.3], radius: 0.04}
  - {position: [1.5, 1.3], radius: 0.04}
  # chair by the table (right)
  - {position: [1.9, 1.0], radius: 0.03}
  - {position: [2.1, 1.0], radius: 0.03}
  - {position: [1.9, 1.2], radius: 0.03}
  - {position: [2.1, 1.2], radius: 0.03}
  # chair by the table (bottom)
  - {position: [1.2, 0.35], radius: 0.03}
  - {position: [1.4, 0.35], radius: 0.03}
  - {position: [1.2, 0.55], radius: 0.03}
  - {position: [1.4, 0.55], radius: 0.03}
  # plant pots in three corners
  - {position: [-0.6, -0.6], radius: 0.12}
  - {position: [2.6, -0.6], radius: 0.12}
  - {position: [2.6, 2.6], radius: 0.12}
  # lamp and bins along the right and bottom walls
  - {position: [2.65, 0.3], radius: 0.06}
  - {position: [2.65, 1.3], radius: 0.06}
  - {position: [0.5, -0.65], radius: 0.06}
  - {position: [1.6, -0.65], radius: 0.06}
moving_obstacles:
  # two people crossing the robot's way (the left aisle, the top aisle), three elsewhere
  - {address: 11, radius: 0.10, start: [-0.4, 1.0], velocity: [0.08, 0.0], bounce: true,
     bounds: [-0.45, 0.5, 0.95, 1.05]}
  - {address: 12, radius: 0.10, start: [1.4, 2.4], velocity: [0.0, -0.06], bounce: true,
     bounds: [1.35, 1.45, 1.5, 2.45]}
  - {address: 13, radius: 0.10, start: [2.3, -0.3], velocity: [-0.12, 0.0], bounce: true,
     bounds: [0.3, 2.4, -0.35, -0.25]}
  - {address: 14, radius: 0.10, start: [2.35, 1.0], velocity: [0.0, -0.1], bounce: true,
     bounds: [2.3, 2.4, -0.3, 1.0]}
  - {address: 15, radius: 0.10, start: [1.6, 0.0], velocity: [0.1, 0.0], bounce: true,
     bounds: [1.5, 2.4, -0.05, 0.05]}
planner:
  enabled: true
