"""Unit tests of the shared angle and pose conversions, against hand-computed values."""
import math

import numpy as np
import pytest

from mecanum_common.conversions import (angle_difference, integrate_body_twist, quaternion_to_yaw,
                                        wrap_angle, yaw_to_quaternion)


@pytest.mark.parametrize('angle, expected', [
    (0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi, math.pi),
    (2 * math.pi + 0.1, 0.1), (-0.1, -0.1), (-2 * math.pi - 0.1, -0.1)])
def test_wrap_angle_into_half_open_interval(angle, expected):
    assert wrap_angle(angle) == pytest.approx(expected, abs=1e-12)
    assert isinstance(wrap_angle(angle), float)


def test_wrap_angle_arrays():
    out = wrap_angle(np.array([-math.pi, 0.5, 7.0]))
    np.testing.assert_allclose(out, [math.pi, 0.5, 7.0 - 2 * math.pi])


def test_angle_difference_is_shortest():
    assert angle_difference(math.pi - 0.1, -math.pi + 0.1) == pytest.approx(-0.2)
    assert angle_difference(0.1, 0.3) == pytest.approx(-0.2)


@pytest.mark.parametrize('yaw', [0.0, 0.3, -2.0, math.pi])
def test_quaternion_round_trip(yaw):
    q = yaw_to_quaternion(yaw)
    assert q[0] == 0.0 and q[1] == 0.0 and q[2] ** 2 + q[3] ** 2 == pytest.approx(1.0)
    assert wrap_angle(quaternion_to_yaw(*q)) == pytest.approx(wrap_angle(yaw))


def test_quaternion_of_quarter_turn():
    assert yaw_to_quaternion(math.pi / 2) == pytest.approx((0, 0, math.sqrt(0.5), math.sqrt(0.5)))


def test_bad_quaternion_gives_nan():
    assert math.isnan(quaternion_to_yaw(0, 0, 0, 0))
    assert math.isnan(quaternion_to_yaw(0, 0, math.nan, 1))


def test_straight_twist_integrates_linearly():
    assert integrate_body_twist(1.0, 2.0, math.pi / 2, 0.2, 0.1, 0.0, 2.0) == \
        pytest.approx((1.0 - 0.2, 2.0 + 0.4, math.pi / 2))


def test_pure_forward_twist_with_rotation_follows_the_arc():
    # v = 1 m/s, omega = pi/2 rad/s for 1 s: a quarter circle of radius 2/pi from heading 0.
    x, y, th = integrate_body_twist(0.0, 0.0, 0.0, 1.0, 0.0, math.pi / 2, 1.0)
    radius = 2.0 / math.pi
    assert (x, y, th) == pytest.approx((radius, radius, math.pi / 2))


def test_small_rotation_matches_closed_form():
    a = integrate_body_twist(0.0, 0.0, 0.3, 0.2, -0.1, 1e-12, 0.1)
    b = integrate_body_twist(0.0, 0.0, 0.3, 0.2, -0.1, 1e-6, 0.1)
    assert a[:2] == pytest.approx(b[:2], abs=1e-8)  # heading differs by omega dt = 1e-7
