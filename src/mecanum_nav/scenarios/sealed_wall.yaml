# A goal behind a wall that seals the arena: seven posts across it plus one post in each gap
# to the arena's edges. Nine static obstacles, more than the controller's eight slots.
name: sealed_wall
description: >
  A wall of seven posts across the arena at x = 1 m, with the two detours along the arena's
  edges sealed by a post each; the goal lies behind it. No collision-free path exists, so the
  goal is refused (offline and through the node graph alike) and the robot holds its start,
  barrier active, instead of probing the wall. Nine static obstacles: the path layer sees all of
  them, the controller's eight slots the most threatening.
start: [0.0, 1.0, 0.0]
goal: [2.0, 1.0, 0.0]
arena: [-0.5, 2.5, -0.5, 2.5]
duration: 12.0
stop_when_reached: true
static_obstacles:
  # safety circles (radius + robot radius + d_safe = 0.385 m) 0.3 m apart overlap
  - {position: [1.0, 0.2], radius: 0.12}
  - {position: [1.0, 0.5], radius: 0.12}
  - {position: [1.0, 0.8], radius: 0.12}
  - {position: [1.0, 1.1], radius: 0.12}
  - {position: [1.0, 1.4], radius: 0.12}
  - {position: [1.0, 1.7], radius: 0.12}
  - {position: [1.0, 2.0], radius: 0.12}
  # the two detours along the arena's edges, sealed
  - {position: [1.0, -0.35], radius: 0.12}
  - {position: [1.0, 2.35], radius: 0.12}
