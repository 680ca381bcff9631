"""Unit tests of the constant-velocity hedgehog tracks and the track manager."""
import math

import numpy as np
import pytest

from marvelmind_bridge.estimation.cv_filter import CvSettings, CvTrack, TrackManager
from marvelmind_bridge.estimation.validation import REASON_OUTLIER, REASON_TOO_OLD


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
