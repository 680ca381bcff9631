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


def reachable_clearance(robot_xy, obstacle, robot_radius, d_safe, v_max, lookahead_s):
    """min over t in [0, lookahead_s] of c(t) (module docstring) [m]; negative: the robot can
    touch the obstacle's safety circle within the lookahead (or is inside it now)."""
    px, py = obstacle.x - float(robot_xy[0]), obstacle.y - float(robot_xy[1])
    vx, vy = (0.0, 0.0) if obstacle.is_static else (obstacle.vx, obstacle.vy)
    reach = robot_radius + obstacle.radius + d_safe
    # c(t) is convex in t (a norm of an affine function minus a linear one): its minimum over the
    # interval is at an end or where the derivative vanishes; a fine sampling of the interval
    # plus both ends is exact enough for ranking and never misses the closest approach by much.
    ts = np.linspace(0.0, lookahead_s, 21)
    distances = np.hypot(px + vx * ts, py + vy * ts) - reach - v_max * ts
    return float(distances.min())


def rank_threats(robot_xy, obstacles: Sequence, robot_radius, d_safe, v_max,
                 lookahead_s) -> List:
    """``obstacles`` ordered most threatening first (module docstring)."""
    def key(obstacle):
        now = math.hypot(obstacle.x - robot_xy[0], obstacle.y - robot_xy[1]) - obstacle.radius
        return (reachable_clearance(robot_xy, obstacle, robot_radius, d_safe, v_max,
                                    lookahead_s), now, int(obstacle.id))
    return sorted(obstacles, key=key)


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
