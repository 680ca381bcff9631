"""Set-point and path references: timing, headings, wrapping, validation."""
import math

import numpy as np
import pytest

from mecanum_nav.reference import PathReference, SetpointReference


def test_setpoint_repeats_goal_and_wraps_heading():
    ref = SetpointReference([2.0, 2.0, 3 * math.pi])
    s = ref.sample(5.0, 0.1, 4)
    assert s.shape == (4, 3)
    np.testing.assert_allclose(s, [[2.0, 2.0, math.pi]] * 4)
    assert ref.duration() == math.inf and not ref.is_finished(1e9)
    np.testing.assert_allclose(ref.final_pose(), [2.0, 2.0, math.pi])


@pytest.mark.parametrize('goal', [[1.0, 2.0], [1.0, float('nan'), 0.0], [[1, 2, 3]] * 2])
def test_setpoint_rejects_bad_goal(goal):
    with pytest.raises(ValueError, match='goal_pose'):
        SetpointReference(goal)


def test_line_constant_speed_and_tangent_heading():
    ref = PathReference.line([0.0, 0.0], [1.0, 1.0], speed=0.25)
    length = math.sqrt(2.0)
    assert ref.duration() == pytest.approx(length / 0.25)
    p = ref.pose_at(2.0)  # 0.5 m along the diagonal
    np.testing.assert_allclose(p, [0.5 / math.sqrt(2), 0.5 / math.sqrt(2), math.pi / 4], atol=1e-12)
    np.testing.assert_allclose(ref.pose_at(-1.0)[:2], [0, 0])
    np.testing.assert_allclose(ref.pose_at(100.0)[:2], [1, 1])
    assert ref.is_finished(ref.duration()) and not ref.is_finished(1.0)


def test_square_corners_headings_and_closure():
    ref = PathReference.square([0.0, 0.0], side=1.0, speed=0.5)
    assert ref.duration() == pytest.approx(8.0)
    np.testing.assert_allclose(ref.pose_at(1.0), [0.5, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(ref.pose_at(3.0), [1.0, 0.5, math.pi / 2], atol=1e-12)
    np.testing.assert_allclose(ref.pose_at(5.0), [0.5, 1.0, math.pi], atol=1e-12)
    np.testing.assert_allclose(ref.pose_at(7.0), [0.0, 0.5, -math.pi / 2], atol=1e-12)
    np.testing.assert_allclose(ref.final_pose()[:2], [0.0, 0.0], atol=1e-12)


def test_square_clockwise_from_other_corner_fixed_heading():
    ref = PathReference.square([0.5, 0.5], side=1.0, speed=1.0, heading=0.3, start_corner=2,
                               ccw=False)
    np.testing.assert_allclose(ref.pose_at(0.0), [1.5, 1.5, 0.3], atol=1e-12)
    np.testing.assert_allclose(ref.pose_at(0.5), [1.5, 1.0, 0.3], atol=1e-12)  # down first


def test_fixed_heading_mode_is_zero():
    ref = PathReference.waypoints([[0, 0], [0, 1]], speed=1.0, heading='fixed')
    assert ref.pose_at(0.5)[2] == 0.0


def test_t_start_delays_the_path():
    ref = PathReference.line([0, 0], [1, 0], speed=0.5, t_start=2.0)
    np.testing.assert_allclose(ref.pose_at(2.0)[:2], [0, 0])
    np.testing.assert_allclose(ref.pose_at(3.0)[:2], [0.5, 0])
    assert ref.duration() == pytest.approx(4.0)


def test_circle_stays_on_radius_and_sample_shape():
    ref = PathReference.circle([1.0, 1.0], 0.5, speed=0.2, n_points=200)
    s = ref.sample(0.0, 0.1, 50)
    assert s.shape == (50, 3)
    r = np.linalg.norm(s[:, :2] - [1.0, 1.0], axis=1)
    assert np.all(r <= 0.5 + 1e-12) and np.all(r >= 0.5 * math.cos(math.pi / 200) - 1e-12)
    assert np.all(np.abs(s[:, 2]) <= math.pi)


def test_heading_wrapped_on_westward_segment():
    ref = PathReference.waypoints([[1, 0], [0, 0]], speed=1.0)
    assert ref.pose_at(0.5)[2] == pytest.approx(math.pi)


def test_repeated_waypoints_are_dropped():
    ref = PathReference.waypoints([[0, 0], [0, 0], [1, 0]], speed=1.0)
    assert ref.length == pytest.approx(1.0)
    assert ref.pose_at(0.0)[2] == 0.0


@pytest.mark.parametrize('kwargs, match', [
    (dict(points=[[0, 0]], speed=1.0), 'points'),
    (dict(points=[[0, 0], [1, float('inf')]], speed=1.0), 'points'),
    (dict(points=[[0, 0], [1, 0]], speed=0.0), 'speed'),
    (dict(points=[[0, 0], [1, 0]], speed=1.0, heading='sideways'), 'heading'),
    (dict(points=[[0, 0], [0, 0]], speed=1.0), 'coincide'),
])
def test_path_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PathReference(**kwargs)


def test_square_and_circle_validation():
    with pytest.raises(ValueError, match='side'):
        PathReference.square([0, 0], -1.0, 0.2)
    with pytest.raises(ValueError, match='start_corner'):
        PathReference.square([0, 0], 1.0, 0.2, start_corner=5)
    with pytest.raises(ValueError, match='radius'):
        PathReference.circle([0, 0], 0.0, 0.2)
