"""Speed PID of one wheel: feed-forward + PI + derivative on the measurement, clamped, anti-windup.

    duty = kf * target + kp * error + integral - kd * d(measured)/dt,   clipped to +-output_limit

The integral is kept in output units (ki * sum(error * dt)) so that changing ki at run time does
not make the output jump. Anti-windup by conditional integration: while the output is clipped,
the error is only integrated when it pulls the output back inside the limit; in addition the
integral alone can never exceed the limit.
"""


def clamp(value, low, high):
    if value < low:
        return low
    if value > high:
        return high
    return value


class SpeedPid:
    def __init__(self, kp, ki, kd, kf, output_limit):
        if output_limit <= 0:
            raise ValueError('output_limit must be > 0, got %r' % (output_limit,))
        self.kp = kp
        self.ki = ki
        self.kd = kd
        self.kf = kf
        self.output_limit = output_limit
        self.reset()

    def reset(self):
        """Forget the integral and the last measurement (after a brake or watchdog stop)."""
        self.integral = 0.0
        self._last_measured = None
        self.output = 0.0

    def update(self, target, measured, dt):
        """One control step of ``dt`` seconds; returns the clipped output (duty in -1..1)."""
        limit = self.output_limit
        error = target - measured
        derivative = 0.0
        if self._last_measured is not None and dt > 0:
            derivative = (measured - self._last_measured) / dt
        self._last_measured = measured
        without_integral = self.kf * target + self.kp * error - self.kd * derivative
        candidate = self.integral + self.ki * error * dt
        candidate = clamp(candidate, -limit, limit)
        unclipped = without_integral + candidate
        pulls_back = (unclipped > limit and candidate < self.integral) or \
                     (unclipped < -limit and candidate > self.integral)
        if -limit <= unclipped <= limit or pulls_back:
            self.integral = candidate
        self.output = clamp(without_integral + self.integral, -limit, limit)
        return self.output
