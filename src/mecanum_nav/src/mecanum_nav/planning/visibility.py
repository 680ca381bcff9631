"""Shortest collision-free path among circles in a box: a tangent visibility graph (networkx).

The robot is a point here: every static obstacle is a circle already inflated by robot radius +
d_safe + clearance margin, and the box is the arena of the robot centre (not shrunk again). In the
free plane between discs, a shortest path consists of straight pieces tangent to the circles and
arcs of the circles between the tangent points (the arcs are where it bends). The graph's nodes
are the start, the goal and every tangent point; its edges are

- the tangent segments start->circle, circle->goal, start->goal, and the outer and inner common
  tangents of every pair of circles, kept when they keep out of every circle (distance from each
  centre >= its radius) and inside the box (the box is convex, so both ends inside suffice);
- the arcs between neighbouring tangent points of one circle, kept when no other circle and no
  wall cuts that arc (each blocks an exact angular interval of the circle).

Dijkstra on that graph gives the exact shortest path, made of exact lines and arcs, so it never
enters an inflated circle and is smooth (G1) wherever it leaves a circle. A free straight line
start->goal is returned as the one segment, without detour.

Start or goal inside the inflated circles (a robot parked by an obstacle, a goal in the clearance
margin): the plan runs from (to) the nearest free point (exact, ``_escape_points``), with one
straight piece from the start (to the goal) added, and the result says so (``start_escape``,
``goal_approach``); when that point is in a pocket cut off from the goal, a few other free points
reached without going deeper into any circle are offered too (at ESCAPE_WEIGHT times their length).

Complete on this model (README "Path layer", test_planning_completeness.py): when the free space
(box minus discs, closed) connects start and goal, a path is found, else 'no_path'.
"""
import itertools
import math
from dataclasses import dataclass, field
from typing import List, Optional, Sequence

import networkx as nx
import numpy as np

from mecanum_nav.planning.geometry import (TWO_PI, ArcPiece, Circle, LinePiece, PlannedPath,
                                           segment_distances)

CLEARANCE_TOLERANCE_M = 1e-10
"""Floating-point slack of the exact clearance checks (a tangent touches its circle)."""
ANGLE_TOLERANCE_RAD = 1e-9
"""An arc overlapping a blocked interval by less than this only grazes it."""
ESCAPE_OFFSET_M = 1e-6
"""How far outside the circle an escape (approach) point is put, so it is strictly free."""
ESCAPE_CANDIDATES = 6
"""Escape (approach) points offered to the graph when the start (goal) is not free."""
ESCAPE_WEIGHT = 10.0
"""An escape (approach) segment counts this many times its length in the shortest-path search:
the nearest escape wins unless it leads nowhere (a pocket) or to a much longer path."""

STATUS_OK = 'ok'
STATUS_AT_GOAL = 'at_goal'
STATUS_NO_PATH = 'no_path'
STATUS_START_BLOCKED = 'start_blocked'
STATUS_GOAL_BLOCKED = 'goal_blocked'
STATUS_INVALID = 'invalid'


@dataclass
class PlanResult:
    """Outcome of one planning request. ``ok`` is True for 'ok' and 'at_goal'."""
    status: str
    """'ok', 'at_goal' (start within 1e-9 m of the goal, no path needed), 'no_path' (no
    collision-free path), 'start_blocked' / 'goal_blocked' (no free point near the start / the
    goal lies inside an obstacle's safety circle), 'invalid' (bad input)."""
    message: str
    path: Optional[PlannedPath] = None
    start_escape: Optional[np.ndarray] = None
    """The free point the plan leaves from when the start was inside an inflated circle or out of
    the box (the path's first piece is the straight escape start -> this point), else None."""
    goal_approach: Optional[np.ndarray] = None
    """The free point the plan arrives at when the goal was inside an inflated circle or out of
    the box (the last piece is this point -> goal), else None."""
    circles: List[Circle] = field(default_factory=list)
    """The inflated circles planned around."""
    bounds: Optional[tuple] = None
    """The box (x_min, x_max, y_min, y_max) the path stays in [m]."""
    graph_nodes: int = 0

    @property
    def ok(self):
        return self.status in (STATUS_OK, STATUS_AT_GOAL)


class _Geometry:
    """The circles and box of one request, with the free-space tests."""

    def __init__(self, circles, bounds):
        self.circles = list(circles)
        self.centers = np.array([[c.x, c.y] for c in self.circles], dtype=float).reshape(-1, 2)
        self.radii = np.array([c.radius for c in self.circles], dtype=float)
        self.bounds = tuple(float(b) for b in bounds)

    def in_box(self, point, tolerance=CLEARANCE_TOLERANCE_M):
        x_min, x_max, y_min, y_max = self.bounds
        return (x_min - tolerance <= point[0] <= x_max + tolerance
                and y_min - tolerance <= point[1] <= y_max + tolerance)

    def is_free(self, point):
        if not self.in_box(point):
            return False
        if not len(self.radii):
            return True
        return bool(np.all(np.linalg.norm(self.centers - point, axis=1)
                           >= self.radii - CLEARANCE_TOLERANCE_M))

    def segment_is_free(self, a, b):
        if not (self.in_box(a) and self.in_box(b)):
            return False
        if not len(self.radii):
            return True
        return bool(np.all(segment_distances(self.centers, a, b) >= self.radii - CLEARANCE_TOLERANCE_M))

    def clamp(self, point):
        x_min, x_max, y_min, y_max = self.bounds
        return np.array([min(max(point[0], x_min), x_max), min(max(point[1], y_min), y_max)])

    def blocked_intervals(self, i):
        """Angular intervals (centre angle, half width) [rad] of circle i that lie inside another
        circle or outside the box; None when the whole circle is blocked."""
        center, radius = self.centers[i], self.radii[i]
        # Points of circle i at angle theta are blocked where cos(theta - phi) > k.
        conditions = []
        for j in range(len(self.radii)):
            if j == i:
                continue
            delta = self.centers[j] - center
            d = float(np.linalg.norm(delta))
            if d == 0.0:
                if self.radii[j] > radius:
                    return None
                continue
            k = (radius ** 2 + d ** 2 - self.radii[j] ** 2) / (2.0 * radius * d)
            conditions.append((math.atan2(delta[1], delta[0]), k))
        x_min, x_max, y_min, y_max = self.bounds
        conditions.extend([(math.pi, (center[0] - x_min) / radius),
                           (0.0, (x_max - center[0]) / radius),
                           (-0.5 * math.pi, (center[1] - y_min) / radius),
                           (0.5 * math.pi, (y_max - center[1]) / radius)])
        intervals = []
        for phi, k in conditions:
            if k >= 1.0:
                continue
            if k <= -1.0:
                return None
            intervals.append((phi, math.acos(k)))
        return intervals


def _arc_is_free(start_angle, sweep, intervals):
    """True when the counter-clockwise arc [start_angle, start_angle + sweep] meets no blocked
    interval by more than ANGLE_TOLERANCE_RAD."""
    for phi, half_width in intervals:
        offset = (phi - half_width - start_angle) % TWO_PI
        end = offset + 2.0 * half_width
        overlap = max(0.0, min(sweep, end) - offset) + max(0.0, min(sweep, end - TWO_PI))
        if overlap > ANGLE_TOLERANCE_RAD:
            return False
    return True


def _tangent_points(point, center, radius):
    """The two points where lines through ``point`` touch the circle (none if point is inside)."""
    delta = point - center
    d = float(np.linalg.norm(delta))
    if d <= radius:
        return []
    base, half = math.atan2(delta[1], delta[0]), math.acos(radius / d)
    return [base + half, base - half]


def _common_tangents(c1, r1, c2, r2):
    """(angle on circle 1, angle on circle 2) of the outer and inner common tangents."""
    dx, dy = float(c2[0] - c1[0]), float(c2[1] - c1[1])
    d = math.hypot(dx, dy)
    base = math.atan2(dy, dx)
    found = []
    if d > abs(r1 - r2) + 1e-12:
        # Outer: the same normal n at both touch points, n . (c2 - c1) = r1 - r2.
        alpha = math.acos((r1 - r2) / d)
        found.extend([(base + alpha, base + alpha), (base - alpha, base - alpha)])
    if d > r1 + r2 + 1e-12:
        # Inner: opposite normals, n . (c2 - c1) = r1 + r2.
        alpha = math.acos((r1 + r2) / d)
        found.extend([(base + alpha, base + alpha + math.pi), (base - alpha, base - alpha + math.pi)])
    return found


def _on_circle_xy(center, radius, angle):
    """The point of the circle at ``angle`` [rad], as a float pair (the graph builds thousands)."""
    return (float(center[0]) + radius * math.cos(angle), float(center[1]) + radius * math.sin(angle))


def _box_candidates(point, geometry):
    """Boundary points of the box that may be nearest to ``point``: its clamp into the box, its
    foot on each wall, the corners, and where each circle crosses a wall (pushed off the circle
    along the wall, so they are strictly free of it)."""
    x_min, x_max, y_min, y_max = geometry.bounds
    x, y = float(point[0]), float(point[1])
    clamp = geometry.clamp
    candidates = [clamp(point), clamp((x_min, y)), clamp((x_max, y)), clamp((x, y_min)),
                  clamp((x, y_max))]
    candidates += [np.array(c, dtype=float) for c in ((x_min, y_min), (x_min, y_max),
                                                       (x_max, y_min), (x_max, y_max))]
    push = 10.0 * ESCAPE_OFFSET_M
    for (cx, cy), r in zip(geometry.centers, geometry.radii):
        for wall_x in (x_min, x_max):
            half = r * r - (wall_x - cx) ** 2
            if half > 0.0:
                half = math.sqrt(half) + push
                candidates += [np.array([wall_x, cy + half]), np.array([wall_x, cy - half])]
        for wall_y in (y_min, y_max):
            half = r * r - (wall_y - cy) ** 2
            if half > 0.0:
                half = math.sqrt(half) + push
                candidates += [np.array([cx + half, wall_y]), np.array([cx - half, wall_y])]
    return candidates


def _escape_points(point, geometry):
    """``[point]`` when it is free, else the free points a plan may leave from (arrive at), nearest
    first: the nearest free point, then up to ESCAPE_CANDIDATES - 1 more that the straight
    segment from ``point`` reaches without getting deeper into any circle than ``point`` is
    (closer to its centre than min(radius, the point's distance)). Empty when nothing is free.

    The free set is closed and its boundary is made of circle arcs and wall segments, so the
    nearest free point is the nearest free one of: the radial projection of ``point`` onto each
    circle, its foot on each wall (and its clamp into the box), and the vertices of the free set
    (two circles crossing, a circle crossing a wall, a box corner). Each candidate is put
    ESCAPE_OFFSET_M (10x at vertices) on the free side, so the choice is exact to ~1e-5 m."""
    if geometry.is_free(point):
        return [point]
    centers, radii = geometry.centers, geometry.radii
    candidates = _box_candidates(point, geometry)
    for i in range(len(radii)):
        delta = point - centers[i]
        d = float(np.linalg.norm(delta))
        direction = delta / d if d > 0.0 else np.array([1.0, 0.0])
        candidates.append(centers[i] + (radii[i] + ESCAPE_OFFSET_M) * direction)
    for i, j in itertools.combinations(range(len(radii)), 2):
        delta = centers[j] - centers[i]
        d = float(np.linalg.norm(delta))
        if d == 0.0 or d >= radii[i] + radii[j] or d <= abs(radii[i] - radii[j]):
            continue
        along = (radii[i] ** 2 - radii[j] ** 2 + d ** 2) / (2.0 * d)
        across = math.sqrt(max(radii[i] ** 2 - along ** 2, 0.0))
        foot = centers[i] + along * delta / d
        normal = np.array([-delta[1], delta[0]]) / d
        for sign in (1.0, -1.0):
            corner = foot + sign * across * normal
            # Out of both circles: along the outward bisector of the two radii.
            push = (corner - centers[i]) / radii[i] + (corner - centers[j]) / radii[j]
            push /= max(float(np.linalg.norm(push)), 1e-12)
            candidates.append(corner + 10.0 * ESCAPE_OFFSET_M * push)
    candidates += [geometry.clamp(c) for c in candidates]
    free = sorted((c for c in candidates if geometry.is_free(c)),
                  key=lambda c: float(np.linalg.norm(c - point)))
    if not free:
        return []
    chosen = [free[0]]
    if len(radii):
        depth = np.minimum(radii, np.linalg.norm(centers - point, axis=1)) - CLEARANCE_TOLERANCE_M
        for c in free[1:]:
            if len(chosen) >= ESCAPE_CANDIDATES:
                break
            if any(float(np.linalg.norm(c - other)) <= 1e-6 for other in chosen):
                continue
            if np.all(segment_distances(centers, point, c) >= depth):
                chosen.append(c)
    return chosen


def plan_path(start, goal, circles: Sequence[Circle], bounds) -> PlanResult:
    """Shortest path from start (2,) to goal (2,) [m] outside ``circles`` and inside ``bounds``
    (x_min, x_max, y_min, y_max) [m]; see the module docstring."""
    start = np.asarray(start, dtype=float).reshape(-1)[:2]
    goal = np.asarray(goal, dtype=float).reshape(-1)[:2]
    bounds = tuple(float(b) for b in bounds)
    if not (np.all(np.isfinite(start)) and np.all(np.isfinite(goal)) and np.all(np.isfinite(bounds))):
        return PlanResult(STATUS_INVALID, 'start, goal and bounds must be finite')
    if not (bounds[0] <= bounds[1] and bounds[2] <= bounds[3]):
        return PlanResult(STATUS_INVALID, 'the box %r the path must stay in is empty (arena smaller '
                          'than the robot)' % (bounds,), bounds=bounds)
    geometry = _Geometry(circles, bounds)
    result = PlanResult(STATUS_OK, '', circles=geometry.circles, bounds=bounds)
    starts = _escape_points(start, geometry)
    if not starts:
        result.status = STATUS_START_BLOCKED
        result.message = ('start (%.3f, %.3f) lies inside the inflated obstacles and no free point '
                          'is left in the arena' % tuple(start))
        return result
    goals = _escape_points(goal, geometry)
    if not goals:
        result.status = STATUS_GOAL_BLOCKED
        result.message = ('goal (%.3f, %.3f) lies inside the inflated obstacles and no free point '
                          'is left in the arena' % tuple(goal))
        return result
    free_start, free_goal = starts[0], goals[0]
    head, tail = [], []
    if free_start is not start:
        result.start_escape = free_start
        head = [LinePiece(start, free_start)]
    if free_goal is not goal:
        result.goal_approach = free_goal
        tail = [LinePiece(free_goal, goal)]
    if float(np.linalg.norm(free_goal - free_start)) <= 1e-9:
        if not head and not tail:
            result.status, result.message = STATUS_AT_GOAL, 'start is at the goal'
            return result
        result.path, result.message = PlannedPath(head + tail), 'escape and approach only'
        return result
    if geometry.segment_is_free(free_start, free_goal):
        result.path = PlannedPath(head + [LinePiece(free_start, free_goal)] + tail)
        result.message = 'straight line'
        return result
    # The graph's ends: the start (goal) itself when free, else its escape (approach) points,
    # each joined to it by its straight segment at ESCAPE_WEIGHT times its length.
    start_ends = [('start', start)] if starts[0] is start else \
        [(('escape', k), p) for k, p in enumerate(starts)]
    goal_ends = [('goal', goal)] if goals[0] is goal else \
        [(('approach', k), p) for k, p in enumerate(goals)]
    graph, nodes = _visibility_graph(start_ends, goal_ends, geometry)
    for name, ends, point in (('start', start_ends, start), ('goal', goal_ends, goal)):
        if ends[0][0] == name:
            continue
        for node, p in ends:
            piece = LinePiece(point, p) if name == 'start' else LinePiece(p, point)
            origin = name if name == 'start' else node
            graph.add_edge(name, node, length=ESCAPE_WEIGHT * piece.length, piece=piece,
                           origin=origin)
    result.graph_nodes = graph.number_of_nodes()
    try:
        route = nx.dijkstra_path(graph, 'start', 'goal', weight='length')
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        result.status = STATUS_NO_PATH
        result.message = ('no collision-free path from (%.3f, %.3f) to (%.3f, %.3f) around %d '
                          'inflated obstacles inside the arena' % (tuple(free_start) + tuple(free_goal)
                                                                   + (len(geometry.circles),)))
        return result
    pieces = []
    for u, v in zip(route[:-1], route[1:]):
        data = graph.edges[u, v]
        piece = data['piece']
        pieces.append(piece if data['origin'] == u else piece.reversed())
    result.start_escape = None if starts[0] is start else pieces[0].end.copy()
    result.goal_approach = None if goals[0] is goal else pieces[-1].start.copy()
    result.path = PlannedPath(pieces)
    result.message = 'around %d obstacle(s)' % len({nodes[n][0] for n in route if n in nodes})
    return result


def _segments_free(geometry, a, b):
    """For segments a[k] -> b[k] (arrays (S, 2)): True where the segment keeps out of every circle
    and inside the box (the box is convex: both ends inside suffice); one numpy pass (S x M)."""
    x_min, x_max, y_min, y_max = geometry.bounds
    tol = CLEARANCE_TOLERANCE_M
    ends = np.concatenate((a, b), axis=1)
    free = ((ends[:, 0::2] >= x_min - tol) & (ends[:, 0::2] <= x_max + tol)
            & (ends[:, 1::2] >= y_min - tol) & (ends[:, 1::2] <= y_max + tol)).all(axis=1)
    if not len(geometry.radii) or not len(a):
        return free
    ab = b - a                                              # (S, 2)
    denominator = np.einsum('ij,ij->i', ab, ab)             # (S,)
    ac = geometry.centers[None, :, :] - a[:, None, :]       # (S, M, 2)
    with np.errstate(invalid='ignore', divide='ignore'):
        t = np.einsum('smk,sk->sm', ac, ab) / denominator[:, None]
    t = np.where(denominator[:, None] > 0.0, np.clip(t, 0.0, 1.0), 0.0)
    nearest = a[:, None, :] + t[:, :, None] * ab[:, None, :]
    distance = np.linalg.norm(geometry.centers[None, :, :] - nearest, axis=2)
    return free & (distance >= geometry.radii[None, :] - tol).all(axis=1)


def _visibility_graph(start_ends, goal_ends, geometry):
    """The tangent visibility graph between the ends (lists of (node name, point (2,))); returns
    (graph, {node id: (circle index, angle)}). Every edge carries its length and 'piece' (a
    LinePiece or ArcPiece from its 'origin' node)."""
    graph = nx.Graph()
    graph.add_node('start')
    graph.add_node('goal')
    nodes = {}
    by_circle = {i: [] for i in range(len(geometry.circles))}
    centers, radii = geometry.centers, geometry.radii

    def add_edge(u, v, piece):
        if graph.has_edge(u, v) and graph.edges[u, v]['length'] <= piece.length:
            return
        graph.add_edge(u, v, length=piece.length, piece=piece, origin=u)

    def tangent_node(i, angle):
        node = len(nodes)
        nodes[node] = (i, angle % TWO_PI)
        by_circle[i].append(node)
        return node

    # Every candidate tangent segment first, then one vectorised clearance check of them all.
    candidates = []          # (end u: name or (circle, angle), end v: (circle, angle))
    a_points, b_points = [], []
    for name_s, point_s in start_ends:       # straight between the ends (escape points)
        for name_g, point_g in goal_ends:
            candidates.append((name_s, name_g))
            a_points.append((float(point_s[0]), float(point_s[1])))
            b_points.append((float(point_g[0]), float(point_g[1])))
    for i in range(len(radii)):
        for name, point in start_ends + goal_ends:
            for angle in _tangent_points(point, centers[i], radii[i]):
                candidates.append((name, (i, angle)))
                a_points.append((float(point[0]), float(point[1])))
                b_points.append(_on_circle_xy(centers[i], radii[i], angle))
    for i, j in itertools.combinations(range(len(radii)), 2):
        for angle_i, angle_j in _common_tangents(centers[i], radii[i], centers[j], radii[j]):
            candidates.append(((i, angle_i), (j, angle_j)))
            a_points.append(_on_circle_xy(centers[i], radii[i], angle_i))
            b_points.append(_on_circle_xy(centers[j], radii[j], angle_j))
    if candidates:
        free = _segments_free(geometry, np.array(a_points, dtype=float).reshape(-1, 2),
                              np.array(b_points, dtype=float).reshape(-1, 2))
        for (u, v), a, b, keep in zip(candidates, a_points, b_points, free):
            if not keep:
                continue
            u = tangent_node(*u) if isinstance(u[0], (int, np.integer)) else u
            v = tangent_node(*v) if isinstance(v[0], (int, np.integer)) else v
            add_edge(u, v, LinePiece(a, b))
    for i, members in by_circle.items():
        if len(members) < 2:
            continue
        intervals = geometry.blocked_intervals(i)
        if intervals is None:
            continue
        members = sorted(members, key=lambda n: nodes[n][1])
        for u, v in zip(members, members[1:] + members[:1]):
            start_angle = nodes[u][1]
            sweep = (nodes[v][1] - start_angle) % TWO_PI
            if _arc_is_free(start_angle, sweep, intervals):
                add_edge(u, v, ArcPiece(centers[i], radii[i], start_angle, sweep))
    return graph, nodes


def inflate(obstacles, inflation):
    """Circles of ``obstacles`` (objects with x, y, radius [m]) grown by ``inflation`` [m]."""
    return [Circle(float(o.x), float(o.y), float(o.radius) + float(inflation)) for o in obstacles]


class PathPlanner:
    """Plans for a robot of ``robot_radius`` [m] keeping ``d_safe`` [m] plus ``clearance_margin``
    [m] from every static obstacle, its centre inside ``arena`` (x_min, x_max, y_min, y_max) [m]:
    the arena bounds the robot centre (the controller's arena rows do the same), so the planner's
    box is the arena itself. A goal inside an obstacle's safety circle (obstacle radius + robot_radius +
    d_safe) is refused ('goal_blocked'); one only inside the clearance margin is approached."""

    def __init__(self, arena, robot_radius, d_safe, clearance_margin):
        for name, value in (('robot_radius', robot_radius), ('d_safe', d_safe),
                            ('clearance_margin', clearance_margin)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError('%s must be a finite number >= 0 m, got %r' % (name, value))
        self.arena = tuple(float(v) for v in arena)
        self.robot_radius = float(robot_radius)
        self.d_safe = float(d_safe)
        self.clearance_margin = float(clearance_margin)
        self.bounds = self.arena

    @property
    def inflation(self):
        """What is added to each obstacle radius for planning [m]."""
        return self.robot_radius + self.d_safe + self.clearance_margin

    def plan(self, start, goal, static_obstacles) -> PlanResult:
        """Plan from start (x, y[, theta]) to goal (x, y[, theta]) around ``static_obstacles``
        (objects with x, y, radius [m], e.g. ObstacleState)."""
        goal_xy = np.asarray(goal, dtype=float).reshape(-1)[:2]
        for index, obstacle in enumerate(static_obstacles):
            needed = float(obstacle.radius) + self.robot_radius + self.d_safe
            distance = math.hypot(goal_xy[0] - obstacle.x, goal_xy[1] - obstacle.y)
            if distance < needed:
                return PlanResult(STATUS_GOAL_BLOCKED,
                                  'goal (%.3f, %.3f) lies %.3f m from static obstacle %d (id %s), '
                                  'inside its safety circle of %.3f m'
                                  % (goal_xy[0], goal_xy[1], distance, index,
                                     getattr(obstacle, 'id', '?'), needed), bounds=self.bounds)
        return plan_path(start, goal_xy, inflate(static_obstacles, self.inflation), self.bounds)
