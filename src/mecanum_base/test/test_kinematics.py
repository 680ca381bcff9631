"""Unit tests of the Mecanum kinematics: round trips, sign patterns, saturation, validation."""
import math

import numpy as np
import pytest

from mecanum_base.kinematics import (MecanumGeometry, forward_kinematics, from_motor,
                                     integrate_body_twist, inverse_kinematics, limit_acceleration,
                                     saturate, to_motor, wrap_angle)

GEOM = MecanumGeometry(wheel_radius_m=0.05, half_wheelbase_m=0.1, half_track_m=0.15,
                       max_wheel_speed_rad_s=10.0).validate()   # k = 0.25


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
    geom = MecanumGeometry(wheel_directions=[1, -1, 1, -1]).validate()
    np.testing.assert_allclose(to_motor(geom, [1, 2, 3, 4]), [1, -2, 3, -4])
    np.testing.assert_allclose(from_motor(geom, to_motor(geom, [1, 2, 3, 4])), [1, 2, 3, 4])


@pytest.mark.parametrize('field,value', [
    ('wheel_radius_m', 0.0), ('wheel_radius_m', -0.04), ('wheel_radius_m', float('nan')),
    ('half_wheelbase_m', 0.0), ('half_track_m', -1.0), ('max_wheel_speed_rad_s', 0.0),
    ('max_wheel_accel_rad_s2', -1.0), ('wheel_radius_m', float('inf'))])
def test_bad_geometry_rejected_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        MecanumGeometry(**{field: value}).validate()


@pytest.mark.parametrize('dirs', [[1, 1, 1], [1, 0, 1, 1], [1, 2, 1, 1], 'forward', [True, 1, 1, 1]])
def test_bad_wheel_directions_rejected_by_name(dirs):
    with pytest.raises(ValueError, match='wheel_directions'):
        MecanumGeometry(wheel_directions=dirs).validate()


def test_from_dict_rejects_unknown_and_non_numeric_keys():
    with pytest.raises(ValueError, match='wheel_radius'):
        MecanumGeometry.from_dict({'wheel_radius': 0.04})
    with pytest.raises(ValueError, match='half_track_m'):
        MecanumGeometry.from_dict({'half_track_m': 'wide'})
    geom = MecanumGeometry.from_dict({'wheel_radius_m': 0.05, 'wheel_directions': [1, -1, 1, -1]})
    assert geom.wheel_radius_m == 0.05 and geom.wheel_directions == (1, -1, 1, -1)


def test_defaults_describe_the_paper_platform():
    geom = MecanumGeometry().validate()
    # Wheels inside the 340 x 320 mm frame.
    assert 2 * geom.half_wheelbase_m < 0.34 and 2 * geom.half_track_m < 0.32
    # The paper's v_max = 0.26 m/s with omega_max = 1.8 rad/s is reachable without saturation.
    _, factor = saturate(inverse_kinematics(geom, 0.26, 0.0, 1.8), geom.max_wheel_speed_rad_s)
    assert factor == 1.0


def test_integrate_straight_and_arc_exactly():
    assert integrate_body_twist(1.0, 2.0, math.pi / 2, 0.2, 0.0, 0.0, 1.0) == pytest.approx(
        (1.0, 2.2, math.pi / 2))
    # Strafe left while heading +x: y grows.
    assert integrate_body_twist(0.0, 0.0, 0.0, 0.0, 0.2, 0.0, 1.0) == pytest.approx((0.0, 0.2, 0.0))
    # Quarter circle of radius 1: v = 1, w = 1 for pi/2 s from heading 0 ends at (1, 1, pi/2).
    x, y, th = integrate_body_twist(0.0, 0.0, 0.0, 1.0, 0.0, 1.0, math.pi / 2)
    assert (x, y, th) == pytest.approx((1.0, 1.0, math.pi / 2))
    # Many small steps agree with one big one.
    state = (0.0, 0.0, 0.0)
    for _ in range(1000):
        state = integrate_body_twist(*state, 0.3, -0.1, 0.7, 0.003)
    assert state == pytest.approx(integrate_body_twist(0.0, 0.0, 0.0, 0.3, -0.1, 0.7, 3.0))


def test_wrap_angle_range():
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
