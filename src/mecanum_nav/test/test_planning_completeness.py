"""The planner is complete on its own model (issue 19): whenever the inflated free space (the
robot-centre arena minus the inflated discs) connects start and goal, ``plan_path`` finds a path,
and whenever it does not, it refuses. The judge is independent of the planner: shapely polygons
of the free space and their connected pieces (shapely is used here only, never by the core).

Boundary cases (a passage exactly as wide as needed, discs that just touch, a start on a circle):
the model's free space is closed, so a passage of zero width is open in theory and closed in
any real use. The judge therefore uses a tolerance band of DELTA = 2 mm: a layout counts as
connected when the free space with every disc grown by DELTA (and the box shrunk by DELTA) still
connects start and goal, and as disconnected when the free space with every disc shrunk by DELTA
does not; the planner must agree on both. Layouts between the two (a passage within 2 mm of
tangency) are skipped and counted; the planner may say either there. Circle polygons are
inscribed (shapely buffers), so the 2 mm band also covers their < 1 mm chord error.

Seeded and fast (a few seconds): it runs in ``make test``.
"""
import math

import numpy as np
import pytest
from shapely.geometry import MultiPolygon, Point, box as shapely_box
from shapely.ops import unary_union

from mecanum_nav.obstacles import ObstacleState
from mecanum_nav.planning.geometry import Circle
from mecanum_nav.planning.visibility import PathPlanner, plan_path

ARENA = (-0.5, 2.5, -0.5, 2.5)   # the paper's arena: bounds of the robot centre [m]
DELTA = 0.002                    # tolerance band of the judge [m]
RESOLUTION = 64                  # shapely segments per quarter circle (chord error < 0.1 mm)
ROBOT_RADIUS, D_SAFE = 0.235, 0.03


def _free_space(circles, bounds, grow):
    """shapely free space: the box shrunk by ``grow`` minus every disc grown by ``grow`` [m]."""
    area = shapely_box(bounds[0] + max(grow, 0.0), bounds[2] + max(grow, 0.0),
                       bounds[1] - max(grow, 0.0), bounds[3] - max(grow, 0.0))
    discs = [Point(c.x, c.y).buffer(c.radius + grow, resolution=RESOLUTION) for c in circles
             if c.radius + grow > 0.0]
    return area.difference(unary_union(discs)) if discs else area


def _connected(free, start, goal):
    """True when one connected piece of ``free`` holds both points."""
    pieces = list(free.geoms) if isinstance(free, MultiPolygon) else [free]
    a, b = Point(*start), Point(*goal)
    return any(piece.intersects(a) and piece.intersects(b) for piece in pieces)


def judge(circles, bounds, start, goal):
    """'connected', 'disconnected' or 'tangent' (within DELTA of the boundary case)."""
    if _connected(_free_space(circles, bounds, DELTA), start, goal):
        return 'connected'
    if not _connected(_free_space(circles, bounds, -DELTA), start, goal):
        return 'disconnected'
    return 'tangent'


def _clearance(point, circles, bounds):
    """Distance [m] from point to the boundary of the free space (negative inside a disc)."""
    walls = min(point[0] - bounds[0], bounds[1] - point[0], point[1] - bounds[2],
                bounds[3] - point[1])
    discs = min((math.hypot(point[0] - c.x, point[1] - c.y) - c.radius for c in circles),
                default=math.inf)
    return min(walls, discs)


def _path_violation(path, circles, bounds):
    """Largest intrusion [m] of the path into a disc (exact) or out of the box (1 cm samples)."""
    worst = 0.0
    for piece in path.pieces:
        for c in circles:
            worst = max(worst, c.radius - piece.distance_to(c.center))
    for p in path.sample_points(0.01):
        worst = max(worst, bounds[0] - p[0], p[0] - bounds[1], bounds[2] - p[1], p[1] - bounds[3])
    return worst


# ------------------------------------------------------------------------------ layouts

def _near_wall_point(rng, bounds):
    """A point within 1-6 cm of a wall, or of two walls (a corner) one time in three."""
    x = rng.uniform(bounds[0], bounds[1])
    y = rng.uniform(bounds[2], bounds[3])
    off = lambda: rng.uniform(0.01, 0.06)   # noqa: E731
    side = int(rng.integers(0, 4))
    if side == 0 or rng.random() < 0.33:
        x = bounds[0] + off() if rng.random() < 0.5 else bounds[1] - off()
    if side == 1 or rng.random() < 0.33:
        y = bounds[2] + off() if rng.random() < 0.5 else bounds[3] - off()
    if side == 2:
        x = bounds[1] - off()
    if side == 3:
        y = bounds[3] - off()
    return np.array([x, y])


def _scattered(rng):
    count = int(rng.integers(4, 21))
    return [Circle(float(rng.uniform(ARENA[0], ARENA[1])), float(rng.uniform(ARENA[2], ARENA[3])),
                   float(rng.uniform(0.2, 0.6))) for _ in range(count)]


def _cover(x0, low, high, radius):
    """Circles of ``radius`` at x = x0, overlapping (spacing <= 1.5 r), covering the segment
    [low, high] of that line exactly: the first one's edge at low, the last one's at high."""
    if high - low <= 2.0 * radius:
        return [Circle(x0, 0.5 * (low + high), 0.5 * (high - low))] if high > low else []
    n = int(math.ceil((high - low - 2.0 * radius) / (1.5 * radius))) + 1
    return [Circle(x0, float(y), radius) for y in np.linspace(low + radius, high - radius, n)]


def _row_with_gap(rng):
    """Posts across the arena at x = x0 whose only gap (-0.1 to 0.3 m wide for the robot
    centre; negative: closed) is along a wall one time in two, else somewhere in the row."""
    x0 = float(rng.uniform(0.3, 1.7))
    radius = float(rng.uniform(0.3, 0.45))
    gap = float(rng.uniform(-0.1, 0.3))
    if rng.random() < 0.5:
        if rng.random() < 0.5:
            return _cover(x0, ARENA[2] + gap, ARENA[3] + radius, radius)
        return _cover(x0, ARENA[2] - radius, ARENA[3] - gap, radius)
    where = float(rng.uniform(ARENA[2] + 0.3, ARENA[3] - 0.6))
    return (_cover(x0, ARENA[2] - radius, where, radius)
            + _cover(x0, where + gap, ARENA[3] + radius, radius))


def _touching(rng):
    """A chain of discs from the wall y_min to beyond y_max, neighbours just touching (centre
    distance = sum of radii) or overlapping by 1 cm, plus a few loose discs. The just-touching
    links are tangent cases (skipped by the judge when they decide connectivity)."""
    circles = []
    x, y = float(rng.uniform(0.2, 1.8)), ARENA[2]
    r = float(rng.uniform(0.2, 0.45))
    while y - r < ARENA[3]:
        circles.append(Circle(x, y, r))
        angle = 0.5 * math.pi + float(rng.uniform(-0.7, 0.7))
        r_next = float(rng.uniform(0.2, 0.45))
        step = r + r_next - (0.0 if rng.random() < 0.2 else 0.01)
        x, y, r = x + step * math.cos(angle), y + step * math.sin(angle), r_next
    if rng.random() < 0.4:   # open one link
        k = int(rng.integers(0, len(circles)))
        circles[k] = Circle(circles[k].x, circles[k].y, circles[k].radius - float(rng.uniform(0.0, 0.15)))
    return circles + _scattered(rng)[:int(rng.integers(0, 4))]


def _endpoints(rng, circles, bounds, near_walls):
    """Start and goal with clearance > 3 DELTA (so the judge is not in doubt about them)."""
    points = []
    while len(points) < 2:
        p = _near_wall_point(rng, bounds) if near_walls and rng.random() < 0.7 else \
            np.array([rng.uniform(bounds[0], bounds[1]), rng.uniform(bounds[2], bounds[3])])
        if _clearance(p, circles, bounds) > 3.0 * DELTA:
            points.append(p)
    return points


def _layouts(count, seed):
    rng = np.random.default_rng(seed)
    kinds = ('scattered', 'row_with_gap', 'touching')
    for index in range(count):
        kind = kinds[index % len(kinds)]
        circles = {'scattered': _scattered, 'row_with_gap': _row_with_gap,
                   'touching': _touching}[kind](rng)
        start, goal = _endpoints(rng, circles, ARENA, near_walls=index % 2 == 0)
        if kind != 'scattered' and rng.random() < 0.8 and (start[0] - 1.0) * (goal[0] - 1.0) > 0:
            goal = np.array([2.0 - goal[0], goal[1]])   # mirrored to the other side of x = 1
            if _clearance(goal, circles, ARENA) <= 3.0 * DELTA:
                goal = _endpoints(rng, circles, ARENA, near_walls=False)[1]
        yield index, kind, circles, start, goal


def test_planner_agrees_with_free_space_connectivity_on_600_layouts():
    verdicts = {'connected': 0, 'disconnected': 0, 'tangent': 0}
    by_kind = {}
    for index, kind, circles, start, goal in _layouts(600, seed=19):
        verdict = judge(circles, ARENA, start, goal)
        verdicts[verdict] += 1
        by_kind.setdefault((kind, verdict), 0)
        by_kind[(kind, verdict)] += 1
        result = plan_path(start, goal, circles, ARENA)
        assert result.status in ('ok', 'no_path'), (index, result.status, result.message)
        context = (index, kind, verdict, result.status, start.tolist(), goal.tolist(), circles)
        if verdict == 'connected':
            assert result.ok, ('false refusal',) + context
        elif verdict == 'disconnected':
            assert not result.ok, ('false path',) + context
        if result.ok:
            assert np.allclose(result.path.start, start) and np.allclose(result.path.end, goal)
            assert _path_violation(result.path, circles, ARENA) <= 1e-9, context
    # The sample is not trivial: both answers in every kind, and the boundary cases are rare.
    for kind in ('scattered', 'row_with_gap', 'touching'):
        assert by_kind.get((kind, 'connected'), 0) >= 40, by_kind
        assert by_kind.get((kind, 'disconnected'), 0) >= 15, by_kind
    # Decisive layouts (connected or disconnected beyond the 2 mm band): at least 500. The
    # tangent ones are mostly the just-touching chains, where the planner refuses (a passage of
    # zero width is closed: no inner tangent between touching discs).
    assert verdicts['connected'] + verdicts['disconnected'] >= 500, verdicts
    assert verdicts['tangent'] <= 0.12 * sum(verdicts.values()), verdicts


def test_start_inside_the_margin_leaves_from_the_nearest_free_point_or_another_way_out():
    # A robot parked by an obstacle is inside its clearance margin. The plan leaves from the
    # nearest free point (exact: shapely's distance from the start to the free space) whenever
    # that point's piece of the free space holds the goal (connected from there => a path, and
    # the escape is the nearest unless the path from it is much longer). When that piece does
    # not (a pocket), the plan may leave from another free point the start reaches without
    # going deeper into any disc; then the goal must be in that point's piece.
    rng = np.random.default_rng(23)
    checked = nearest_escapes = other_escapes = 0
    counts = {'connected': 0, 'disconnected': 0, 'tangent': 0}
    while checked < 100:
        circles = _scattered(rng)
        start = np.array([rng.uniform(ARENA[0], ARENA[1]), rng.uniform(ARENA[2], ARENA[3])])
        if not -0.08 < _clearance(start, circles, ARENA) < -3.0 * DELTA:
            continue
        free = _free_space(circles, ARENA, 0.0)
        goal = _endpoints(rng, circles, ARENA, near_walls=False)[0]
        result = plan_path(start, goal, circles, ARENA)
        assert result.status in ('ok', 'no_path'), (result.status, result.message)
        nearest = free.distance(Point(*start))
        verdict = _judge_from_nearest(circles, start, goal)
        counts[verdict] += 1
        context = (verdict, start.tolist(), goal.tolist(), circles)
        if verdict == 'connected':
            assert result.ok, context                      # no false refusal
        if result.ok:
            escape = result.start_escape
            assert np.allclose(result.path.start, start)
            assert np.allclose(result.path.pieces[0].end, escape)
            rest = type(result.path)(result.path.pieces[1:])
            assert _path_violation(rest, circles, ARENA) <= 1e-9
            assert _clearance(escape, circles, ARENA) >= -1e-9
            length = np.linalg.norm(escape - start)
            assert length >= nearest - 1e-4
            if length <= nearest + 1e-4:
                nearest_escapes += 1
            else:
                other_escapes += 1
                assert _judge_from_nearest(circles, escape, goal) != 'disconnected', context
        checked += 1
    assert nearest_escapes >= 60 and counts['disconnected'] >= 10, (nearest_escapes, counts)
    assert other_escapes >= 1, other_escapes   # the pocket case occurs in the sample


def _judge_from_nearest(circles, start, goal):
    """judge() for a start inside the discs: is the goal in the piece of the free space nearest
    to the start (with the discs grown, resp. shrunk, by DELTA)?"""
    verdicts = []
    for grow in (DELTA, -DELTA):
        free = _free_space(circles, ARENA, grow)
        pieces = list(free.geoms) if isinstance(free, MultiPolygon) else [free]
        nearest = min(pieces, key=lambda piece: piece.distance(Point(*start)))
        verdicts.append(nearest.intersects(Point(*goal)))
    return 'connected' if verdicts[0] else ('disconnected' if not verdicts[1] else 'tangent')


# --------------------------------------------------------- the two layouts of the issue

def _posts(centres, radius=0.1):
    return [ObstacleState(x=float(x), y=float(y), radius=radius, id=index)
            for index, (x, y) in enumerate(centres)]


def _planner(margin):
    return PathPlanner(ARENA, ROBOT_RADIUS, D_SAFE, margin)


@pytest.mark.parametrize('margin', [0.0, 0.05])
def test_row_of_posts_with_the_only_gap_along_a_wall_is_passed(margin):
    # Posts of radius 0.1 at x = 1.0 from y = -0.5 to 2.0, 0.25 m apart: their inflated circles
    # (0.1 + 0.235 + 0.03 + margin) overlap, so the row is closed except along the wall y = 2.5,
    # where the last one (y = 2.0) leaves the robot centre 0.5 - 0.365 - margin = 0.085 to
    # 0.135 m. The arena bounds the robot centre: that corridor is real (the old planner shrank
    # the arena by the robot radius a second time and refused it).
    posts = _posts([(1.0, y) for y in np.arange(-0.5, 2.0 + 1e-9, 0.25)])
    planner = _planner(margin)
    assert planner.bounds == ARENA
    circles = [Circle(p.x, p.y, p.radius + planner.inflation) for p in posts]
    assert judge(circles, ARENA, (0.0, 0.0), (2.0, 0.0)) == 'connected'
    result = planner.plan([0.0, 0.0, 0.0], [2.0, 0.0, 0.0], posts)
    assert result.ok, result.message
    top = max(p[1] for p in result.path.sample_points(0.01))
    assert 2.0 + 0.365 + margin - 1e-3 <= top <= ARENA[3] + 1e-9   # through the wall corridor
    # One more post closes it: refused.
    closed = planner.plan([0.0, 0.0, 0.0], [2.0, 0.0, 0.0], posts + _posts([(1.0, 2.25)]))
    assert closed.status == 'no_path'


NINE_POSTS = [(-0.2, 0.65), (2.25, 1.0), (1.15, 1.3), (1.2, 1.85), (0.35, 0.5), (2.1, 1.0),
              (2.3, 0.0), (1.8, 0.9), (0.95, 2.05)]


def test_nine_scattered_posts_connected_in_the_inflated_free_space_are_passed():
    # Nine posts of radius 0.12 whose inflated circles (0.435 m) leave start (0, 0) and goal
    # (2, 2) connected (judged by shapely), through passages the old double shrink of the arena
    # closed (it refused this layout: 'no_path').
    posts = _posts(NINE_POSTS, radius=0.12)
    planner = _planner(0.05)
    circles = [Circle(p.x, p.y, p.radius + planner.inflation) for p in posts]
    assert judge(circles, ARENA, (0.0, 0.0), (2.0, 2.0)) == 'connected'
    result = planner.plan([0.0, 0.0, 0.0], [2.0, 2.0, 0.0], posts)
    assert result.ok, result.message
    assert _path_violation(result.path, circles, ARENA) <= 1e-9
