"""Unit tests of the Mecanum kinematics: round trips, sign patterns, saturation, the wheel-speed
polytope."""
import dataclasses
import itertools

import numpy as np
import pytest

from mecanum_base.kinematics import (MecanumGeometry, forward_kinematics, from_motor,
                                     inverse_kinematics, limit_acceleration, saturate, to_motor,
                                     wheel_speed_limits_rows, wheel_speed_matrix)

GEOM = MecanumGeometry(wheel_radius_m=0.05, half_wheelbase_m=0.1, half_track_m=0.15,
                       max_wheel_speed_rad_s=10.0, max_wheel_accel_rad_s2=0.0)   # k = 0.25


def test_ik_then_fk_is_identity_on_random_twists():
    rng = np.random.default_rng(42)
    for _ in range(200):
        twist = rng.uniform(-1.0, 1.0, 3) * np.array([0.5, 0.5, 2.0])
        back = forward_kinematics(GEOM, inverse_kinematics(GEOM, *twist))
        np.testing.assert_allclose(back, twist, atol=1e-12)


def test_fk_is_least_squares_inverse_of_ik():
    jacobian = np.column_stack([inverse_kinematics(GEOM, *e) for e in np.eye(3)])
    pinv = np.linalg.pinv(jacobian)
    w = np.array([1.0, -2.0, 3.5, 0.25])
    np.testing.assert_allclose(forward_kinematics(GEOM, w), pinv @ w, atol=1e-12)


def test_pure_forward_turns_all_wheels_forward_equally():
    np.testing.assert_allclose(inverse_kinematics(GEOM, 0.2, 0.0, 0.0), [4.0, 4.0, 4.0, 4.0])


def test_pure_strafe_left_pattern():
    # vy = 0.2 m/s, r = 0.05: FL and RR backwards, FR and RL forwards at 4 rad/s.
    np.testing.assert_allclose(inverse_kinematics(GEOM, 0.0, 0.2, 0.0), [-4.0, 4.0, 4.0, -4.0])


def test_pure_ccw_rotation_pattern():
    # w = 1 rad/s, k = 0.25 m, r = 0.05 m: left wheels back, right wheels forward at 5 rad/s.
    np.testing.assert_allclose(inverse_kinematics(GEOM, 0.0, 0.0, 1.0), [-5.0, 5.0, -5.0, 5.0])


def test_fk_of_hand_computed_wheels():
    # FL=1, FR=2, RL=3, RR=4 rad/s: vx = 0.05/4*10, vy = 0.05/4*(-1+2+3-4), w = 0.05/1*(-1+2-3+4)
    np.testing.assert_allclose(forward_kinematics(GEOM, [1, 2, 3, 4]), [0.125, 0.0, 0.1])


def test_saturation_keeps_direction_and_caps_fastest_wheel_exactly():
    wheels = inverse_kinematics(GEOM, 0.4, 0.3, 1.0)     # fastest: FR = (0.4+0.3+0.25)/0.05 = 19
    out, factor = saturate(wheels, 10.0)
    assert factor == pytest.approx(10.0 / 19.0)
    assert np.max(np.abs(out)) == pytest.approx(10.0, abs=1e-12)
    twist_in = np.array([0.4, 0.3, 1.0])
    twist_out = forward_kinematics(GEOM, out)
    np.testing.assert_allclose(twist_out, twist_in * factor, atol=1e-12)
    # Same direction: parallel and same sense.
    assert np.dot(twist_out, twist_in) > 0
    np.testing.assert_allclose(np.cross(twist_out, twist_in), 0.0, atol=1e-12)


def test_saturation_leaves_feasible_command_untouched():
    wheels = inverse_kinematics(GEOM, 0.1, -0.1, 0.2)
    out, factor = saturate(wheels, 10.0)
    assert factor == 1.0
    np.testing.assert_array_equal(out, wheels)


def test_acceleration_limit_scales_change_uniformly():
    out, limited = limit_acceleration([0, 0, 0, 0], [10, -5, 2, 0], max_accel=50.0, dt=0.02)
    assert limited
    np.testing.assert_allclose(out, [1.0, -0.5, 0.2, 0.0])
    out, limited = limit_acceleration([0, 0, 0, 0], [0.5, 0, 0, 0], max_accel=50.0, dt=0.02)
    assert not limited
    np.testing.assert_allclose(out, [0.5, 0, 0, 0])
    out, limited = limit_acceleration([0, 0, 0, 0], [10, 0, 0, 0], max_accel=0.0, dt=0.02)
    assert not limited and out[0] == 10


def test_motor_polarity_flips_only_marked_wheels():
    geom = dataclasses.replace(GEOM, wheel_directions=(1, -1, 1, -1))
    np.testing.assert_allclose(to_motor(geom, [1, 2, 3, 4]), [1, -2, 3, -4])
    np.testing.assert_allclose(from_motor(geom, to_motor(geom, [1, 2, 3, 4])), [1, 2, 3, 4])


def test_wheel_speed_matrix_is_inverse_kinematics():
    twist = np.array([0.3, -0.2, 0.7])
    np.testing.assert_allclose(wheel_speed_matrix(GEOM) @ twist, inverse_kinematics(GEOM, *twist))


def _polytope_vertices(rows, bounds):
    """Every point where three linearly independent faces meet and no face is violated."""
    vertices = []
    for trio in itertools.combinations(range(len(rows)), 3):
        face_rows = rows[list(trio)]
        if abs(np.linalg.det(face_rows)) < 1e-9:
            continue
        point = np.linalg.solve(face_rows, bounds[list(trio)])
        if np.all(rows @ point <= bounds + 1e-9) and not any(
                np.allclose(point, v, atol=1e-9) for v in vertices):
            vertices.append(point)
    return vertices


def test_wheel_speed_limits_rows_shape_order_and_bounds():
    rows, bounds = wheel_speed_limits_rows(GEOM)
    assert rows.shape == (8, 3) and bounds.shape == (8,)
    np.testing.assert_array_equal(bounds, np.full(8, 10.0))
    # Row i is +wheel i, row i + 4 is -wheel i (FL, FR, RL, RR), in rad/s per unit of twist.
    np.testing.assert_allclose(rows[:4], wheel_speed_matrix(GEOM))
    np.testing.assert_allclose(rows[4:], -wheel_speed_matrix(GEOM))
    # FL = (vx - vy - k w) / r with r = 0.05, k = 0.25: row [20, -20, -5].
    np.testing.assert_allclose(rows[0], [20.0, -20.0, -5.0])


def test_every_vertex_of_the_wheel_speed_polytope_puts_the_wheels_at_the_limit():
    rows, bounds = wheel_speed_limits_rows(GEOM)
    vertices = _polytope_vertices(rows, bounds)
    # The wheel speeds are tied by w_FL + w_RR = w_FR + w_RL (both 2 vx / r), so the 8 faces
    # bound an octahedron in twist space: 6 vertices, each with all four wheels at +-w_max.
    assert len(vertices) == 6
    for vertex in vertices:
        speeds = np.abs(inverse_kinematics(GEOM, *vertex))
        assert np.max(speeds) == pytest.approx(10.0, abs=1e-9)
        np.testing.assert_allclose(speeds, 10.0, atol=1e-9)
        _, factor = saturate(inverse_kinematics(GEOM, *vertex), 10.0)
        assert factor == pytest.approx(1.0, abs=1e-12)
        _, factor = saturate(inverse_kinematics(GEOM, *(1.01 * vertex)), 10.0)
        assert factor < 1.0
    # Hand-computed vertices: full speed ahead r w = 0.5 m/s, strafe 0.5 m/s, spin r w / k = 2 rad/s.
    for expected in ([0.5, 0, 0], [-0.5, 0, 0], [0, 0.5, 0], [0, -0.5, 0], [0, 0, 2.0],
                     [0, 0, -2.0]):
        assert any(np.allclose(v, expected, atol=1e-9) for v in vertices), expected


def test_polytope_membership_is_exactly_no_saturation():
    rows, bounds = wheel_speed_limits_rows(GEOM)
    rng = np.random.default_rng(7)
    for twist in rng.uniform(-1.0, 1.0, (500, 3)) * np.array([0.8, 0.8, 3.0]):
        inside = bool(np.all(rows @ twist <= bounds))
        _, factor = saturate(inverse_kinematics(GEOM, *twist), GEOM.max_wheel_speed_rad_s)
        assert inside == (factor == 1.0)
