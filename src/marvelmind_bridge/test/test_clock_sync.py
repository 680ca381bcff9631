"""Unit tests of the device-clock de-jittering of receipt stamps."""
import numpy as np
import pytest

from marvelmind_bridge.estimation.clock_sync import (CLOCK_FOREIGN, CLOCK_OK, CLOCK_RESET,
                                                     ClockSync, ClockSyncSettings)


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
    sync = ClockSync(ClockSyncSettings(jump_threshold_s=0.15, jump_confirmations=3,
                                       confirm_s=0.15))
    for k in range(10):
        sync.receipt_time(5, 500.0 + 0.1 * k, 100.0 + 0.1 * k)
    # wake-up: the device clock restarts at 0 while ROS time goes on; the first samples of the
    # new clock are held out (no fix at a wrong time reaches a filter) ...
    assert sync.classify(5, 0.0, 101.0).status == CLOCK_FOREIGN
    assert sync.receipt_time(5, 0.1, 101.1) is None
    # ... the third, 0.2 s after the first, re-synchronises
    verdict = sync.classify(5, 0.2, 101.2)
    assert (verdict.status, verdict.receipt_time_s) == (CLOCK_RESET, pytest.approx(101.2))
    assert (sync.resets, sync.foreign_clocks) == (1, 0)
    assert sync.receipt_time(5, 0.3, 101.35) == pytest.approx(101.3)
    # and the old clock is gone for good: nothing else is flagged
    for k in range(1, 50):
        assert sync.classify(5, 0.3 + 0.1 * k, 101.3 + 0.1 * k + 0.01 * (k % 3)).status == \
            CLOCK_OK
    assert sync.resets == 1


def test_interleaved_second_clock_is_foreign_and_the_current_clock_stays():
    sync = ClockSync(ClockSyncSettings(jump_threshold_s=0.15, jump_confirmations=3,
                                       confirm_s=0.15))
    for k in range(20):
        sync.receipt_time(5, 500.0 + 0.0625 * k, 100.0 + 0.0625 * k)
    # 500 messages per second of another clock (started 0.2 s ago) between the real 16 Hz ones
    foreign_held, real_times = 0, []
    for k in range(20, 52):
        t = 100.0 + 0.0625 * k
        for j in range(31):
            receipt = t + 0.002 * (j + 1)
            verdict = sync.classify(5, 0.2 + (receipt - 101.25), receipt)
            foreign_held += verdict.status == CLOCK_FOREIGN
            assert verdict.status != CLOCK_RESET
        verdict = sync.classify(5, 500.0 + 0.0625 * (k + 1), t + 0.0625)
        assert verdict.status == CLOCK_OK
        real_times.append(verdict.receipt_time_s - (t + 0.0625))
    assert foreign_held == 32 * 31
    assert sync.resets == 0 and sync.foreign_clocks >= 1
    assert max(abs(e) for e in real_times) < 1e-9


def test_wrap_of_the_device_counter_and_jitter_are_not_flagged():
    rng = np.random.default_rng(1)
    sync = ClockSync(ClockSyncSettings(jump_threshold_s=0.15))
    wrap_s = 2 ** 32 * 0.001
    for k in range(400):
        receipt = 1000.0 + 0.0625 * k + abs(rng.normal(0.0, 0.02))
        device = (wrap_s - 10.0 + 0.0625 * k) % wrap_s      # wraps after 160 samples
        verdict = sync.classify(5, device, receipt, wrap_s)
        assert verdict.status == CLOCK_OK, k
        assert abs(verdict.receipt_time_s - (1000.0 + 0.0625 * k)) < 0.06
    assert (sync.resets, sync.foreign_clocks) == (0, 0)


def test_rate_mismatch_error_stays_bounded():
    sync = ClockSync(ClockSyncSettings(jump_threshold_s=0.15))
    worst, used = 0.0, 0
    for k in range(200):
        receipt = 100.0 + 0.1 * k
        device = 0.05 * k          # a bag played at twice the recorded speed
        out = sync.receipt_time(5, device, receipt)
        if out is not None:
            used += 1
            worst = max(worst, abs(receipt - out))
    # what is used is off by at most the threshold plus one sample's drift (a late sample)
    assert worst <= 0.15 + 0.05 + 1e-9
    assert used >= 100              # and most samples are used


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
