"""Unit tests of the device-clock de-jittering of receipt stamps."""
import numpy as np
import pytest

from marvelmind_bridge.estimation.clock_sync import ClockSync, ClockSyncSettings


def test_one_sample_stamped_too_early_does_not_shift_the_others():
    sync = ClockSync()
    for k in range(40):
        device = 0.125 * k
        early = 0.3 if k == 20 else 0.0      # a receiver whose clock lagged once
        out = sync.receipt_time(5, device, 100.0 + device + 0.01 - early)
        if k > 20:
            assert out == pytest.approx(100.0 + device + 0.01, abs=1e-9)


def test_running_minimum_removes_jitter():
    sync = ClockSync()
    rng = np.random.default_rng(0)
    offset = 1234.5            # ROS time - device time
    for k in range(50):
        device = 10.0 + 0.125 * k
        delay = 0.002 if k % 3 == 0 else rng.uniform(0.002, 0.06)
        out = sync.receipt_time(5, device, device + offset + delay)
        if k >= 10:
            assert out == pytest.approx(device + offset + 0.002, abs=1e-9)


def test_first_sample_keeps_receipt_time():
    assert ClockSync().receipt_time(5, 3.0, 100.0) == 100.0


def test_addresses_have_separate_clocks():
    sync = ClockSync()
    sync.receipt_time(5, 0.0, 100.0)
    sync.receipt_time(11, 50.0, 100.01)
    assert sync.receipt_time(5, 0.1, 100.15) == pytest.approx(100.1)
    assert sync.receipt_time(11, 50.1, 100.2) == pytest.approx(100.11)


def test_device_clock_restart_detected_after_confirmations():
    sync = ClockSync(ClockSyncSettings(jump_threshold_s=0.15, jump_confirmations=3))
    for k in range(10):
        sync.receipt_time(5, 500.0 + 0.1 * k, 100.0 + 0.1 * k)
    # wake-up: device clock restarts at 0 while ROS time goes on; the first misfits keep the old
    # offset (-400 s: far in the past, the filters drop them as too old) ...
    assert sync.receipt_time(5, 0.0, 101.0) == pytest.approx(-400.0)
    assert sync.receipt_time(5, 0.1, 101.1) == pytest.approx(-399.9)
    assert sync.receipt_time(5, 0.2, 101.2) == 101.2       # ... the third one starts over
    assert sync.resets == 1
    assert sync.receipt_time(5, 0.3, 101.35) == pytest.approx(101.3)


def test_rate_mismatch_error_stays_bounded():
    sync = ClockSync(ClockSyncSettings(jump_threshold_s=0.15))
    worst = 0.0
    for k in range(200):
        receipt = 100.0 + 0.1 * k
        device = 0.05 * k          # a bag played at twice the recorded speed
        worst = max(worst, receipt - sync.receipt_time(5, device, receipt))
    assert worst <= 0.15 + 3 * 0.05 + 1e-9    # threshold + drift over the confirmations


def test_single_delayed_sample_gets_the_undelayed_time():
    sync = ClockSync(ClockSyncSettings(jump_threshold_s=0.15))
    for k in range(10):
        sync.receipt_time(5, 0.1 * k, 100.0 + 0.1 * k)
    assert sync.receipt_time(5, 1.0, 101.6) == pytest.approx(101.0)   # 0.6 s late
    assert sync.receipt_time(5, 1.1, 101.1) == pytest.approx(101.1)
    assert sync.resets == 0


def test_forget_and_bad_settings():
    sync = ClockSync()
    sync.receipt_time(5, 0.0, 100.0)
    sync.forget(5)
    assert sync.receipt_time(5, 0.1, 200.0) == 200.0
    for field, value in (('window_s', 0), ('jump_threshold_s', 0), ('jump_confirmations', 0),
                         ('quantile', 1.0)):
        with pytest.raises(ValueError, match=field):
            ClockSync(ClockSyncSettings(**{field: value}))
