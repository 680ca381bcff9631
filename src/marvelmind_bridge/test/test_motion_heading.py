"""Unit tests of the heading-from-motion estimate (dead reckoning against the fixes' path)."""
import math

import pytest

from marvelmind_bridge.estimation.motion_heading import MotionHeading, MotionHeadingSettings


def drive(mh, yaw_map, v=(0.2, 0.0, 0.1), duration=3.0, offset=(0.1, 0.0), outlier_at=None,
          jump_at=None):
    """Robot starting at (1, 1) with map heading yaw_map; fixes at 8 Hz, twist at 50 Hz."""
    x, y, th = 1.0, 1.0, yaw_map
    t, dt = 0.0, 0.02
    k = 0
    while t <= duration + 1e-9:
        mh.add_twist(t, *v)
        if k % 6 == 0:
            c, s = math.cos(th), math.sin(th)
            hx, hy = x + c * offset[0] - s * offset[1], y + s * offset[0] + c * offset[1]
            if outlier_at is not None and abs(t - outlier_at) < 1e-6:
                hx += 0.8
            if jump_at is not None and t >= jump_at:
                hx += 1.0
            mh.add_fix(t, hx, hy, offset)
        mid = th + 0.5 * v[2] * dt
        x += dt * (math.cos(mid) * v[0] - math.sin(mid) * v[1])
        y += dt * (math.sin(mid) * v[0] + math.cos(mid) * v[1])
        th += v[2] * dt
        t = round(t + dt, 6)
        k += 1
    return t - dt, th - v[2] * dt      # the pose of the last processed instant


@pytest.mark.parametrize('yaw', [0.0, 1.0, -2.5, math.pi])
def test_heading_exact_without_noise(yaw):
    mh = MotionHeading()
    t, th = drive(mh, yaw)
    assert math.remainder(mh.heading_at(t) - th, 2 * math.pi) == pytest.approx(0.0, abs=1e-3)


def test_no_estimate_when_standing_still():
    mh = MotionHeading()
    t, _ = drive(mh, 0.5, v=(0.0, 0.0, 0.3))
    assert mh.heading_at(t) is None


def test_single_outlier_does_not_move_the_estimate():
    mh = MotionHeading()
    t, th = drive(mh, 0.7, outlier_at=2.88)      # one of the last three fixes
    assert math.remainder(mh.heading_at(t) - th, 2 * math.pi) == pytest.approx(0.0, abs=1e-3)


def test_kidnap_inside_window_gives_no_estimate():
    mh = MotionHeading()
    t, _ = drive(mh, 0.7, jump_at=1.5)
    assert mh.delta() is None


def test_window_forgets_old_fixes():
    mh = MotionHeading(MotionHeadingSettings(window_s=1.0, min_distance_m=0.3))
    t, _ = drive(mh, 0.7, v=(0.2, 0.0, 0.0))
    assert mh.delta() is None                    # only 0.2 m in the last second


def test_clear():
    mh = MotionHeading()
    drive(mh, 0.7)
    mh.clear()
    assert mh.delta() is None


@pytest.mark.parametrize('field', ['window_s', 'min_distance_m', 'length_tolerance_ratio'])
def test_bad_settings(field):
    with pytest.raises(ValueError, match=field):
        MotionHeading(MotionHeadingSettings(**{field: 0.0}))
