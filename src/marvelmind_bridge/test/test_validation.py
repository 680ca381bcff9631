"""Unit tests of the sample validation rules and the re-initialisation monitor."""
import math

import pytest

from marvelmind_bridge.estimation.validation import (
    HedgeSample, ReinitMonitor, SampleValidator, REASON_BACKWARDS_TIMESTAMP,
    REASON_COORDINATES_UNAVAILABLE, REASON_NOT_FINITE, REASON_OUTSIDE_ARENA,
    REASON_REPEATED_TIMESTAMP)


def sample(ts=1000, x=1.0, y=1.0, z=0.3, flags=0x02, address=5, angle=None):
    return HedgeSample(address, ts, x, y, z, flags, 0.0, angle)


def test_good_sample_accepted():
    assert SampleValidator().check(sample()) is None


@pytest.mark.parametrize('flags', [0x01, 0x03, 0x43, 0xFF])
def test_flag_bit0_rejected(flags):
    assert SampleValidator().check(sample(flags=flags)) == REASON_COORDINATES_UNAVAILABLE


@pytest.mark.parametrize('flags', [0x00, 0x02, 0x42, 0x82, 0x06])
def test_other_flag_bits_accepted(flags):
    assert SampleValidator().check(sample(flags=flags)) is None


@pytest.mark.parametrize('field', ['x', 'y', 'z', 'angle'])
@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_non_finite_rejected(field, bad):
    assert SampleValidator().check(sample(**{field: bad})) == REASON_NOT_FINITE


def test_angle_finite_accepted():
    assert SampleValidator().check(sample(angle=359.9)) is None


@pytest.mark.parametrize('x,y,ok', [
    (-0.99, 1.0, True), (-1.01, 1.0, False), (2.99, 1.0, True), (3.01, 1.0, False),
    (1.0, -0.99, True), (1.0, -1.01, False), (1.0, 2.99, True), (1.0, 3.01, False),
    (11.0, 1.0, False)])
def test_arena_with_margin(x, y, ok):
    v = SampleValidator(arena=(-0.5, 2.5, -0.5, 2.5), arena_margin_m=0.5)
    assert (v.check(sample(x=x, y=y)) is None) == ok
    assert (v.check(sample(x=x, y=y)) == REASON_OUTSIDE_ARENA) != ok or ok


def test_repeated_and_backwards_timestamps():
    v = SampleValidator()
    assert v.check(sample(ts=1000)) is None
    assert v.check(sample(ts=1000)) == REASON_REPEATED_TIMESTAMP
    assert v.check(sample(ts=999)) == REASON_BACKWARDS_TIMESTAMP
    assert v.check(sample(ts=1062)) is None


def test_timestamps_are_per_address():
    v = SampleValidator()
    assert v.check(sample(ts=1000, address=5)) is None
    assert v.check(sample(ts=500, address=11)) is None
    assert v.check(sample(ts=1000, address=11)) is None


def test_rejected_sample_does_not_advance_timestamp():
    v = SampleValidator()
    assert v.check(sample(ts=1000)) is None
    assert v.check(sample(ts=2000, flags=0x03)) == REASON_COORDINATES_UNAVAILABLE
    assert v.check(sample(ts=1500)) is None


def test_device_clock_restart_accepted_after_consistent_run():
    v = SampleValidator(timestamp_reset_after=3)
    assert v.check(sample(ts=100000)) is None
    assert v.check(sample(ts=10)) == REASON_BACKWARDS_TIMESTAMP
    assert v.check(sample(ts=70)) == REASON_BACKWARDS_TIMESTAMP
    assert v.check(sample(ts=130)) is None          # third consistent one: clock restarted
    assert v.check(sample(ts=190)) is None


def test_inconsistent_backwards_run_restarts_count():
    v = SampleValidator(timestamp_reset_after=3)
    assert v.check(sample(ts=100000)) is None
    assert v.check(sample(ts=10)) == REASON_BACKWARDS_TIMESTAMP
    assert v.check(sample(ts=70)) == REASON_BACKWARDS_TIMESTAMP
    assert v.check(sample(ts=5)) == REASON_BACKWARDS_TIMESTAMP   # not increasing: new run
    assert v.check(sample(ts=50)) == REASON_BACKWARDS_TIMESTAMP
    assert v.check(sample(ts=90)) is None


@pytest.mark.parametrize('kwargs', [
    dict(arena=(1, 0, 0, 1)), dict(arena=(0, 1, 0)), dict(arena_margin_m=-0.1),
    dict(timestamp_reset_after=0)])
def test_bad_settings_raise(kwargs):
    with pytest.raises(ValueError):
        SampleValidator(**kwargs)


def test_reinit_after_consistent_rejections():
    m = ReinitMonitor(required=3, consistency_m=0.1, max_speed_m_s=0.5)
    assert not m.rejected(0.0, 1.0, 1.0)
    assert not m.rejected(0.1, 1.05, 1.0)     # within 0.1 + 0.5 * 0.1
    assert m.rejected(0.2, 1.1, 1.0)
    assert m.pending == 0


def test_reinit_not_triggered_by_scattered_outliers():
    m = ReinitMonitor(required=3, consistency_m=0.1, max_speed_m_s=0.5)
    assert not m.rejected(0.0, 1.0, 1.0)
    assert not m.rejected(0.1, 2.0, 1.0)      # 1 m away: run restarts
    assert not m.rejected(0.2, 1.0, 2.0)
    assert not m.rejected(0.3, 2.0, 2.0)
    assert m.pending == 1


def test_reinit_reset_by_accepted_fix():
    m = ReinitMonitor(required=2, consistency_m=0.1, max_speed_m_s=0.5)
    assert not m.rejected(0.0, 1.0, 1.0)
    m.accepted()
    assert not m.rejected(0.1, 1.0, 1.0)
    assert m.rejected(0.2, 1.0, 1.0)
