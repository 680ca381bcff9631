"""Simulated hardware for CPython: first-order DC motors with wrapping encoder counters, a clock, a serial link.

Implements the HAL interface of board.py, so the firmware's own logic runs unchanged in tests and
behind a pty (sim_board.py). Each motor follows its duty as an exact first-order lag,
``tau * dw/dt = duty * no_load_speed - w`` (braking is duty 0), integrated exactly between HAL
calls because the duty is constant in between; the encoder counts the integrated angle into a
counter of the configured width, starting at an arbitrary raw value so that wrap-around happens.
"""
import math
import threading
import time

# MicroPython's time.ticks_ms() on the RP2040 wraps at 2^30: the simulated ticks do the same, so
# the firmware's uptime arithmetic is exercised as on the board.
TICKS_PERIOD = 1 << 30


class ManualClock:
    """Time that moves only when a test says so."""

    def __init__(self, start_s=0.0):
        self.now_s = start_s

    def __call__(self):
        return self.now_s

    def advance(self, seconds):
        self.now_s += seconds


class DcMotorModel:
    """One motor and its encoder: exact first-order speed response to a constant duty."""

    def __init__(self, no_load_speed_rad_s, time_constant_s, counts_per_rev, counter_bits,
                 start_raw=0):
        self.no_load_speed_rad_s = no_load_speed_rad_s
        self.time_constant_s = time_constant_s
        self.counts_per_rad = counts_per_rev / (2.0 * math.pi)
        self.counter_modulus = 1 << counter_bits
        self.speed_rad_s = 0.0
        self.angle_rad = 0.0
        self.duty = 0.0
        self._start_raw = start_raw
        # Extra ticks on the counter (a wiring fault, or a test forcing a wrap).
        self.raw_offset = 0

    def step(self, dt):
        if dt <= 0:
            return
        steady = self.duty * self.no_load_speed_rad_s
        if self.time_constant_s <= 0:
            self.angle_rad += steady * dt
            self.speed_rad_s = steady
            return
        decay = math.exp(-dt / self.time_constant_s)
        self.angle_rad += steady * dt + (self.speed_rad_s - steady) * self.time_constant_s * (1.0 - decay)
        self.speed_rad_s = steady + (self.speed_rad_s - steady) * decay

    def raw_count(self):
        counts = int(math.floor(self.angle_rad * self.counts_per_rad))
        return (self._start_raw + self.raw_offset + counts) % self.counter_modulus


class BufferLink:
    """An in-memory serial link: tests put host bytes in and take the board's output."""

    def __init__(self):
        self._lock = threading.Lock()
        self._to_board = bytearray()
        self.from_board = bytearray()

    def host_write(self, data):
        with self._lock:
            self._to_board += data

    def read(self):
        with self._lock:
            data, self._to_board = bytes(self._to_board), bytearray()
        return data

    def write(self, data):
        with self._lock:
            self.from_board += data

    def take_lines(self):
        """The complete lines the board sent since the last call (without newlines)."""
        with self._lock:
            *lines, rest = bytes(self.from_board).split(b'\n')
            self.from_board = bytearray(rest)
        return lines


class SimHal:
    """The board.py HAL over four DcMotorModels, a clock (seconds) and a serial link."""

    def __init__(self, config, clock=time.monotonic, link=None, no_load_speed_rad_s=34.5,
                 time_constant_s=0.05, start_raw_counts=(0, 0, 0, 0), start_ticks_ms=0):
        self.clock = clock
        self.link = link if link is not None else BufferLink()
        self.motors = [DcMotorModel(no_load_speed_rad_s, time_constant_s, config.COUNTS_PER_REV,
                                    config.ENCODER_COUNTER_BITS, start_raw_counts[i])
                       for i in range(4)]
        self.duty_log = []                 # (time, motor, duty or 'brake') of every HAL call
        self.log_duties = False
        self.driver_fault_active = False
        self.undervoltage_active = False
        self._lock = threading.Lock()
        self._physics_time = clock()
        self._ticks_origin_s = clock()
        self._start_ticks_ms = start_ticks_ms

    def _advance_physics(self):
        now = self.clock()
        with self._lock:
            dt, self._physics_time = now - self._physics_time, now
            for motor in self.motors:
                motor.step(dt)

    # ---- HAL interface -------------------------------------------------------------------------
    def ticks_ms(self):
        # Rounded, not truncated: a manual clock stepping 0.001 s must give whole, even ms steps.
        elapsed_ms = int(round((self.clock() - self._ticks_origin_s) * 1000.0))
        return (self._start_ticks_ms + elapsed_ms) % TICKS_PERIOD

    @staticmethod
    def ticks_diff(newer, older):
        """MicroPython's time.ticks_diff: the signed difference on the wrapping tick circle."""
        half = TICKS_PERIOD // 2
        return ((newer - older + half) % TICKS_PERIOD) - half

    def read_encoder(self, index):
        self._advance_physics()
        return self.motors[index].raw_count()

    def set_duty(self, index, duty):
        self._advance_physics()
        self.motors[index].duty = max(-1.0, min(1.0, duty))
        if self.log_duties:
            self.duty_log.append((self.clock(), index, duty))

    def brake(self, index):
        self._advance_physics()
        self.motors[index].duty = 0.0
        if self.log_duties:
            self.duty_log.append((self.clock(), index, 'brake'))

    def serial_read(self):
        return self.link.read()

    def serial_write(self, data):
        self.link.write(data)

    def driver_fault(self):
        return self.driver_fault_active

    def supply_undervoltage(self):
        return self.undervoltage_active

    # ---- for tests -----------------------------------------------------------------------------
    def wheel_speeds(self):
        self._advance_physics()
        return [motor.speed_rad_s for motor in self.motors]
