"""Heartbeat watchdog: expired when no valid V frame arrived for the timeout (and before the first).

Times are the board's 32-bit uptime in ms; differences are taken modulo 2^32, so it keeps
working when the uptime wraps after 49.7 days.
"""

UPTIME_MODULUS = 1 << 32


class HeartbeatWatchdog:
    def __init__(self, timeout_ms):
        if timeout_ms <= 0:
            raise ValueError('timeout_ms must be > 0, got %r' % (timeout_ms,))
        self.timeout_ms = timeout_ms
        self._last_feed_ms = None
        self.trips = 0
        self._expired = True

    def feed(self, now_ms):
        """A valid command arrived; returns True if this ends a stop (commands resume)."""
        self._last_feed_ms = now_ms
        resumed = self._expired
        self._expired = False
        return resumed

    def expired(self, now_ms):
        """True while the motors must be stopped; counts each transition into the stop."""
        if self._expired:
            return True
        if (now_ms - self._last_feed_ms) % UPTIME_MODULUS >= self.timeout_ms:
            self._expired = True
            self.trips += 1
        return self._expired
