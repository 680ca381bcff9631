"""ProgressPathReference (mecanum_nav.reference): the Reference interface on a planned path, speed,
heading modes, the goal set-point at the end, and progress driven by the robot's projection."""
import math

import numpy as np
import pytest

from mecanum_nav.planning.geometry import ArcPiece, Circle, LinePiece, PlannedPath
from mecanum_nav.planning.visibility import plan_path
from mecanum_nav.reference import ProgressPathReference, Reference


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
