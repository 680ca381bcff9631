"""Unit tests of the robot EKF: convergence, tracking, offsets, heading, gating, latency replay."""
import math

import numpy as np
import pytest

from mecanum_common.conversions import wrap_angle

from marvelmind_bridge.estimation.ekf import EkfSettings, RobotEkf, IX, IY, ITH, IVL, IVT, IW
from marvelmind_bridge.estimation.validation import REASON_OUTLIER, REASON_TOO_OLD


def constant_twist_pose(t, start, v_long, v_lat, omega):
    """Exact pose after t seconds of a constant body twist (closed-form integral)."""
    x0, y0, th0 = start
    th = th0 + omega * t
    if abs(omega) < 1e-12:
        c, s = math.cos(th0), math.sin(th0)
        return np.array([x0 + t * (c * v_long - s * v_lat), y0 + t * (s * v_long + c * v_lat), th])
    ds, dc = math.sin(th) - math.sin(th0), math.cos(th) - math.cos(th0)
    return np.array([x0 + (v_long * ds + v_lat * dc) / omega,
                     y0 + (-v_long * dc + v_lat * ds) / omega, th])


def hedgehog_point(pose, offset):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return pose[0] + c * offset[0] - s * offset[1], pose[1] + s * offset[0] + c * offset[1]


def run(ekf, twist, start, duration, fix_rate=8.0, odom_rate=50.0, noise=0.02, offset=(0.0, 0.0),
        latency=0.0, compensate=True, seed=1, odom_scale=1.0, errors_after=None):
    """Feeds twist and (delayed) fixes in receipt order; returns per-odometry-tick errors."""
    rng = np.random.default_rng(seed)
    events = []
    for k in range(int(duration * odom_rate) + 1):
        events.append((k / odom_rate, 'twist', None))
    for k in range(1, int(duration * fix_rate) + 1):
        t_meas = k / fix_rate
        events.append((t_meas + latency, 'fix', t_meas))
    events.sort(key=lambda e: e[0])
    errors = []
    for t_rx, kind, t_meas in events:
        if kind == 'twist':
            ekf.add_twist(t_rx, *(np.array(twist) * odom_scale), std=(0.03, 0.03, 0.05))
            truth = constant_twist_pose(t_rx, start, *twist)
            x, _ = ekf.state_at(t_rx)
            if errors_after is None or t_rx >= errors_after:
                errors.append((math.hypot(x[IX] - truth[0], x[IY] - truth[1]),
                               abs(wrap_angle(x[ITH] - truth[2]))))
        else:
            truth = constant_twist_pose(t_meas, start, *twist)
            hx, hy = hedgehog_point(truth, offset)
            hx, hy = hx + rng.normal(0, noise), hy + rng.normal(0, noise)
            ekf.add_position(t_meas if compensate else t_rx, hx, hy, offset)
    return np.array(errors)


def test_prediction_follows_constant_twist_exactly_without_noise():
    ekf = RobotEkf()
    ekf.initialize(0.0, 1.0, 0.5, 0.3, 0.01, velocity=(0.2, 0.0, 0.0))
    x, _ = ekf.state_at(2.0)
    assert x[IX] == pytest.approx(1.0 + 0.4 * math.cos(0.3))
    assert x[IY] == pytest.approx(0.5 + 0.4 * math.sin(0.3))
    assert x[ITH] == pytest.approx(0.3)


def test_converges_from_wrong_initial_guess_single_hedgehog():
    twist, start = (0.2, 0.05, 0.25), (1.0, 0.4, 0.3)
    ekf = RobotEkf()
    # 0.3 m and 0.7 rad wrong: heading must become observable from motion.
    ekf.initialize(0.0, start[0] + 0.3, start[1] - 0.2, start[2] + 0.7, 1.0, position_std=0.3)
    errors = run(ekf, twist, start, 20.0, offset=(0.1, 0.0), errors_after=12.0)
    assert errors[:, 0].max() < 0.03
    assert errors[:, 1].max() < 0.06


def test_tracks_constant_velocity_motion():
    twist, start = (0.25, -0.1, 0.0), (0.0, 0.0, math.pi / 4)
    ekf = RobotEkf()
    ekf.initialize(0.0, 0.0, 0.0, math.pi / 4, 0.05)
    errors = run(ekf, twist, start, 8.0, errors_after=3.0, odom_scale=1.03)
    assert errors[:, 0].max() < 0.03
    x, _ = ekf.state_at(8.0)
    # The fixes correct the 3 % odometry scale error only in position; velocities follow odometry.
    assert x[IVL] == pytest.approx(0.25 * 1.03, abs=0.02)
    assert x[IVT] == pytest.approx(-0.1 * 1.03, abs=0.02)
    assert x[IW] == pytest.approx(0.0, abs=0.02)


def test_latency_compensation_lowers_error_of_delayed_stream():
    twist, start, latency = (0.4, 0.0, 0.3), (1.0, 0.3, 0.0), 0.15
    results = {}
    for compensate in (True, False):
        ekf = RobotEkf(EkfSettings(history_s=1.0))
        ekf.initialize(0.0, *start, 0.05)
        errors = run(ekf, twist, start, 15.0, latency=latency, compensate=compensate,
                     errors_after=3.0)
        results[compensate] = float(np.sqrt(np.mean(errors[:, 0] ** 2)))
    # Uncompensated, each fix claims the position of 0.15 s earlier: ~6 cm of lag at 0.4 m/s.
    assert results[False] > 0.04
    assert results[True] < 0.015
    assert results[True] < 0.3 * results[False]


def test_heading_measurement_corrects_heading():
    ekf = RobotEkf()
    ekf.initialize(0.0, 1.0, 1.0, 0.0, 0.5)
    for k in range(1, 11):
        ekf.add_twist(k * 0.1, 0.0, 0.0, 0.0, std=(0.03, 0.03, 0.05))
        ekf.add_heading(k * 0.1, math.radians(30.0))
    x, _ = ekf.state_at(1.0)
    assert x[ITH] == pytest.approx(math.radians(30.0), abs=0.01)


def test_heading_wraps_across_pi():
    ekf = RobotEkf()
    ekf.initialize(0.0, 1.0, 1.0, math.radians(175.0), 0.2)
    ekf.add_heading(0.1, math.radians(-175.0))
    x, _ = ekf.state_at(0.1)
    assert abs(wrap_angle(x[ITH] - math.pi)) < math.radians(5.0)


def test_pair_of_offsets_makes_heading_observable_without_motion():
    pose = np.array([1.0, 1.0, 0.8])
    offsets = [(0.15, 0.0), (-0.15, 0.0)]
    ekf = RobotEkf()
    ekf.initialize(0.0, 1.0, 1.0, 0.3, 1.0)
    for k in range(1, 41):
        t = k * 0.0625
        ekf.add_twist(t, 0.0, 0.0, 0.0, std=(0.03, 0.03, 0.05))
        ekf.add_position(t, *hedgehog_point(pose, offsets[k % 2]), offsets[k % 2])
    x, _ = ekf.state_at(2.5)
    assert x[ITH] == pytest.approx(0.8, abs=0.01)
    assert x[IX] == pytest.approx(1.0, abs=0.005)


def test_jump_gated_as_outlier_and_state_unchanged():
    ekf = RobotEkf()
    ekf.initialize(0.0, 1.0, 1.0, 0.0, 0.05)
    for k in range(1, 20):
        ekf.add_twist(k * 0.05, 0.0, 0.0, 0.0, std=(0.03, 0.03, 0.05))
        ekf.add_position(k * 0.05, 1.0, 1.0)
    before, _ = ekf.state_at(1.0)
    result = ekf.add_position(1.0, 1.5, 1.0)
    assert not result.accepted and result.reason == REASON_OUTLIER
    assert result.mahalanobis2 > 13.8
    after, _ = ekf.state_at(1.0)
    np.testing.assert_allclose(after, before)


def test_fix_older_than_buffer_rejected():
    ekf = RobotEkf(EkfSettings(history_s=0.5))
    ekf.initialize(0.0, 1.0, 1.0, 0.0, 0.05)
    for k in range(1, 41):
        ekf.add_twist(k * 0.05, 0.0, 0.0, 0.0, std=(0.03, 0.03, 0.05))
    result = ekf.add_position(0.5, 1.0, 1.0)
    assert not result.accepted and result.reason == REASON_TOO_OLD


def test_relocate_keeps_heading_and_moves_position():
    ekf = RobotEkf()
    ekf.initialize(0.0, 1.0, 1.0, 0.5, 0.05)
    ekf.relocate(0.1, 2.0, 2.0, (0.1, 0.0))
    x, P = ekf.state_at(0.1)
    assert x[ITH] == pytest.approx(0.5)
    assert x[IX] == pytest.approx(2.0 - 0.1 * math.cos(0.5))
    assert x[IY] == pytest.approx(2.0 - 0.1 * math.sin(0.5))


def test_out_of_order_replay_equals_in_order_processing():
    def build(order):
        ekf = RobotEkf()
        ekf.initialize(0.0, 1.0, 1.0, 0.2, 0.3)
        for item in order:
            if item[0] == 't':
                ekf.add_twist(item[1], 0.2, 0.0, 0.1, std=(0.03, 0.03, 0.05))
            else:
                ekf.add_position(item[1], item[2], item[3])
        return ekf.state_at(0.5)
    in_order = [('t', 0.1), ('p', 0.15, 1.03, 1.01), ('t', 0.2), ('t', 0.3),
                ('p', 0.35, 1.06, 1.02),
                ('t', 0.4)]
    delayed = [('t', 0.1), ('t', 0.2), ('p', 0.15, 1.03, 1.01), ('t', 0.3), ('t', 0.4),
               ('p', 0.35, 1.06, 1.02)]
    x1, P1 = build(in_order)
    x2, P2 = build(delayed)
    np.testing.assert_allclose(x1, x2, atol=1e-12)
    np.testing.assert_allclose(P1, P2, atol=1e-12)


@pytest.mark.parametrize('field,value', [
    ('position_std_m', 0.0), ('gate_chi2', -1.0), ('history_s', math.nan),
    ('pose_process_std', (0.1, 0.1)), ('initial_velocity_std', (0.1, -0.1, 0.1))])
def test_bad_settings_raise(field, value):
    with pytest.raises(ValueError, match=field):
        RobotEkf(EkfSettings(**{field: value}))
