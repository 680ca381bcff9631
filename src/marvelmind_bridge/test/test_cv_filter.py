"""Unit tests of the constant-velocity hedgehog tracks and the track manager."""
import math

import numpy as np
import pytest

from marvelmind_bridge.estimation.cv_filter import CvSettings, CvTrack, TrackManager
from marvelmind_bridge.estimation.validation import REASON_OUTLIER, REASON_TOO_OLD
from marvelmind_bridge.sim.hedge_sim import HedgehogSimulator, SimConfig


def feed(track, v, start=(0.5, 1.5), rate=5.0, duration=10.0, noise=0.02, seed=3, t0=0.0):
    rng = np.random.default_rng(seed)
    for k in range(1, int(duration * rate) + 1):
        t = t0 + k / rate
        track.add_fix(t, start[0] + v[0] * t + rng.normal(0, noise),
                      start[1] + v[1] * t + rng.normal(0, noise))
    return t


def test_velocity_estimate_of_constant_velocity_target():
    estimates = []
    for seed in range(20):
        track = CvTrack(0.0, 0.5, 1.5, CvSettings(accel_std_m_s2=0.1))
        t = feed(track, (0.2, -0.1), seed=seed)
        x, P = track.predict_to(t)
        # Each estimate lies within 3 of the filter's own standard deviations ...
        assert abs(x[2] - 0.2) < 3.0 * math.sqrt(P[2, 2])
        assert abs(x[3] + 0.1) < 3.0 * math.sqrt(P[3, 3])
        assert abs(x[0] - (0.5 + 0.2 * t)) < 3.0 * math.sqrt(P[0, 0])
        estimates.append(x[2:4])
    # ... which is honest (5 Hz, 2 cm noise: about 0.06 m/s) and the estimate is unbiased.
    assert 0.03 < math.sqrt(P[2, 2]) < 0.08
    np.testing.assert_allclose(np.mean(estimates, axis=0), [0.2, -0.1], atol=0.015)


def test_noise_free_velocity_exact_after_many_fixes():
    track = CvTrack(0.0, 0.0, 0.0)
    t = feed(track, (0.3, 0.0), start=(0.0, 0.0), noise=0.0)
    x, _ = track.predict_to(t)
    assert x[2] == pytest.approx(0.3, abs=1e-3)
    assert x[3] == pytest.approx(0.0, abs=1e-3)


def test_prediction_extrapolates_and_grows_covariance():
    track = CvTrack(0.0, 0.0, 0.0)
    t = feed(track, (0.2, 0.0), start=(0.0, 0.0), noise=0.0)
    x1, P1 = track.predict_to(t + 1.0)
    assert x1[0] == pytest.approx(0.2 * (t + 1.0), abs=1e-3)
    x0, P0 = track.predict_to(t)
    assert P1[0, 0] > P0[0, 0]


def test_jump_rejected_then_reinitialised_when_consistent():
    settings = CvSettings(reinit_after_rejections=3)
    track = CvTrack(0.0, 1.0, 1.0, settings)
    for k in range(1, 11):
        assert track.add_fix(k * 0.2, 1.0, 1.0).accepted
    r = track.add_fix(2.2, 2.0, 1.0)
    assert not r.accepted and r.reason == REASON_OUTLIER
    assert not track.add_fix(2.4, 2.0, 1.0).accepted
    assert track.add_fix(2.6, 2.0, 1.0).accepted          # third consistent one: re-initialise
    assert track.reinitialisations == 1
    assert track.predict_to(2.6)[0][0] == pytest.approx(2.0)


def test_single_outlier_leaves_track_unchanged():
    track = CvTrack(0.0, 1.0, 1.0)
    for k in range(1, 11):
        track.add_fix(k * 0.2, 1.0, 1.0)
    before = track.x.copy()
    assert not track.add_fix(2.2, 1.0, 2.0).accepted
    np.testing.assert_allclose(track.x, before)


def test_old_fix_rejected():
    track = CvTrack(1.0, 1.0, 1.0)
    assert track.add_fix(0.5, 1.0, 1.0).reason == REASON_TOO_OLD


def test_manager_creates_and_drops_tracks():
    m = TrackManager(CvSettings(timeout_s=1.0))
    m.add_fix(11, 0.0, 1.0, 1.0)
    m.add_fix(12, 0.0, 2.0, 1.0)
    m.add_fix(11, 0.8, 1.0, 1.0)
    assert sorted(m.tracks) == [11, 12]
    assert m.drop_silent(1.5) == [12]
    assert sorted(m.tracks) == [11]
    assert m.drop_silent(1.9) == [11]
    assert m.dropped == 2 and m.get(11) is None


@pytest.mark.parametrize('field', ['accel_std_m_s2', 'position_std_m', 'timeout_s', 'gate_chi2'])
def test_bad_settings_raise(field):
    with pytest.raises(ValueError, match=field):
        TrackManager(CvSettings(**{field: 0.0}))


# ---------------------------------------------------------------- consistency (NEES)
def obstacle_truth(address, t):
    """(x, y, vx, vy) of three obstacles as the scenarios move them: constant velocity between
    a start and a stop time, reflected off the walls of [0, 2] x [0, 2] (bounces turn them)."""
    specs = {11: ((0.3, 0.8), (0.15, -0.1), 0.0, 18.0), 12: ((1.8, 1.1), (-0.15, 0.02), 1.0, 20.0),
             13: ((1.6, 1.9), (0.05, -0.12), 2.0, 22.0)}
    (x0, y0), (vx, vy), t_start, t_stop = specs[address]
    tau = min(max(t - t_start, 0.0), t_stop - t_start)
    moving = t_start < t < t_stop
    def fold(p, v, lo, hi):
        span = hi - lo
        q = (p - lo + v * tau) % (2 * span)
        if q <= span:
            return lo + q, (v if moving else 0.0)
        return hi - (q - span), (-v if moving else 0.0)
    x, vxx = fold(x0, vx, 0.0, 2.0)
    y, vyy = fold(y0, vy, 0.0, 2.0)
    return x, y, vxx, vyy

def run_tracks(seed, duration=30.0, dt=0.005, rate=10.0):
    """Three obstacle hedgehogs and the robot's share the 16 Hz cycle (4 Hz each, 2 cm noise,
    dropouts, 50 ms latency); tracks as hedge_bridge runs them (default CvSettings), read at the
    10 Hz publication times. Returns (NEES, position error, velocity error) arrays."""
    sim = HedgehogSimulator(SimConfig(seed=seed, outliers_enabled=False, latency_s=0.05))
    tracks = TrackManager(CvSettings())
    nees, pos_err, vel_err = [], [], []
    next_pub = 0.0
    for k in range(int(duration / dt)):
        t = k * dt
        sim.update_robot(t, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0)
        for a in (11, 12, 13):
            x, y, vx, vy = obstacle_truth(a, t)
            sim.update_obstacle(a, t, x, y, vx, vy)
        for s in sim.step(t):
            if s.address in (11, 12, 13) and not s.flags & 1:
                tracks.add_fix(s.address, s.emit_time_s - 0.05, s.x_m, s.y_m)
        if t >= next_pub:
            next_pub += 1.0 / rate
            for a, tr in tracks.tracks.items():
                if tr.updates < 3: continue
                xe, P = tr.predict_to(t)
                x, y, vx, vy = obstacle_truth(a, t)
                e = np.array([xe[0] - x, xe[1] - y])
                nees.append(float(e @ np.linalg.solve(P[:2, :2], e)))
                pos_err.append(math.hypot(*e)); vel_err.append(math.hypot(xe[2] - vx, xe[3] - vy))
    return np.array(nees), np.array(pos_err), np.array(vel_err)



def test_track_covariance_is_consistent_with_its_real_error():
    """The 95 % ellipse of the published position covariance holds ~95 % of the true positions
    (NEES of 2 dof below the chi-square 95 % quantile 5.991), bounces included."""
    nees, position_error, velocity_error = run_tracks(seed=1)
    assert len(nees) > 500
    inside = float(np.mean(nees <= 5.991))
    assert 0.90 <= inside <= 0.99, inside
    # and the errors are the ones the sim shows (2 cm noise at 4 Hz): cm, not dm
    assert float(np.sqrt(np.mean(position_error ** 2))) < 0.05
    assert float(np.sqrt(np.mean(velocity_error ** 2))) < 0.12
