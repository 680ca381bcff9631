"""Homotopy candidates around moving obstacles: which side of an obstacle a plan passes, warm starts
that pass it on the left, on the right, or wait, and the choice among solved candidates with a
hysteresis so the robot does not chatter between sides.

The D-CBF MPC is local: its SCP linearises the barrier at the warm start, so it keeps the topology
the warm start has (pass left, pass right, wait) and, in a symmetric encounter, may find none. As
in TEB's homotopy-class planner, the controller solves the same problem from K warm starts in
distinct topologies and applies the best feasible plan. This module is the geometry of that
(numpy only); ``controller/mpc.py`` runs the solves.

Conventions: an obstacle row is (x, y, vx, vy, radius, ...) in the map frame, predicted at
constant velocity o(k) = o + k Ts v; the travel direction of an encounter is the unit vector from
the robot to the end of its reference. ``side = +1`` means the robot passes the obstacle on the
obstacle's left as seen along the travel direction (robot to the left of it), ``-1`` on its right,
``0`` undecided (the plan passes through the obstacle's centre line, e.g. it waits or brakes);
sides are measured along the robot's motion relative to the obstacle (see ``side_of``).
"""
import math
from dataclasses import dataclass
from typing import List, Optional, Sequence

import numpy as np

from mecanum_nav.model import wrap_angle

LEFT = 1
RIGHT = -1
WAIT = 0
LABELS = {LEFT: 'left', RIGHT: 'right', WAIT: 'wait'}


def _rows(rows):
    """Obstacle rows as a 2-D float array (0 rows allowed)."""
    rows = np.asarray(rows, dtype=float)
    return rows.reshape(0, 5) if rows.size == 0 else np.atleast_2d(rows)


def travel_direction(state, x_ref):
    """Unit vector from the robot's position to the end of the reference, or the robot's heading
    when the reference ends where the robot is (parked: any direction is as good)."""
    d = np.asarray(x_ref, dtype=float)[-1, :2] - np.asarray(state, dtype=float)[:2]
    norm = float(np.hypot(d[0], d[1]))
    if norm < 1e-6:
        theta = float(state[2])
        return np.array([math.cos(theta), math.sin(theta)])
    return d / norm


def predicted_obstacle(row, k, Ts):
    """Centre of obstacle ``row`` at prediction step k (constant velocity)."""
    return np.array([row[0] + k * Ts * row[2], row[1] + k * Ts * row[3]])


def closest_approach(X, row, Ts):
    """(step k*, distance) of the plan X (N+1, >=2) to the predicted obstacle."""
    k = np.arange(X.shape[0])
    ox = row[0] + k * Ts * row[2]
    oy = row[1] + k * Ts * row[3]
    dist = np.hypot(X[:, 0] - ox, X[:, 1] - oy)
    k_star = int(np.argmin(dist))
    return k_star, float(dist[k_star])


def side_of(X, row, Ts, direction, tolerance_m=0.02):
    """LEFT, RIGHT or WAIT: on which side of the obstacle the plan X passes at closest approach.

    Sides are taken along the motion of the robot relative to the obstacle there (the topology
    of the encounter: a crossing obstacle passing behind a parked robot is a side too); where
    the two move together, along ``direction``. The lateral offset of the robot from the
    obstacle along the left normal decides; within ``tolerance_m`` of the centre line it is
    WAIT."""
    return _side_at(X, row, Ts, direction, closest_approach(X, row, Ts)[0], tolerance_m)


def _side_at(X, row, Ts, direction, k_star, tolerance_m=0.02):
    """``side_of`` with the closest-approach step k_star already known."""
    offset = np.asarray(X[k_star, :2], dtype=float) - predicted_obstacle(row, k_star, Ts)
    before, after = max(k_star - 1, 0), min(k_star + 1, X.shape[0] - 1)
    relative = (np.asarray(X[after, :2], dtype=float) - X[before, :2]) - (
        predicted_obstacle(row, after, Ts) - predicted_obstacle(row, before, Ts))
    norm = float(np.hypot(relative[0], relative[1]))
    along = relative / norm if norm > 1e-6 * max(after - before, 1) else direction
    normal = np.array([-along[1], along[0]])
    lateral = float(offset @ normal)
    if abs(lateral) <= tolerance_m:
        return WAIT
    return LEFT if lateral > 0 else RIGHT


def threatening_obstacles(X, rows, Ts, trigger_distance_m, limit, among=None):
    """Indices of the obstacles whose predicted positions come within ``trigger_distance_m`` of
    the plan X (robot centre to obstacle edge), nearest first, at most ``limit``. An obstacle
    already passed (closest now, and the plan moving away from it) is no encounter any more.
    ``among``: consider only these indices (the controller passes the moving obstacles)."""
    found = []
    rows = _rows(rows)
    for i in (range(rows.shape[0]) if among is None else among):
        row = rows[i]
        k_star, dist = closest_approach(X, row, Ts)
        if k_star == 0 and X.shape[0] > 1:
            ahead = np.hypot(*(X[1, :2] - predicted_obstacle(row, 1, Ts)))
            if ahead > dist + 1e-9:
                continue
        if dist - row[4] <= trigger_distance_m:
            found.append((dist - row[4], i))
    return [i for _, i in sorted(found)[:limit]]


def _follow(state, points, N, Ts, v_max, omega_max, heading_ref):
    """Inputs (N, 3) that follow the waypoint polyline ``points`` from ``state`` at v_max with a
    saturated proportional heading controller towards ``heading_ref`` (N+1,), in the body frame."""
    U = np.zeros((N, 3))
    p = np.asarray(state[:2], dtype=float).copy()
    theta = float(state[2])
    target = 0
    for k in range(N):
        while target < len(points) - 1 and np.hypot(*(points[target] - p)) < v_max * Ts:
            target += 1
        delta = points[target] - p
        dist = float(np.hypot(delta[0], delta[1]))
        speed = min(v_max, dist / Ts)
        world = delta / dist * speed if dist > 1e-9 else np.zeros(2)
        omega = float(np.clip(wrap_angle(heading_ref[k + 1] - theta) / Ts, -omega_max, omega_max))
        c, s = math.cos(theta), math.sin(theta)
        v_long, v_lat = c * world[0] + s * world[1], -s * world[0] + c * world[1]
        # The box |v_long|, |v_lat| <= v_max: scale both to keep the direction.
        scale = max(1.0, abs(v_long) / v_max, abs(v_lat) / v_max)
        U[k] = (v_long / scale, v_lat / scale, omega)
        c_w, s_w = math.cos(theta), math.sin(theta)
        p = p + Ts * np.array([c_w * U[k, 0] - s_w * U[k, 1], s_w * U[k, 0] + c_w * U[k, 1]])
        theta = theta + Ts * omega
    return U


def detour_guess(state, x_ref, row, side, clearance_m, Ts, v_max, omega_max):
    """Warm-start inputs (N, 3) passing obstacle ``row`` on ``side`` (LEFT or RIGHT).

    The plan heads for a waypoint beside the obstacle's predicted position at the straight-line
    closest approach, ``clearance_m`` (robot radius + obstacle radius + d_safe + margin) from its
    centre along the normal of the travel direction, then for the reference's end."""
    x_ref = np.asarray(x_ref, dtype=float)
    N = x_ref.shape[0] - 1
    direction = travel_direction(state, x_ref)
    normal = np.array([-direction[1], direction[0]])
    straight = np.linspace(np.asarray(state[:2], dtype=float), x_ref[-1, :2], N + 1)
    k_star, _ = closest_approach(straight, row, Ts)
    k_star = max(k_star, 1)
    beside = predicted_obstacle(row, k_star, Ts) + side * clearance_m * normal
    points = [beside, x_ref[-1, :2]]
    return _follow(state, np.array(points), N, Ts, v_max, omega_max, x_ref[:, 2])


def wait_guess(state, x_ref, rows, Ts, v_max, omega_max, clearance_m):
    """Warm-start inputs (N, 3) that yield: back away from the nearest threatening obstacle along
    the line joining them when it is within ``clearance_m``, else stand still."""
    x_ref = np.asarray(x_ref, dtype=float)
    N = x_ref.shape[0] - 1
    rows = _rows(rows)
    p = np.asarray(state[:2], dtype=float)
    if rows.shape[0]:
        gaps = np.hypot(rows[:, 0] - p[0], rows[:, 1] - p[1]) - rows[:, 4]
        nearest = rows[int(np.argmin(gaps))]
        away = p - nearest[:2]
        norm = float(np.hypot(away[0], away[1]))
        if norm > 1e-9 and float(np.min(gaps)) < clearance_m:
            retreat = p + away / norm * v_max * N * Ts
            heading = np.full(N + 1, float(state[2]))
            return _follow(state, np.array([retreat]), N, Ts, v_max, omega_max, heading)
    return np.zeros((N, 3))


SIDE_REACH_M = 0.3
"""[m] a plan passes an obstacle, and has a side of it, when it comes this close to the
obstacle's safety circle (robot radius + d_safe + obstacle radius); farther, which side is
nobody's decision and left out of the topology."""


COMMIT_ANGLE_RAD = math.pi / 4.0
"""[rad] a plan is committed to a side of an obstacle when the bearing from the obstacle to the
robot turns by at least this much along it (``swept_angle``): the plan really goes past the
obstacle within its horizon (from ahead of it to abeam, or from abeam to behind it). Less -
the plan ends before the encounter, or the robot stands or creeps beside an obstacle it is not
passing - is no side (WAIT)."""


def swept_angle(X, row, Ts):
    """[rad] how far the bearing from the (predicted) obstacle to the robot turns along plan X,
    counter-clockwise positive. Passing an obstacle on its left (``LEFT``, robot to the left of
    it along the relative motion) turns the bearing clockwise (< 0), on its right
    counter-clockwise; a full pass sweeps about pi. The sign of a pass does not depend on which
    way the robot or the obstacle heads at one instant, only on where the robot goes round it."""
    k = np.arange(X.shape[0])
    dx = X[:, 0] - (row[0] + k * Ts * row[2])
    dy = X[:, 1] - (row[1] + k * Ts * row[3])
    bearing = np.arctan2(dy, dx)
    turns = np.diff(bearing)
    turns = (turns + math.pi) % (2.0 * math.pi) - math.pi
    return float(np.sum(turns))


def committed_side(X, row, Ts, commit_rad=COMMIT_ANGLE_RAD):
    """LEFT or RIGHT when plan X sweeps at least ``commit_rad`` round obstacle ``row``
    (``swept_angle``), else WAIT (not committed to a side)."""
    turned = swept_angle(X, row, Ts)
    if abs(turned) < commit_rad:
        return WAIT
    return LEFT if turned < 0.0 else RIGHT


def topology_of(X, rows, indices, ids, Ts, direction, previous=(), reach_m=None,
                commit_rad=None):
    """The topology of plan X among the obstacles ``indices`` (rows, with ``ids`` per row): which
    side of each it passes, as ((id, side), ...) sorted by id; with ``reach_m`` (robot radius +
    d_safe) only the obstacles whose safety circle the plan comes within ``SIDE_REACH_M`` of. A
    side inside the undecided band (WAIT) keeps the side ``previous`` (a topology) gave that
    obstacle: a plan that brushes an obstacle's centre line, or waits behind it, has not changed
    sides. Sides are ``side_of``'s (the lateral offset at closest approach: what the candidates'
    hysteresis compares), or with ``commit_rad`` [rad] ``committed_side``'s (what a topology
    switch is counted on: the plan must go round the obstacle by that angle to have a side)."""
    before = dict(previous or ())
    out = []
    for i in indices:
        k_star, distance = closest_approach(X, rows[i], Ts)
        if reach_m is not None and distance - rows[i][4] - reach_m > SIDE_REACH_M:
            continue
        if commit_rad is None:
            side = _side_at(X, rows[i], Ts, direction, k_star)
        else:
            side = committed_side(X, rows[i], Ts, commit_rad)
        if side == WAIT and before.get(ids[i], WAIT) != WAIT:
            side = before[ids[i]]
        out.append((ids[i], side))
    return tuple(sorted(out))


def same_topology(a, b):
    """Two topologies agree: no obstacle both know is passed on opposite sides (WAIT agrees with
    either side; an obstacle only one of them knows does not count)."""
    if a is None or b is None:
        return False
    sides = dict(a)
    return all(sides.get(key, WAIT) == WAIT or side == WAIT or sides[key] == side
               for key, side in b)


def topology_label(topology):
    """'left 11', 'left 11, right 12', ... ('' for none): for ~status and the markers."""
    return ', '.join('%s %s' % (LABELS[side], key) for key, side in topology)


@dataclass
class Candidate:
    """One solved candidate: its topology (``topology_of``) and label, whether its applied step
    satisfies the barrier without slack, the plan's cost, and how far its applied step violates
    the D-CBF [m^2] (0 within tolerance, inf for a failed solve)."""
    label: str
    feasible: bool
    cost: float
    result: object = None
    topology: tuple = ()
    violation: float = 0.0


def choose(candidates: Sequence[Candidate], previous: Optional[tuple], hysteresis: float,
           margin: float = 0.0, keep_first: bool = False):
    """The candidate to apply: the cheapest feasible one, except that a candidate in the previous
    topology (``same_topology``) is kept while it is feasible and costs at most
    (1 + hysteresis) times the cheapest plus ``margin`` (an absolute cost: near the goal or
    while holding every cost is close to zero, and a relative band alone lets noise flip the
    side). With no feasible candidate, the one whose applied step violates the barrier least,
    then the cheapest: an alternative never replaces the plan from the usual warm start with more
    violation on the step the robot executes. ``keep_first``: the first candidate (the plan from
    the usual warm start) whenever it is feasible, whatever the others cost (the controller's hold
    after an escape)."""
    if not candidates:
        raise ValueError('choose() needs at least one candidate')
    if keep_first and candidates[0].feasible:
        return candidates[0]
    pool = [c for c in candidates if c.feasible]
    if not pool:
        return min(candidates, key=lambda c: (c.violation, c.cost))
    best = min(pool, key=lambda c: c.cost)
    if previous:
        keep = [c for c in pool if same_topology(c.topology, previous)
                and c.cost <= best.cost * (1.0 + hysteresis) + margin + 1e-9]
        if keep:
            return min(keep, key=lambda c: c.cost)
    return best


def candidate_topologies(X, rows, Ts, direction, trigger_distance_m, num_candidates,
                         threats=None):
    """The topologies to try besides the current plan's own, for up to ``num_candidates - 1``
    extra warm starts: per threatening obstacle (nearest first) the side the plan does not take
    (both sides when the plan is undecided), then waiting. Returns [(side, obstacle index)], with
    obstacle index None for WAIT. ``threats``: the result of threatening_obstacles, if known."""
    extra = num_candidates - 1
    if extra <= 0:
        return []
    rows = _rows(rows)
    out: List = []
    if threats is None:
        threats = threatening_obstacles(X, rows, Ts, trigger_distance_m, limit=extra)
    for i in threats[:extra]:
        own = side_of(X, rows[i], Ts, direction)
        for side in ((LEFT, RIGHT) if own == WAIT else (-own,)):
            if len(out) < extra:
                out.append((side, i))
    if out and len(out) < extra:
        out.append((WAIT, None))
    return out


__all__ = ['LEFT', 'RIGHT', 'WAIT', 'LABELS', 'COMMIT_ANGLE_RAD', 'Candidate', 'choose',
           'candidate_topologies', 'committed_side', 'swept_angle',
           'same_topology', 'topology_label', 'topology_of',
           'closest_approach', 'detour_guess', 'side_of', 'threatening_obstacles',
           'travel_direction', 'wait_guess', 'predicted_obstacle']
