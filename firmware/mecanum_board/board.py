"""The firmware's logic: serial frames in, speed PID per wheel, watchdog, E/I frames out.

``MotorBoard.tick()`` is the whole main loop body; main.py calls it forever on the Pico with
hal_rp2, the tests call it with hal_sim. It never blocks: it takes the bytes that are there,
runs the control step when its period has come (CONTROL_PERIOD_MS, on the board's uptime) and
sends an E frame every REPORT_PERIOD_MS, latched in the same control step as the counts.

A HAL object provides: ``ticks_ms()``, ``ticks_diff(a, b)`` (MicroPython's wrapping tick
semantics), ``read_encoder(i)`` (raw counter of motor i, ENCODER_COUNTER_BITS wide),
``set_duty(i, duty)`` (-1..1 in the motor's own direction, after MOTOR_INVERT), ``brake(i)``,
``serial_read()`` (bytes available now, maybe b''), ``serial_write(data)``, ``driver_fault()``
and ``supply_undervoltage()``.
"""
import protocol
from encoder import WheelEncoder
from pid import SpeedPid, clamp
from watchdog import HeartbeatWatchdog

MOTOR_COUNT = 4
UPTIME_MODULUS = 1 << 32
# After this many missed control periods (a long garbage collection, a blocked USB write) the
# schedule restarts from now instead of running the missed steps back to back.
MAX_CATCH_UP_PERIODS = 5
# A sequence jump this large is a restarted host, not lost frames.
MAX_COUNTED_SEQ_GAP = 1000


class ConfigView:
    """A config module's upper-case settings as attributes, some of them replaced (for tests)."""

    def __init__(self, module, overrides):
        for name in dir(module):
            if name.isupper():
                setattr(self, name, getattr(module, name))
        for name in overrides:
            if not hasattr(self, name):
                raise AttributeError('config has no setting %s' % name)
            setattr(self, name, overrides[name])


def config_with(module, **overrides):
    return ConfigView(module, overrides)


def banner_text(config):
    return ('mecanum_board firmware %s, protocol %s: %.0f counts/rev, PID %d Hz, '
            'E frames %d Hz, heartbeat timeout %d ms'
            % (config.FIRMWARE_VERSION, config.PROTOCOL_VERSION, config.COUNTS_PER_REV,
               1000 // config.CONTROL_PERIOD_MS, 1000 // config.REPORT_PERIOD_MS,
               config.HEARTBEAT_TIMEOUT_MS))


class MotorBoard:
    def __init__(self, hal, config):
        if config.REPORT_PERIOD_MS % config.CONTROL_PERIOD_MS:
            raise ValueError('REPORT_PERIOD_MS (%d) must be a multiple of CONTROL_PERIOD_MS (%d)'
                             % (config.REPORT_PERIOD_MS, config.CONTROL_PERIOD_MS))
        self.hal = hal
        self.config = config
        self.motor_signs = [1 if s >= 0 else -1 for s in config.MOTOR_INVERT]
        self.encoders = [WheelEncoder(config.ENCODER_COUNTER_BITS, config.COUNTS_PER_REV,
                                      1 if config.ENCODER_INVERT[i] >= 0 else -1,
                                      config.SPEED_WINDOW_PERIODS)
                         for i in range(MOTOR_COUNT)]
        self.pids = [SpeedPid(config.PID_KP, config.PID_KI, config.PID_KD, config.PID_KF,
                              config.DUTY_LIMIT) for _ in range(MOTOR_COUNT)]
        self.watchdog = HeartbeatWatchdog(config.HEARTBEAT_TIMEOUT_MS)
        self.lines = protocol.LineAssembler()
        self.targets = [0.0] * MOTOR_COUNT
        self.duties = [0.0] * MOTOR_COUNT
        self.flags = protocol.FLAG_HEARTBEAT_STOP
        self.commands_received = 0
        self.commands_lost = 0
        self.bad_frames = 0
        self.reports_sent = 0
        self._last_seq = None
        self._pending_error = None
        self._last_error_report_ms = None
        self._reports_per_control = config.REPORT_PERIOD_MS // config.CONTROL_PERIOD_MS
        self._control_steps = 0
        self._last_ticks = hal.ticks_ms()
        self.uptime_ms = 0
        self._next_control_ms = 0
        self._last_control_ms = None
        for i in range(MOTOR_COUNT):
            hal.brake(i)
        self.send_banner()

    # ---- time ----------------------------------------------------------------------------------
    def _advance_uptime(self):
        """The 32-bit uptime of the E frames, from the HAL's shorter wrapping ticks."""
        now = self.hal.ticks_ms()
        elapsed = self.hal.ticks_diff(now, self._last_ticks)
        if elapsed > 0:
            self.uptime_ms = (self.uptime_ms + elapsed) % UPTIME_MODULUS
            self._last_ticks = now
        return self.uptime_ms

    def _since(self, earlier_ms):
        return (self.uptime_ms - earlier_ms) % UPTIME_MODULUS

    # ---- the main loop body --------------------------------------------------------------------
    def tick(self):
        """Everything due now; call it as often as possible (at least every millisecond or two)."""
        self._advance_uptime()
        data = self.hal.serial_read()
        if data:
            self.receive(data)
        if self._since(self._next_control_ms) < UPTIME_MODULUS // 2:
            self.control_step()
            period = self.config.CONTROL_PERIOD_MS
            self._next_control_ms = (self._next_control_ms + period) % UPTIME_MODULUS
            if self._since(self._next_control_ms) < UPTIME_MODULUS // 2 and \
                    self._since(self._next_control_ms) > MAX_CATCH_UP_PERIODS * period:
                self._next_control_ms = (self.uptime_ms + period) % UPTIME_MODULUS
        self._flush_error_report()

    def receive(self, data):
        lines, overlong = self.lines.feed(data)
        for _ in range(overlong):
            self._bad_frame('line longer than %d bytes' % protocol.MAX_LINE_BYTES)
        for line in lines:
            self.handle_line(line)

    def handle_line(self, line):
        if not line or line == b'\r':
            return
        try:
            seq, speeds = protocol.parse_speed_command(line)
        except protocol.FrameError as exc:
            self._bad_frame(str(exc))
            return
        self.commands_received += 1
        if self._last_seq is not None:
            gap = protocol.seq_gap(self._last_seq, seq)
            if gap <= MAX_COUNTED_SEQ_GAP:
                self.commands_lost += gap
        self._last_seq = seq
        limit = self.config.MAX_SPEED_RAD_S
        self.targets = [clamp(s, -limit, limit) for s in speeds]
        if self.watchdog.feed(self.uptime_ms):
            # Commands resume after a stop: a host that just (re)connected also hears who we are.
            self.send_banner()

    def control_step(self):
        now = self.uptime_ms
        dt = 0.0
        if self._last_control_ms is not None:
            dt = ((now - self._last_control_ms) % UPTIME_MODULUS) / 1000.0
        self._last_control_ms = now
        raw = [self.hal.read_encoder(i) for i in range(MOTOR_COUNT)]
        for i in range(MOTOR_COUNT):
            self.encoders[i].update(raw[i], dt)
        stopped = self.watchdog.expired(now)
        if stopped:
            self.targets = [0.0] * MOTOR_COUNT
        for i in range(MOTOR_COUNT):
            self._drive(i, self.targets[i], dt)
        self.flags = self._read_flags(stopped)
        self._control_steps += 1
        if self._control_steps % self._reports_per_control == 0:
            self.send_report(now)

    def _drive(self, index, target, dt):
        if target == 0.0:
            # A stopped wheel is braked, not servoed: no hum, no creeping integral.
            self.pids[index].reset()
            self.duties[index] = 0.0
            self.hal.brake(index)
            return
        duty = self.pids[index].update(target, self.encoders[index].speed, dt)
        self.duties[index] = duty
        self.hal.set_duty(index, self.motor_signs[index] * duty)

    def _read_flags(self, stopped):
        flags = protocol.FLAG_HEARTBEAT_STOP if stopped else 0
        if self.hal.driver_fault():
            flags |= protocol.FLAG_DRIVER_FAULT
        if self.hal.supply_undervoltage():
            flags |= protocol.FLAG_UNDERVOLTAGE
        return flags

    # ---- frames out ----------------------------------------------------------------------------
    def send_report(self, latched_ms):
        counts = [encoder.total for encoder in self.encoders]
        self.hal.serial_write(protocol.encoder_frame(latched_ms, counts, self.flags))
        self.reports_sent += 1

    def send_banner(self):
        self.hal.serial_write(protocol.info_frame(banner_text(self.config)))

    def _bad_frame(self, reason):
        self.bad_frames += 1
        self._pending_error = reason
        self._flush_error_report()

    def _flush_error_report(self):
        """Send the latest error, at most one report per ERROR_REPORT_MIN_INTERVAL_MS."""
        if self._pending_error is None:
            return
        if self._last_error_report_ms is not None and \
                self._since(self._last_error_report_ms) < self.config.ERROR_REPORT_MIN_INTERVAL_MS:
            return
        self.hal.serial_write(protocol.info_frame(
            'error: %s (bad frames: %d)' % (self._pending_error, self.bad_frames)))
        self._pending_error = None
        self._last_error_report_ms = self.uptime_ms
