"""Unit tests of the ingestion pipeline: routing by address, counters, heading sources, recovery."""
import math

import numpy as np
import pytest

from marvelmind_bridge.estimation.ekf import IX, IY, ITH
from marvelmind_bridge.hedgehogs import RobotHedgehog
from marvelmind_bridge.sim.hedge_sim import HedgehogSimulator, SimConfig
from marvelmind_bridge.estimation.ingest import (HedgeIngest, IngestSettings, OUTCOME_IGNORED_ADDRESS,
                                      OUTCOME_INITIALISED, OUTCOME_REINITIALISED, OUTCOME_ROBOT,
                                      OUTCOME_TRACK)
from marvelmind_bridge.estimation.validation import HedgeSample

STD = (0.03, 0.03, 0.05)


class Feeder:
    """Sends samples with increasing device stamps (ms), one device clock per address."""

    def __init__(self, ingest):
        self.ingest = ingest
        self.stamp = {}

    def send(self, address, t, x, y, flags=0x02, angle=None, stamp_ms=None):
        # device clock following the receipt time, like a hedgehog with prompt delivery
        self.stamp[address] = stamp_ms if stamp_ms is not None else \
            max(self.stamp.get(address, 0) + 1, 1000 + round(t * 1000.0))
        return self.ingest.add_sample(HedgeSample(address, self.stamp[address], x, y, 0.3, flags,
                                                  t, angle))


def stationary(ingest, feeder, t_end, x=1.0, y=1.0, t_start=0.0):
    t = t_start
    while t < t_end:
        ingest.add_twist(t, 0.0, 0.0, 0.0, STD)
        if round(t * 100) % 10 == 0:
            feeder.send(5, t, x, y)
        t = round(t + 0.02, 6)


def test_first_fix_initialises_with_offset_and_initial_yaw():
    ing = HedgeIngest(IngestSettings(robot_hedgehogs=[RobotHedgehog(5, 0.1, 0.0)],
                                     initial_yaw_rad=math.pi / 2, latency_s=0.05))
    assert ing.robot_estimate(0.0) is None and ing.is_stale(0.0)
    assert Feeder(ing).send(5, 1.0, 1.0, 1.1) == OUTCOME_INITIALISED
    x, _ = ing.robot_estimate(0.95)
    assert x[IX] == pytest.approx(1.0) and x[IY] == pytest.approx(1.0)
    assert x[ITH] == pytest.approx(math.pi / 2)
    assert not ing.is_stale(1.5) and ing.is_stale(2.1)


def test_demultiplexing_and_counters():
    ing = HedgeIngest()
    f = Feeder(ing)
    assert f.send(5, 0.0, 1.0, 1.0) == OUTCOME_INITIALISED
    assert f.send(5, 0.1, 1.0, 1.0) == OUTCOME_ROBOT
    assert f.send(11, 0.1, 0.5, 0.5) == OUTCOME_TRACK
    assert f.send(11, 0.2, 0.5, 0.5) == OUTCOME_TRACK
    assert f.send(5, 0.2, 1.0, 1.0, flags=0x03) == 'coordinates_unavailable'
    assert f.send(11, 0.3, math.nan, 0.5) == 'not_finite'
    assert f.send(12, 0.3, 9.0, 0.5) == 'outside_arena'
    assert f.send(5, 0.3, 1.8, 1.0) == 'outlier'
    assert ing.counts['coordinates_unavailable'] == 1 and ing.counts['outlier'] == 1
    assert ing.counts[OUTCOME_ROBOT] == 1 and ing.counts['robot_initialised'] == 1
    assert ing.track_counts['not_finite'] == 1 and ing.track_counts['outside_arena'] == 1
    assert ing.track_counts[OUTCOME_TRACK] == 2
    assert ing.track_addresses() == [11]


def test_other_addresses_ignored_when_tracking_disabled():
    ing = HedgeIngest(IngestSettings(track_other_hedgehogs=False))
    assert Feeder(ing).send(11, 0.0, 0.5, 0.5) == OUTCOME_IGNORED_ADDRESS
    assert ing.track_addresses() == []


def test_twist_before_first_fix_ignored():
    ing = HedgeIngest()
    assert not ing.add_twist(0.0, 0.1, 0.0, 0.0, STD)
    assert ing.counts['twist'] == 0


def test_outlier_leaves_estimate_and_consistent_jumps_reinitialise():
    ing = HedgeIngest(IngestSettings(reinit_after_rejections=3))
    f = Feeder(ing)
    stationary(ing, f, 2.0)
    before, _ = ing.robot_estimate(2.0)
    assert f.send(5, 2.0, 1.0, 2.0) == 'outlier'
    np.testing.assert_allclose(ing.robot_estimate(2.0)[0], before)
    assert f.send(5, 2.1, 1.0, 1.0) == OUTCOME_ROBOT
    assert f.send(5, 2.2, 1.6, 1.0) == 'outlier'
    assert f.send(5, 2.3, 1.6, 1.0) == 'outlier'
    assert f.send(5, 2.4, 1.6, 1.0) == OUTCOME_REINITIALISED
    x, _ = ing.robot_estimate(2.4)
    assert x[IX] == pytest.approx(1.6, abs=1e-6)
    assert ing.counts[OUTCOME_REINITIALISED] == 1


def test_first_fix_after_stale_relocates():
    ing = HedgeIngest(IngestSettings(stale_timeout_s=1.0))
    f = Feeder(ing)
    stationary(ing, f, 1.0)
    assert ing.is_stale(2.5)
    assert f.send(5, 2.5, 1.7, 1.2) == OUTCOME_REINITIALISED
    assert ing.counts['relocated_after_stale'] == 1
    x, _ = ing.robot_estimate(2.5)
    assert (x[IX], x[IY]) == pytest.approx((1.7, 1.2), abs=1e-6)
    assert not ing.is_stale(2.5)


def test_pair_angle_heading_in_degrees_with_offset():
    ing = HedgeIngest(IngestSettings(heading_source='pair_angle', pair_angle_offset_deg=90.0,
                                     robot_hedgehogs=[RobotHedgehog(5, 0.15, 0.0),
                                                      RobotHedgehog(6, -0.15, 0.0)]))
    f = Feeder(ing)
    # angle 120 deg with a 90 deg mounting offset -> base_link yaw 30 deg; points consistent.
    yaw = math.radians(30.0)
    c, s = math.cos(yaw), math.sin(yaw)
    assert f.send(5, 0.0, 1.0 + 0.15 * c, 1.0 + 0.15 * s, angle=120.0) == OUTCOME_INITIALISED
    x, _ = ing.robot_estimate(0.0)
    assert x[ITH] == pytest.approx(yaw)
    for k in range(1, 20):
        t = k * 0.0625
        ing.add_twist(t, 0.0, 0.0, 0.0, STD)
        sign = 1.0 if k % 2 else -1.0
        address = 5 if k % 2 else 6
        assert f.send(address, t, 1.0 + sign * 0.15 * c, 1.0 + sign * 0.15 * s,
                      angle=120.0) == OUTCOME_ROBOT
    x, _ = ing.robot_estimate(1.2)
    assert x[ITH] == pytest.approx(yaw, abs=1e-3)
    assert (x[IX], x[IY]) == pytest.approx((1.0, 1.0), abs=1e-3)
    assert ing.counts['heading_fix'] == 19


def test_consistent_rejected_headings_reset_the_heading():
    ing = HedgeIngest(IngestSettings(heading_source='imu_fusion', reinit_after_rejections=3))
    f = Feeder(ing)
    stationary(ing, f, 1.0)
    assert not ing.add_heading(1.0, 2.0)           # 2 rad away from the estimate (0)
    assert not ing.add_heading(1.1, 2.01)
    assert not ing.add_heading(1.2, 1.99)          # third consistent one resets
    assert ing.counts['heading_reset_from_sensor'] == 1
    assert ing.robot_estimate(1.2)[0][ITH] == pytest.approx(1.99)
    assert ing.add_heading(1.3, 2.0)


def test_scattered_rejected_headings_do_not_reset():
    ing = HedgeIngest(IngestSettings(heading_source='imu_fusion', reinit_after_rejections=3))
    f = Feeder(ing)
    stationary(ing, f, 1.0)
    for k, theta in enumerate((2.0, -2.0, 3.0, -2.5, 2.5)):
        assert not ing.add_heading(1.0 + 0.1 * k, theta)
    assert ing.counts['heading_reset_from_sensor'] == 0


def test_rejected_pair_fixes_compared_at_base_link():
    """The two hedgehogs of a pair 0.3 m apart: their rejected fixes agree once the offsets are
    removed, so a kidnapped pair re-initialises after reinit_after_rejections fixes."""
    pair = [RobotHedgehog(5, 0.15, 0.0), RobotHedgehog(6, -0.15, 0.0)]
    ing = HedgeIngest(IngestSettings(robot_hedgehogs=pair, reinit_after_rejections=4,
                                     reinit_consistency_m=0.05))
    f = Feeder(ing)
    t = 0.0
    for k in range(20):
        ing.add_twist(t, 0.0, 0.0, 0.0, STD)
        f.send(5 if k % 2 else 6, t, 1.0 + (0.15 if k % 2 else -0.15), 1.0)
        t = round(t + 0.0625, 6)
    outcomes = []
    for k in range(4):      # kidnapped 0.5 m along y
        ing.add_twist(t, 0.0, 0.0, 0.0, STD)
        outcomes.append(f.send(5 if k % 2 else 6, t, 1.0 + (0.15 if k % 2 else -0.15), 1.5))
        t = round(t + 0.0625, 6)
    assert outcomes == ['outlier'] * 3 + [OUTCOME_REINITIALISED]
    assert ing.robot_estimate(t)[0][IY] == pytest.approx(1.5, abs=1e-6)


def test_external_heading_corrects_yaw():
    ing = HedgeIngest(IngestSettings(heading_source='imu_fusion', initial_yaw_rad=0.0))
    f = Feeder(ing)
    f.send(5, 0.0, 1.0, 1.0)
    for k in range(1, 20):
        ing.add_twist(k * 0.05, 0.0, 0.0, 0.0, STD)
        assert ing.add_heading(k * 0.05, 0.4)
    assert ing.robot_estimate(1.0)[0][ITH] == pytest.approx(0.4, abs=0.01)


def drive_circle(initial_yaw, seed=2, duration=12.0, heading_from_motion=True):
    """Sim core -> ingest over a circle drive (start yaw 0.3 rad) with obstacle 11 at constant
    velocity; returns the ingest and the position errors after 5 s."""
    offset = (0.08, 0.0)
    sim = HedgehogSimulator(SimConfig(robot_hedgehogs=[RobotHedgehog(5, *offset)], seed=seed))
    ing = HedgeIngest(IngestSettings(robot_hedgehogs=[RobotHedgehog(5, *offset)],
                                     initial_yaw_rad=initial_yaw,
                                     heading_from_motion=heading_from_motion))
    vl, vt, w = 0.15, 0.05, 0.25
    x0, y0, th0 = 1.0, 0.5, 0.3

    def pose(t):
        th = th0 + w * t
        ds, dc = math.sin(th) - math.sin(th0), math.cos(th) - math.cos(th0)
        return x0 + (vl * ds + vt * dc) / w, y0 + (-vl * dc + vt * ds) / w, th

    errors = []
    for k in range(int(duration / 0.02)):
        t = k * 0.02
        x, y, th = pose(t)
        c, s = math.cos(th), math.sin(th)
        sim.update_robot(t, x, y, th, c * vl - s * vt, s * vl + c * vt, w)
        sim.update_obstacle(11, t, 0.2 + 0.1 * t, 2.0, 0.1, 0.0)
        ing.add_twist(t, vl * 1.02, vt * 1.02, w * 1.02, STD)
        for smp in sim.step(t):
            ing.add_sample(HedgeSample(smp.address, smp.timestamp_ms, smp.x_m, smp.y_m, smp.z_m,
                                       smp.flags, t, smp.angle_deg))
        if t > 5.0:
            est, _ = ing.robot_estimate(t)
            errors.append((math.hypot(est[IX] - x, est[IY] - y),
                           abs(math.remainder(est[ITH] - th, 2 * math.pi))))
    return ing, np.array(errors)


def test_pipeline_from_simulated_hedgehogs_tracks_robot_and_obstacle():
    ing, errors = drive_circle(initial_yaw=0.1)
    assert errors[:, 0].max() < 0.03
    assert ing.counts['heading_reset_from_motion'] == 0
    track = ing.tracks.get(11)
    xt, _ = track.predict_to(12.0)
    assert xt[2] == pytest.approx(0.1, abs=0.05)
    assert xt[3] == pytest.approx(0.0, abs=0.05)


@pytest.mark.parametrize('wrong_by', [math.pi, -2.0, 1.2])
def test_heading_wrong_by_far_recovered_from_motion(wrong_by):
    # The EKF alone stays lost (checked below); the motion check resets the heading.
    ing, errors = drive_circle(initial_yaw=0.3 + wrong_by, duration=14.0)
    if abs(wrong_by) > 1.5:     # a smaller error the EKF corrects by itself
        assert ing.counts['heading_reset_from_motion'] >= 1
    assert errors[:, 0].max() < 0.03
    assert errors[:, 1].max() < 0.1


def test_without_motion_check_ekf_stays_lost_after_half_turn_error():
    _, errors = drive_circle(initial_yaw=0.3 + math.pi, duration=14.0, heading_from_motion=False)
    assert errors[:, 0].max() > 0.1


def test_no_heading_reset_with_outliers_and_correct_heading():
    for seed in range(4):
        ing, errors = drive_circle(initial_yaw=0.3, seed=seed)
        assert ing.counts['heading_reset_from_motion'] == 0, seed


def test_device_timestamps_remove_delivery_jitter():
    """Fixes measured every 0.1 s, two in three delivered up to 80 ms late: times come out exact."""
    rng = np.random.default_rng(4)
    for use_device in (True, False):
        ing = HedgeIngest(IngestSettings(latency_s=0.0, use_device_timestamps=use_device))
        f = Feeder(ing)
        v = 0.3
        for k in range(60):
            t_true = k * 0.1
            delay = 0.0 if k % 3 == 0 else rng.uniform(0.0, 0.08)
            ing.add_twist(t_true, v, 0.0, 0.0, STD)
            f.send(5, t_true + delay, 0.2 + v * t_true, 1.0,
                   stamp_ms=1000 + round(t_true * 1000.0))      # device clock = true time
        x, _ = ing.robot_estimate(5.9)
        error = abs(x[IX] - (0.2 + v * 5.9))
        if use_device:
            assert error < 0.003
        else:
            assert error > 0.005       # receipt stamps make fixes look late, the estimate lags


@pytest.mark.parametrize('field,value', [
    ('heading_source', 'compass'), ('heading_reset_rad', 0.0), ('latency_s', -0.01),
    ('stale_timeout_s', 0.0),
    ('robot_hedgehogs', [])])
def test_bad_settings_raise(field, value):
    with pytest.raises(ValueError, match=field):
        HedgeIngest(IngestSettings(**{field: value}))
