"""The obstacle-set policy: which known obstacles each consumer sees (one rule, everywhere).

* The planner (path layer) and the goal checks see every known obstacle.
* The controller has ``max_obstacles`` slots; they go to the most threatening obstacles, ranked by
  the *reachable clearance* over a lookahead ``T`` (the controller's horizon N Ts): the smallest
  distance between the obstacle's safety circle, moving at its constant velocity, and the disc the
  robot can reach at ``v_max``,

      c(t) = ||p_obs + v_obs t - p_robot|| - (r_robot + r_obs + d_safe) - v_max t,  t in [0, T],

  so a fast mover far away that closes in within the horizon ranks ahead of a post beside the
  robot's path that it cannot reach in time, and a mover that leaves ranks behind both. Ties
  (equal reachable clearance) go to the smaller clearance now, then to the lower id, so the order
  is deterministic.
"""
import math
from typing import List, Sequence

import numpy as np


LOOKAHEAD_SAMPLES = 21
"""c(t) is convex in t (a norm of an affine function minus a linear one), so its minimum over the
lookahead is at an end or at one interior point; 21 samples place it within T / 20 (0.1 s of a
2 s horizon), ample for ranking."""


def reachable_clearances(robot_xy, obstacles: Sequence, robot_radius, d_safe, v_max,
                         lookahead_s) -> np.ndarray:
    """min over t in [0, lookahead_s] of c(t) (module docstring) per obstacle [m]; negative: the
    robot can touch the obstacle's safety circle within the lookahead (or is inside it now)."""
    if not obstacles:
        return np.zeros(0)
    rows = np.array([(o.x, o.y, 0.0 if o.is_static else o.vx, 0.0 if o.is_static else o.vy,
                      o.radius) for o in obstacles], dtype=float)
    ts = np.linspace(0.0, lookahead_s, LOOKAHEAD_SAMPLES)
    dx = (rows[:, 0:1] - float(robot_xy[0])) + rows[:, 2:3] * ts
    dy = (rows[:, 1:2] - float(robot_xy[1])) + rows[:, 3:4] * ts
    reach = (robot_radius + d_safe + rows[:, 4])[:, None]
    return (np.hypot(dx, dy) - reach - v_max * ts).min(axis=1)


def reachable_clearance(robot_xy, obstacle, robot_radius, d_safe, v_max, lookahead_s):
    """``reachable_clearances`` of one obstacle [m]."""
    return float(reachable_clearances(robot_xy, [obstacle], robot_radius, d_safe, v_max,
                                      lookahead_s)[0])


def rank_threats(robot_xy, obstacles: Sequence, robot_radius, d_safe, v_max,
                 lookahead_s) -> List:
    """``obstacles`` ordered most threatening first (module docstring)."""
    obstacles = list(obstacles)
    reachable = reachable_clearances(robot_xy, obstacles, robot_radius, d_safe, v_max,
                                     lookahead_s)
    keys = [(float(c), math.hypot(o.x - robot_xy[0], o.y - robot_xy[1]) - o.radius, int(o.id))
            for c, o in zip(reachable, obstacles)]
    return [o for _, o in sorted(zip(keys, obstacles), key=lambda pair: pair[0])]


def controller_set(robot_xy, obstacles: Sequence, slots, robot_radius, d_safe, v_max,
                   lookahead_s) -> List:
    """The obstacles the controller constrains: all of them when they fit its ``slots``, else
    the ``slots`` most threatening (``rank_threats``)."""
    obstacles = list(obstacles)
    if len(obstacles) <= slots:
        return obstacles
    return rank_threats(robot_xy, obstacles, robot_radius, d_safe, v_max, lookahead_s)[:slots]


def statics(obstacles: Sequence) -> List:
    return [o for o in obstacles if o.is_static]


def movers(obstacles: Sequence) -> List:
    return [o for o in obstacles if not o.is_static]


def covering(point, obstacles: Sequence, robot_radius, d_safe):
    """The first obstacle whose safety circle contains ``point`` (x, y), with its distance and
    the distance needed, or None."""
    for obstacle in obstacles:
        needed = obstacle.radius + robot_radius + d_safe
        distance = math.hypot(point[0] - obstacle.x, point[1] - obstacle.y)
        if distance < needed:
            return obstacle, distance, needed
    return None


__all__ = ['controller_set', 'covering', 'movers', 'rank_threats', 'reachable_clearance',
           'statics']
