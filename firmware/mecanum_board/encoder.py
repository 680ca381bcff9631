"""Encoder arithmetic: signed increments of wrapping hardware counters, int32 totals, speed.

Hardware counters (the PIO's 32-bit register, or a 16-bit timer on other boards) wrap; as long
as a counter moves by less than half its range between two reads, the increment modulo the range,
taken as a signed number, is the true motion in either direction.
"""

INT32_MODULUS = 1 << 32
INT32_HALF = 1 << 31


def counter_delta(new_raw, old_raw, bits):
    """Signed increment from ``old_raw`` to ``new_raw`` of a ``bits``-wide wrapping counter."""
    modulus = 1 << bits
    delta = (new_raw - old_raw) % modulus
    if delta >= modulus >> 1:
        delta -= modulus
    return delta


def wrap_int32(value):
    """``value`` wrapped into the int32 range, as the E frame's counts are (2^31 -> -2^31)."""
    return (value + INT32_HALF) % INT32_MODULUS - INT32_HALF


class WheelEncoder:
    """Turns raw counter reads of one motor into an int32 total count and a windowed speed.

    ``sign`` (+1/-1) flips the counting direction (config.ENCODER_INVERT); the speed is counts
    over the last ``window`` updates divided by their duration, in rad/s.
    """

    def __init__(self, counter_bits, counts_per_rev, sign=1, window=4):
        if window < 1:
            raise ValueError('window must be >= 1, got %r' % (window,))
        self.counter_bits = counter_bits
        self.rad_per_count = 2.0 * 3.141592653589793 / counts_per_rev
        self.sign = sign
        self.window = window
        self.total = 0
        self.speed = 0.0
        self._last_raw = None
        # Ring of the last increments and their durations: the speed window.
        self._counts = [0] * window
        self._dts = [0.0] * window
        self._index = 0

    def update(self, raw, dt):
        """Feed a fresh counter read taken ``dt`` seconds after the previous one."""
        if self._last_raw is None:
            self._last_raw = raw
            return
        delta = self.sign * counter_delta(raw, self._last_raw, self.counter_bits)
        self._last_raw = raw
        self.total = wrap_int32(self.total + delta)
        self._counts[self._index] = delta
        self._dts[self._index] = dt
        self._index = (self._index + 1) % self.window
        duration = sum(self._dts)
        self.speed = sum(self._counts) * self.rad_per_count / duration if duration > 0 else 0.0
