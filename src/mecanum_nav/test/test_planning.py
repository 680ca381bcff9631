"""Planner of the path layer (mecanum_nav.planning.visibility / geometry): hand-computed paths,
the straight line without detour, refusals, start and goal inside the clearance margin, and on 200
seeded random layouts the properties the MPC relies on: the path never enters an inflated circle,
never leaves the box, is continuous and smooth, is no longer than a real grid path, and
'no path' is only said when a conservative grid finds none either."""
import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from mecanum_nav.obstacles import ObstacleState
from mecanum_nav.planning.geometry import ArcPiece, Circle, LinePiece, PlannedPath
from mecanum_nav.planning.visibility import PathPlanner, plan_path

BOX = (-0.265, 2.265, -0.265, 2.265)   # a box for plan_path (the core takes any box)


def _angle_gap(a, b):
    return abs((a - b + math.pi) % (2.0 * math.pi) - math.pi)


def _box_violation(path, box):
    """Largest distance [m] by which the path leaves the box (0 inside): line ends, and for arcs
    their ends and every axis extreme they sweep over."""
    points = []
    for piece in path.pieces:
        points += [piece.start, piece.end]
        if isinstance(piece, ArcPiece):
            for extreme in (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi):
                offset = ((extreme - piece.start_angle) if piece.sweep >= 0
                          else (piece.start_angle - extreme)) % (2.0 * math.pi)
                if offset <= abs(piece.sweep):
                    points.append(piece.center + piece.radius * np.array([math.cos(extreme),
                                                                          math.sin(extreme)]))
    worst = 0.0
    for p in points:
        worst = max(worst, box[0] - p[0], p[0] - box[1], box[2] - p[1], p[1] - box[3])
    return worst


def _grid_path_length(start, goal, circles, box, cell=0.05):
    """Shortest 8-connected path through grid cells lying wholly in free space (each cell square
    entirely outside every circle and inside the box), from the cell nearest the start to the one
    nearest the goal, plus the two end segments; inf if none. Every such path is a real
    collision-free path, so it bounds the exact shortest path from above and its existence
    proves connectivity."""
    xs = np.arange(box[0] + cell / 2, box[1] - cell / 2 + 1e-12, cell)
    ys = np.arange(box[2] + cell / 2, box[3] - cell / 2 + 1e-12, cell)
    gx, gy = np.meshgrid(xs, ys, indexing='ij')
    free = np.ones(gx.shape, dtype=bool)
    half_diagonal = cell / math.sqrt(2.0)
    for c in circles:
        free &= np.hypot(gx - c.x, gy - c.y) >= c.radius + half_diagonal
    index = -np.ones(gx.shape, dtype=int)
    index[free] = np.arange(int(free.sum()))
    rows, cols, weights = [], [], []
    for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
        a = free[max(0, -dx):gx.shape[0] - max(0, dx), max(0, -dy):gx.shape[1] - max(0, dy)]
        b = free[max(0, dx):, max(0, dy):][:a.shape[0], :a.shape[1]] if dy >= 0 else \
            free[dx:, :gx.shape[1] + dy][:a.shape[0], :a.shape[1]]
        ia = index[max(0, -dx):gx.shape[0] - max(0, dx), max(0, -dy):gx.shape[1] - max(0, dy)]
        ib = index[max(0, dx):, max(0, dy):][:a.shape[0], :a.shape[1]] if dy >= 0 else \
            index[dx:, :gx.shape[1] + dy][:a.shape[0], :a.shape[1]]
        both = a & b
        rows += ia[both].tolist()
        cols += ib[both].tolist()
        weights += [cell * math.hypot(dx, dy)] * int(both.sum())
    n = int(free.sum())
    graph = coo_matrix((weights, (rows, cols)), shape=(n, n)).tocsr()

    def nearest_cell(p):
        # The segment p -> cell centre must be free too: take the nearest cell whose segment is.
        order = np.argsort(np.hypot(gx[free] - p[0], gy[free] - p[1]))
        centres = np.column_stack([gx[free], gy[free]])
        for k in order[:50]:
            if all(_segment_distance(c.center, p, centres[k]) >= c.radius for c in circles):
                return int(k), float(np.hypot(*(centres[k] - p)))
        return None, math.inf

    s, ds = nearest_cell(start)
    g, dg = nearest_cell(goal)
    if s is None or g is None:
        return math.inf
    return float(dijkstra(graph, directed=False, indices=s)[g]) + ds + dg


def _segment_distance(c, a, b):
    ab = b - a
    t = min(max(float((c - a) @ ab) / float(ab @ ab), 0.0), 1.0) if ab @ ab > 0 else 0.0
    return float(np.linalg.norm(c - (a + t * ab)))


def _random_layout(rng):
    circles = [Circle(float(rng.uniform(BOX[0], BOX[1])), float(rng.uniform(BOX[2], BOX[3])),
                      float(rng.uniform(0.2, 0.55))) for _ in range(int(rng.integers(1, 9)))]

    def free_point():
        while True:
            p = np.array([rng.uniform(BOX[0], BOX[1]), rng.uniform(BOX[2], BOX[3])])
            if all(math.hypot(p[0] - c.x, p[1] - c.y) > c.radius for c in circles):
                return p
    return circles, free_point(), free_point()


def test_free_straight_line_is_exactly_the_one_segment():
    circles = [Circle(1.0, 2.0, 0.4)]
    result = plan_path([0.0, 0.0], [2.0, 1.0], circles, BOX)
    assert result.ok and result.message == 'straight line'
    assert result.path.is_straight
    assert np.allclose(result.path.start, [0.0, 0.0]) and np.allclose(result.path.end, [2.0, 1.0])
    assert result.path.length == pytest.approx(math.sqrt(5.0), abs=1e-12)


def test_one_circle_on_the_line_gives_tangent_arc_tangent():
    # Start (-d, 0), goal (d, 0), circle of radius R at the origin: two tangents of sqrt(d^2 - R^2)
    # and the arc between the tangent points, R (pi - 2 acos(R / d)).
    d, R = 1.0, 0.5
    result = plan_path([-d, 0.0], [d, 0.0], [Circle(0.0, 0.0, R)], (-2, 2, -2, 2))
    assert result.ok
    kinds = [type(p) for p in result.path.pieces]
    assert kinds == [LinePiece, ArcPiece, LinePiece]
    expected = 2.0 * math.sqrt(d * d - R * R) + R * (math.pi - 2.0 * math.acos(R / d))
    assert result.path.length == pytest.approx(expected, abs=1e-12)
    # The arc is the top or the bottom one (a tie); it stays on the circle.
    arc = result.path.pieces[1]
    assert arc.radius == pytest.approx(R) and abs(arc.sweep) == pytest.approx(
        math.pi - 2.0 * math.acos(R / d))


def test_wall_next_to_the_circle_forces_the_other_side():
    # Box top at y = 0.3 cuts the circle's top arc: the path must go below.
    result = plan_path([-1.0, 0.0], [1.0, 0.0], [Circle(0.0, 0.0, 0.5)], (-2, 2, -2, 0.3))
    assert result.ok
    assert max(p[1] for p in result.path.sample_points(0.01)) <= 1e-9
    assert min(p[1] for p in result.path.sample_points(0.01)) == pytest.approx(-0.5, abs=1e-4)


def test_blocked_gap_goes_around_the_pair_not_between():
    circles = [Circle(1.0, 0.8, 0.415), Circle(1.0, 1.2, 0.415)]
    result = plan_path([0.0, 1.0], [2.0, 1.0], circles, BOX)
    assert result.ok
    ys = result.path.sample_points(0.01)[:, 1]
    # Around the union: over the top (y >= 1.615) or under the bottom (y <= 0.385).
    assert ys.max() >= 1.2 + 0.415 - 1e-6 or ys.min() <= 0.8 - 0.415 + 1e-6
    for c in circles:
        assert result.path.distance_to(c.center) >= c.radius - 1e-9


def test_no_path_across_a_closed_wall_of_circles():
    wall = [Circle(1.0, y, 0.3) for y in np.arange(-0.265, 2.4, 0.4)]
    result = plan_path([0.0, 1.0], [2.0, 1.0], wall, BOX)
    assert not result.ok and result.status == 'no_path'
    assert 'no collision-free path' in result.message and result.path is None


def test_goal_inside_a_safety_circle_is_refused_naming_the_obstacle():
    planner = PathPlanner((-0.5, 2.5, -0.5, 2.5), robot_radius=0.235, d_safe=0.03,
                          clearance_margin=0.05)
    obstacle = ObstacleState(x=2.0, y=1.2, radius=0.1, id=1001)
    result = planner.plan([0.0, 1.0, 0.0], [2.0, 1.0, 0.0], [obstacle])
    assert result.status == 'goal_blocked' and not result.ok
    assert 'inside its safety circle of 0.365 m' in result.message and 'id 1001' in result.message


def test_goal_in_the_clearance_margin_is_approached_straight():
    planner = PathPlanner((-0.5, 2.5, -0.5, 2.5), 0.235, 0.03, 0.05)
    # Goal 0.39 m from the centre: outside the safety circle (0.365), inside the margin (0.415).
    obstacle = ObstacleState(x=2.0, y=1.39, radius=0.1)
    result = planner.plan([0.0, 1.0], [2.0, 1.0], [obstacle])
    assert result.ok and result.goal_approach is not None
    assert np.allclose(result.path.end, [2.0, 1.0])
    last = result.path.pieces[-1]
    assert isinstance(last, LinePiece) and last.length == pytest.approx(0.415 - 0.39, abs=1e-5)


def test_start_inside_an_inflated_circle_escapes_radially_then_keeps_out():
    # Robot parked at its safety circle (0.365 m) in front of the obstacle, goal behind it.
    circle = Circle(1.0, 1.0, 0.415)
    result = plan_path([1.0 - 0.365, 1.0], [2.0, 1.0], [circle], BOX)
    assert result.ok and result.start_escape is not None
    escape = result.path.pieces[0]
    assert isinstance(escape, LinePiece)
    assert np.allclose(escape.end, [1.0 - 0.415, 1.0], atol=1e-5)   # radially out, 5 cm
    rest = PlannedPath(result.path.pieces[1:])
    assert rest.distance_to(circle.center) >= circle.radius - 1e-9


def test_start_by_a_wall_inside_a_margin_escapes_to_where_the_circle_meets_the_wall():
    # Circle (1.0, -0.3) r 0.415 crosses the wall y = -0.5 at x = 1 +- sqrt(0.415^2 - 0.2^2)
    # = 1 +- 0.36363. The start (1.3, -0.49) lies inside it; the radial way out leaves the box,
    # so the nearest free point is that crossing (1.36363, -0.5), 0.0644 m away (the old
    # candidate set had no wall points and refused: 'start_blocked').
    box = (-0.5, 2.5, -0.5, 2.5)
    result = plan_path([1.3, -0.49], [2.0, 1.0], [Circle(1.0, -0.3, 0.415)], box)
    assert result.ok and result.start_escape is not None
    crossing = 1.0 + math.sqrt(0.415 ** 2 - 0.2 ** 2)
    assert np.allclose(result.start_escape, [crossing, -0.5], atol=1e-4)
    assert result.path.pieces[0].length == pytest.approx(math.hypot(crossing - 1.3, 0.01), abs=1e-4)


def test_start_blocked_only_when_nothing_in_the_box_is_free():
    # Overlapping circles covering the whole box (its corners 0.99 m from (1, 1)).
    circles = [Circle(1.0 + 0.3 * math.cos(a), 1.0 + 0.3 * math.sin(a), 0.8)
               for a in np.linspace(0, 2 * math.pi, 6, endpoint=False)]
    circles.append(Circle(1.0, 1.0, 0.5))
    result = plan_path([1.0, 1.0], [2.2, 2.2], circles, (0.3, 1.7, 0.3, 1.7))
    assert result.status == 'start_blocked' and 'no free point' in result.message


def test_projection_and_arc_length_on_a_planned_path():
    path = plan_path([-1.0, 0.0], [1.0, 0.0], [Circle(0.0, 0.0, 0.5)], (-2, 2, -2, 2)).path
    middle = path.point_at(path.length / 2.0)          # top or bottom of the circle
    assert np.linalg.norm(middle) == pytest.approx(0.5, abs=1e-12)
    s, distance = path.project(0.5 * middle)           # half-way to the centre, on that radius
    assert distance == pytest.approx(0.25, abs=1e-9)
    assert s == pytest.approx(path.length / 2.0, abs=1e-9)
    # The centre is equally far from the whole arc: the tie goes to the smaller s (arc start).
    s, distance = path.project([0.0, 0.0])
    assert distance == pytest.approx(0.5, abs=1e-9)
    assert s == pytest.approx(math.sqrt(0.75), abs=1e-9)
    # Windowed projection stays in its window.
    s, _ = path.project([1.0, 0.0], 0.0, 0.3)
    assert s == pytest.approx(0.3)
    assert np.allclose(path.point_at(path.length), [1.0, 0.0])


def test_planner_box_is_the_arena_of_the_robot_centre_not_shrunk_again():
    # The arena bounds the robot centre (the controller's arena rows constrain the centre), so
    # the planner plans in the arena itself; shrinking it by the robot radius a second time
    # closed the corridors along the walls (issue 19).
    planner = PathPlanner((-0.5, 2.5, -0.5, 2.5), 0.235, 0.03, 0.05)
    assert planner.bounds == (-0.5, 2.5, -0.5, 2.5)
    # A goal 1 cm from the wall is planned to exactly, with no approach piece.
    result = planner.plan([0.0, 0.0], [2.49, 1.0], [])
    assert result.ok and result.goal_approach is None and result.path.is_straight
    assert np.allclose(result.path.end, [2.49, 1.0])


def test_200_random_layouts_never_enter_a_circle_nor_leave_the_box():
    rng = np.random.default_rng(11)
    found = no_path = arcs = 0
    for layout in range(200):
        circles, start, goal = _random_layout(rng)
        result = plan_path(start, goal, circles, BOX)
        assert result.status in ('ok', 'no_path'), (layout, result.status, result.message)
        grid = _grid_path_length(start, goal, circles, BOX)
        if result.status == 'no_path':
            no_path += 1
            # A real (grid) path would prove the planner wrong.
            assert math.isinf(grid), (layout, circles, start, goal)
            continue
        found += 1
        path = result.path
        assert np.allclose(path.start, start, atol=1e-12) and np.allclose(path.end, goal, atol=1e-12)
        for piece in path.pieces:
            for c in circles:
                assert piece.distance_to(c.center) >= c.radius - 1e-9, (layout, piece, c)
        assert _box_violation(path, BOX) <= 1e-9, layout
        for a, b, s in zip(path.pieces[:-1], path.pieces[1:], path.cumulative[1:-1]):
            assert np.linalg.norm(a.end - b.start) <= 1e-9, layout
            assert _angle_gap(a.heading_at(a.length), b.heading_at(0.0)) <= 1e-6, (layout, a, b)
        arcs += sum(isinstance(p, ArcPiece) for p in path.pieces)
        assert path.length >= np.linalg.norm(goal - start) - 1e-12
        assert path.length <= grid + 1e-9, (layout, path.length, grid)
    # The sample is not trivial: most layouts have a path, many bend around circles, some none.
    assert found >= 150 and arcs >= 100 and no_path >= 1, (found, no_path, arcs)
