"""Kinematics of paper eq. 3 and the angle helpers, against hand-computed values."""
import math

import numpy as np
import pytest

from mecanum_nav.model import (angle_difference, body_to_world, end_position, euler_step, rollout,
                               rotation, step_heading, step_kinematics, unwrap_relative,
                               world_to_body, wrap_angle)


@pytest.mark.parametrize('a, expected', [
    (0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi, math.pi),
    (2 * math.pi, 0.0), (-0.5, -0.5), (4.0, 4.0 - 2 * math.pi), (-4.0, -4.0 + 2 * math.pi),
    (7 * math.pi / 2, -math.pi / 2)])
def test_wrap_angle_into_minus_pi_pi(a, expected):
    assert wrap_angle(a) == pytest.approx(expected, abs=1e-12)


def test_wrap_angle_array():
    out = wrap_angle(np.array([-math.pi, 0.0, 2 * math.pi + 0.1]))
    np.testing.assert_allclose(out, [math.pi, 0.0, 0.1], atol=1e-12)


def test_angle_difference_takes_short_way():
    assert angle_difference(math.pi, -math.pi + 0.01) == pytest.approx(-0.01, abs=1e-12)
    assert angle_difference(-math.pi + 0.01, math.pi) == pytest.approx(0.01, abs=1e-12)


def test_unwrap_relative_goal_at_pi_from_minus_pi():
    ref = unwrap_relative([math.pi, math.pi, math.pi], -math.pi + 0.01)
    np.testing.assert_allclose(ref, [-math.pi] * 3, atol=1e-12)


def test_unwrap_relative_follows_jumps_continuously():
    seq = [3.0, -3.0, -2.9]  # crosses pi between the first two
    ref = unwrap_relative(seq, 3.0 + 4 * math.pi)
    np.testing.assert_allclose(np.diff(ref), [2 * math.pi - 6.0, 0.1], atol=1e-12)
    assert ref[0] == pytest.approx(3.0 + 4 * math.pi)


def test_rotation_matrix_by_hand():
    R = rotation(math.pi / 2)
    np.testing.assert_allclose(R, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)


def test_euler_step_hand_values():
    # Heading 90 deg: forward motion is +y in the map, lateral (left) motion is -x.
    x1 = euler_step([1.0, 2.0, math.pi / 2], [0.2, 0.1, 0.5], 0.1)
    np.testing.assert_allclose(x1, [1.0 - 0.01, 2.0 + 0.02, math.pi / 2 + 0.05], atol=1e-12)


def test_step_kinematics_hand_values():
    # Heading 90 deg, turning at 0.5 rad/s: the displacement is rotated by 90 deg + 0.025 rad.
    x1 = step_kinematics([1.0, 2.0, math.pi / 2], [0.2, 0.1, 0.5], 0.1)
    phi = math.pi / 2 + 0.025
    expected = [1.0 + 0.1 * (0.2 * math.cos(phi) - 0.1 * math.sin(phi)),
                2.0 + 0.1 * (0.2 * math.sin(phi) + 0.1 * math.cos(phi)), math.pi / 2 + 0.05]
    np.testing.assert_allclose(x1, expected, atol=1e-12)
    np.testing.assert_allclose(x1, rollout([1.0, 2.0, math.pi / 2], [[0.2, 0.1, 0.5]], 0.1)[1],
                               atol=1e-12)


def test_body_world_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(20):
        theta, u = rng.uniform(-4, 4), rng.normal(size=3)
        np.testing.assert_allclose(world_to_body(theta, body_to_world(theta, u)), u, atol=1e-12)


def test_forward_then_backward_returns_to_start():
    x = np.array([0.3, -0.2, 2.0])
    u = np.array([0.2, -0.1, 0.0])
    x1 = step_kinematics(x, u, 0.1)
    x2 = step_kinematics(x1, -u, 0.1)
    np.testing.assert_allclose(x2, x, atol=1e-12)


def test_rollout_matches_repeated_midpoint_steps():
    rng = np.random.default_rng(1)
    x0, U = rng.normal(size=3), rng.normal(size=(15, 3))
    X = rollout(x0, U, 0.1)
    x = x0.copy()
    assert X.shape == (16, 3)
    for k in range(15):
        np.testing.assert_allclose(X[k], x, atol=1e-12)
        assert step_heading(x[2], U[k, 2], 0.1) == pytest.approx(x[2] + 0.05 * U[k, 2])
        x = step_kinematics(x, U[k], 0.1)
    np.testing.assert_allclose(X[-1], x, atol=1e-12)


def test_the_midpoint_step_follows_the_arc_a_turning_robot_drives():
    # 0.26 m/s forward while turning at 1.8 rad/s for one 0.1 s step from (0, 0, 0): the wheels
    # drive an arc of radius 0.26 / 1.8 m; its end is (r sin 0.18, r (1 - cos 0.18)).
    radius, angle = 0.26 / 1.8, 0.18
    arc = np.array([radius * math.sin(angle), radius * (1.0 - math.cos(angle))])
    midpoint = rollout([0.0, 0.0, 0.0], [[0.26, 0.0, 1.8]], 0.1)[1, :2]
    euler = euler_step([0.0, 0.0, 0.0], [0.26, 0.0, 1.8], 0.1)[:2]
    # Euler misses by v Ts (omega Ts) / 2 = 2.3 mm sideways; the midpoint chord by 35 um along
    # the chord (1 - sinc(omega Ts / 2) = (omega Ts)^2 / 24 of it).
    assert np.linalg.norm(euler - arc) == pytest.approx(0.026 * 0.09, rel=0.01)
    assert np.linalg.norm(midpoint - arc) == pytest.approx(0.026 * 0.18 ** 2 / 24, rel=0.01)


def test_end_position_is_the_last_rollout_point():
    # Hand-computed: 1 s at 0.2 m/s forward from heading pi/2 (straight up in y), then 1 s at
    # 0.1 m/s lateral (body left = -x in the map) with no rotation: ends at (-0.1, 0.2).
    U = np.array([[0.2, 0.0, 0.0]] * 10 + [[0.0, 0.1, 0.0]] * 10)
    x, y = end_position([0.0, 0.0, math.pi / 2], U, 0.1)
    assert x == pytest.approx(-0.1, abs=1e-12) and y == pytest.approx(0.2, abs=1e-12)
    rng = np.random.default_rng(4)
    x0, U = rng.normal(size=3), rng.normal(size=(20, 3))
    np.testing.assert_allclose(end_position(x0, U, 0.1), rollout(x0, U, 0.1)[-1, :2],
                               atol=1e-12)
