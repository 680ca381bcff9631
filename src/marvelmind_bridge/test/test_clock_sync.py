"""Unit tests of the device-clock de-jittering of receipt stamps."""
import numpy as np
import pytest

from marvelmind_bridge.clock_sync import ClockSync, ClockSyncSettings


def test_running_minimum_removes_jitter():
    sync = ClockSync()
    rng = np.random.default_rng(0)
    offset = 1234.5            # ROS time - device time
    for k in range(50):
        device = 10.0 + 0.125 * k
        delay = 0.002 if k % 7 == 0 else rng.uniform(0.002, 0.06)
        out = sync.receipt_time(5, device, device + offset + delay)
        if k >= 7:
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
    # wake-up: device clock restarts at 0 while ROS time goes on
    assert sync.receipt_time(5, 0.0, 101.0) == 101.0
    assert sync.receipt_time(5, 0.1, 101.1) == 101.1
    assert sync.receipt_time(5, 0.2, 101.2) == 101.2       # third misfit: start over
    assert sync.resets == 1
    assert sync.receipt_time(5, 0.3, 101.35) == pytest.approx(101.3)


def test_rate_mismatch_error_stays_bounded():
    sync = ClockSync(ClockSyncSettings(jump_threshold_s=0.15))
    worst = 0.0
    for k in range(200):
        receipt = 100.0 + 0.1 * k
        device = 0.05 * k          # a bag played at twice the recorded speed
        worst = max(worst, receipt - sync.receipt_time(5, device, receipt))
    assert worst <= 0.15 + 1e-9


def test_forget_and_bad_settings():
    sync = ClockSync()
    sync.receipt_time(5, 0.0, 100.0)
    sync.forget(5)
    assert sync.receipt_time(5, 0.1, 200.0) == 200.0
    for field in ('window_s', 'jump_threshold_s', 'jump_confirmations'):
        with pytest.raises(ValueError, match=field):
            ClockSync(ClockSyncSettings(**{field: 0}))
