"""Encoder arithmetic: wrapping 16/32-bit counters in both directions, int32 totals, windowed speed."""
import math

import pytest

from encoder import WheelEncoder, counter_delta, wrap_int32
from mecanum_base.driver.motor_protocol import EncoderTracker, parse_board_line
from protocol import encoder_frame


@pytest.mark.parametrize('bits, old, new, expected', [
    (16, 65530, 4, 10),              # forward across the 16-bit wrap
    (16, 4, 65530, -10),             # backward across it
    (16, 100, 32867, 32767),         # largest forward step
    (16, 100, 32868, -32768),        # half the range is read as backwards
    (32, 2**32 - 3, 5, 8),
    (32, 5, 2**32 - 3, -8),
    (32, 2**31 - 1, 2**31 + 1, 2),   # the sign bit is nothing special for an unsigned counter
    (32, 123, 123, 0),
])
def test_counter_delta_across_wrap_both_directions(bits, old, new, expected):
    assert counter_delta(new, old, bits) == expected


@pytest.mark.parametrize('value, expected', [
    (2**31 - 1, 2**31 - 1), (2**31, -2**31), (2**31 + 5, -2**31 + 5),
    (-2**31, -2**31), (-2**31 - 1, 2**31 - 1), (0, 0), (-7, -7)])
def test_wrap_int32(value, expected):
    assert wrap_int32(value) == expected


def test_total_count_wraps_at_int32_and_host_sees_continuous_motion():
    enc = WheelEncoder(counter_bits=16, counts_per_rev=1000.0)
    enc.update(65500, 0.0)
    enc.total = 2**31 - 20            # as after a long time of driving forward
    enc.update(40, 0.02)              # +76 counts, also across the 16-bit wrap
    assert enc.total == -2**31 + 56
    tracker = EncoderTracker(1000.0)
    tracker.update(parse_board_line(encoder_frame(1000, [2**31 - 20, 0, 0, 0], 0)))
    assert tracker.update(parse_board_line(encoder_frame(1020, [enc.total, 0, 0, 0], 0)))
    assert tracker.speeds[0] == pytest.approx(76 * 2 * math.pi / 1000.0 / 0.02)


def test_inverted_encoder_counts_the_other_way():
    enc = WheelEncoder(counter_bits=32, counts_per_rev=1000.0, sign=-1)
    enc.update(10, 0.0)
    enc.update(2**32 - 10, 0.01)      # the counter went down by 20
    assert enc.total == 20
    assert enc.speed > 0


def test_speed_is_counts_over_the_window_duration():
    enc = WheelEncoder(counter_bits=32, counts_per_rev=1000.0, window=2)
    enc.update(0, 0.0)                # first read: the baseline, no speed yet
    assert enc.speed == 0.0
    enc.update(10, 0.01)
    assert enc.speed == pytest.approx(10 * 2 * math.pi / 1000.0 / 0.01)
    enc.update(30, 0.01)
    assert enc.speed == pytest.approx(30 * 2 * math.pi / 1000.0 / 0.02)
    enc.update(30, 0.01)              # the 10-count step left the window
    assert enc.speed == pytest.approx(20 * 2 * math.pi / 1000.0 / 0.02)
