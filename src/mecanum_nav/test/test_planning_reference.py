"""ProgressPathReference (mecanum_nav.reference): the Reference interface on a planned path, speed,
heading modes, the goal set-point at the end, and progress driven by the robot's projection."""
import math

import numpy as np
import pytest

from mecanum_nav.planning.geometry import ArcPiece, Circle, LinePiece, PlannedPath
from mecanum_nav.planning.visibility import plan_path
from mecanum_nav.reference import (ProgressPathReference, Reference, SightReference,
                                   free_sight)


def _l_path():
    # 1 m along +x, a quarter circle of radius 0.5 to the left, 1 m along +y: length 2 + pi/4.
    return PlannedPath([LinePiece([0, 0], [1, 0]), ArcPiece([1, 0.5], 0.5, -0.5 * math.pi, 0.5 * math.pi),
                        LinePiece([1.5, 0.5], [1.5, 1.5])])


def test_time_parameterised_without_advance_and_ends_at_the_goal_pose():
    ref = ProgressPathReference(_l_path(), speed=0.2, goal_heading=0.3, t_start=1.0)
    assert isinstance(ref, Reference)
    assert np.allclose(ref.pose_at(0.0), [0.0, 0.0, 0.3])     # before t_start: the first point
    assert np.allclose(ref.pose_at(3.5), [0.5, 0.0, 0.3])     # 2.5 s * 0.2 m/s = 0.5 m
    length = 2.0 + math.pi / 4.0
    assert ref.duration() == pytest.approx(1.0 + length / 0.2)
    assert np.allclose(ref.pose_at(100.0), [1.5, 1.5, 0.3])
    assert np.allclose(ref.final_pose(), [1.5, 1.5, 0.3])
    assert ref.is_finished(ref.duration()) and not ref.is_finished(ref.duration() - 0.1)
    samples = ref.sample(1.0, 0.1, 21)
    assert samples.shape == (21, 3)
    steps = np.linalg.norm(np.diff(samples[:, :2], axis=0), axis=1)
    assert np.allclose(steps, 0.02, atol=1e-12)               # speed 0.2 m/s, Ts 0.1 s
    # One constant heading (bit-identical: the controller's set-point fast path), the goal's.
    assert np.all(samples[:, 2] == samples[0, 2]) and samples[0, 2] == pytest.approx(0.3)


@pytest.mark.parametrize('t0', [0.0, 1.0, 5.0, 11.0, 30.0])
def test_sampling_in_one_pass_equals_pose_by_pose(t0):
    """The MPC's reference each step (``sample``, path points in one pass through
    ``PlannedPath.points_at``) is the poses ``pose_at`` gives one by one, across pieces, before
    the start and past the end."""
    ref = ProgressPathReference(_l_path(), speed=0.2, goal_heading=0.3, t_start=1.0)
    ref.advance(2.0, (0.2, 0.01, 0.0))
    one_by_one = np.array([ref.pose_at(t0 + 0.1 * i) for i in range(21)])
    assert np.allclose(ref.sample(t0, 0.1, 21), one_by_one, atol=1e-12)
    path = _l_path()
    s = np.linspace(-0.5, path.length + 0.5, 57)
    assert np.allclose(path.points_at(s), [path.point_at(v) for v in s], atol=1e-12)


def test_tangent_heading_is_continuous_and_turns_to_the_goal_heading_at_the_end():
    ref = ProgressPathReference(_l_path(), speed=0.2, goal_heading=math.pi, heading='tangent',
                                tangent_blend_m=0.3)
    headings = np.unwrap([ref.pose_at(t)[2] for t in np.arange(0.0, 20.0, 0.05)])
    assert np.max(np.abs(np.diff(headings))) < 0.06           # no jump (0.2 m/s * 0.05 s on r 0.5: 0.02 rad)
    assert ref.pose_at(2.0)[2] == pytest.approx(0.0)          # first line: +x
    assert ref.pose_at(11.0)[2] == pytest.approx(0.5 * math.pi)  # last line, before the blend
    assert abs(ref.pose_at(100.0)[2]) == pytest.approx(math.pi)


def test_advance_anchors_the_reference_at_the_robot_projection():
    ref = ProgressPathReference(_l_path(), speed=0.2, goal_heading=0.0)
    # The robot was held back: at t = 10 s it is at x = 0.4 (wall clock alone would be at 2 m).
    s, off = ref.advance(10.0, [0.4, 0.05, 0.0])
    assert s == pytest.approx(0.4) and off == pytest.approx(0.05)
    assert np.allclose(ref.pose_at(10.0)[:2], [0.4, 0.0])
    assert np.allclose(ref.pose_at(11.0)[:2], [0.6, 0.0])     # then at speed from there
    assert ref.duration() == pytest.approx(10.0 + (2.0 + math.pi / 4.0 - 0.4) / 0.2)


def test_projection_window_never_jumps_to_a_far_part_of_the_path():
    # A hairpin: out along y = 0, back along y = 0.4. A robot near the start of the outbound leg
    # is close to the end of the return leg too, but the window keeps it on the outbound one.
    hairpin = PlannedPath([LinePiece([0, 0], [2, 0]), ArcPiece([2, 0.2], 0.2, -0.5 * math.pi, math.pi),
                           LinePiece([2, 0.4], [0, 0.4])])
    ref = ProgressPathReference(hairpin, speed=0.2, goal_heading=0.0, window_back_m=0.3,
                                window_ahead_m=0.5)
    s, _ = ref.advance(0.5, [0.1, 0.25, 0.0])                 # nearer to the return leg
    assert s == pytest.approx(0.1)


def test_backwards_within_the_window_when_the_robot_was_pushed_back():
    ref = ProgressPathReference(_l_path(), speed=0.2, goal_heading=0.0, window_back_m=0.3)
    ref.advance(0.0, [0.8, 0.0, 0.0])
    s, _ = ref.advance(0.1, [0.6, 0.0, 0.0])
    assert s == pytest.approx(0.6)
    s, _ = ref.advance(0.2, [0.0, 0.0, 0.0])                  # 0.6 m back: clamped to the window
    assert s == pytest.approx(0.3)


def test_speed_stays_below_v_max_along_a_planned_path():
    path = plan_path([0.0, 1.0], [2.0, 1.0], [Circle(1.0, 1.0, 0.4)], (-0.3, 2.3, -0.3, 2.3)).path
    ref = ProgressPathReference(path, speed=0.8 * 0.26, goal_heading=0.0)
    samples = ref.sample(0.0, 0.1, 200)
    speeds = np.linalg.norm(np.diff(samples[:, :2], axis=0), axis=1) / 0.1
    assert np.all(speeds <= 0.8 * 0.26 + 1e-9) and speeds.max() > 0.8 * 0.26 - 1e-3


@pytest.mark.parametrize('kwargs,message', [
    (dict(speed=0.0), 'speed'), (dict(heading='sideways'), 'heading'),
    (dict(goal_heading=math.nan), 'goal_heading'), (dict(window_back_m=-1.0), 'window_back_m'),
])
def test_bad_arguments_are_refused(kwargs, message):
    args = dict(path=_l_path(), speed=0.2, goal_heading=0.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        ProgressPathReference(**args)


# -- line of sight (SightReference) ------------------------------------------------------------

def _corner_path():
    """(0, 0) -> (2, 0) -> (2, 2): an L with its corner at (2, 0)."""
    return PlannedPath([LinePiece([0, 0], [2, 0]), LinePiece([2, 0], [2, 2])])


def test_free_sight_blocks_a_disc_across_the_segment_and_not_one_beside_it():
    points = np.array([[2.0, 0.0], [2.0, 2.0]])
    # A disc at (1, 0.5) is 0.5 m from the x axis and, from the diagonal
    # (0,0)-(2,2) at distance |1 - 0.5| / sqrt(2) = 0.354 m > 0.3: free; radius 0.4: blocked.
    assert free_sight([0, 0], points, [[1.0, 0.5]], [0.3]).tolist() == [True, True]
    assert free_sight([0, 0], points, [[1.0, 0.5]], [0.4]).tolist() == [True, False]
    assert free_sight([0, 0], points, np.zeros((0, 2)), np.zeros(0)).tolist() == [True, True]


def test_free_sight_lets_the_robot_leave_a_disc_it_stands_in_but_not_go_deeper():
    # Robot 0.2 m from a disc centre of radius 0.3 (inside its margin).
    assert free_sight([0.2, 0.0], [[1.0, 0.0]], [[0.0, 0.0]], [0.3]).tolist() == [True]
    assert free_sight([0.2, 0.0], [[-1.0, 0.0]], [[0.0, 0.0]], [0.3]).tolist() == [False]


def test_sight_target_is_the_corner_when_the_leg_beyond_is_hidden():
    base = ProgressPathReference(_corner_path(), 0.2, 0.0)
    # A post at (1.6, 0.6), inflated radius 0.5: hides (2, y) for y > ~0.1 from (0, 0) and
    # leaves the first leg free (0.6 m > 0.5 m from it).
    ref = SightReference(base, [0.0, 0.0], (np.array([[1.6, 0.6]]), np.array([0.5])), 0.25)
    # (2, 0.1) is 0.519 m from the post's centre line, (2, 0.15) 0.479 m: the target is (2, 0.1).
    assert ref.target_s == pytest.approx(2.1) and not ref.goal_in_sight
    np.testing.assert_allclose(ref.target, [2.0, 0.1], atol=1e-12)
    x_ref = ref.sample(0.0, 0.1, 21)
    # The robot needs ~2 m / 0.25 m/s = 8 s to reach the target: every step of a 2 s horizon
    # holds the target, at the goal heading.
    np.testing.assert_allclose(x_ref[:, :2], np.tile(ref.target, (21, 1)))
    np.testing.assert_allclose(x_ref[:, 2], 0.0)


def test_sight_reference_runs_on_past_a_near_target_at_speed():
    base = ProgressPathReference(_corner_path(), 0.2, math.pi / 2)
    base.advance(20.0, [1.5, 0.0])   # anchor s = 1.5 (the window has run far enough)
    # Post (1.6, 0.6), inflated radius 0.38: from (1.5, 0) the point (2, 0.40) is 0.406 m from
    # it, (2, 0.45) 0.379 m: the target is (2, 0.4), 0.640 m away, at s = 2.4.
    ref = SightReference(base, [1.5, 0.0], (np.array([[1.6, 0.6]]), np.array([0.38])), 0.25)
    assert ref.target_s == pytest.approx(2.4)
    np.testing.assert_allclose(ref.target, [2.0, 0.4], atol=1e-12)
    x_ref = ref.sample(20.0, 0.1, 41)
    # The target until the robot could be there at 0.25 m/s (step 26), then along the leg.
    expected_y = 0.4 + np.maximum(0.025 * np.arange(41) - math.hypot(0.5, 0.4), 0.0)
    np.testing.assert_allclose(x_ref[:, 1], expected_y, atol=1e-12)
    np.testing.assert_allclose(x_ref[:, 0], 2.0, atol=1e-12)
    np.testing.assert_allclose(x_ref[:, 2], math.pi / 2)
    assert x_ref[25, 1] == pytest.approx(0.4) and x_ref[40, 1] > 0.75


def test_sight_reference_is_the_bare_goal_once_the_goal_is_in_sight():
    base = ProgressPathReference(_corner_path(), 0.2, 1.0)
    base.advance(20.0, [2.0, 0.3])
    ref = SightReference(base, [2.0, 0.3], (np.array([[1.0, 1.0]]), np.array([0.3])), 0.25)
    assert ref.goal_in_sight
    np.testing.assert_allclose(ref.sample(3.0, 0.1, 5), np.tile([2.0, 2.0, 1.0], (5, 1)))
    np.testing.assert_allclose(ref.final_pose(), [2.0, 2.0, 1.0])


def test_sight_reference_falls_back_to_the_progress_reference_when_nothing_is_in_sight():
    base = ProgressPathReference(_corner_path(), 0.2, 0.0)
    base.advance(20.0, [1.0, 0.0])
    # Robot pushed 0.4 m off the path, a disc (1, -0.2) of radius 0.15 hides every path point
    # within 0.45 m ahead of its projection (1, 0), the first tried.
    ref = SightReference(base, [1.0, -0.4], (np.array([[1.0, -0.2]]), np.array([0.15])), 0.25)
    assert ref.target_s is None
    np.testing.assert_allclose(ref.sample(20.5, 0.1, 4), base.sample(20.5, 0.1, 4))
