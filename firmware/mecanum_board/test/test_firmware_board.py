"""MotorBoard.tick() on the simulated motors: banner, report rate, speed tracking, watchdog, errors, polarity."""
import math

import pytest

import board
import config
from hal_sim import TICKS_PERIOD, ManualClock, SimHal
from mecanum_base.driver.motor_protocol import (EncoderFrame, EncoderTracker, InfoFrame, checksum,
                                         encode_speed_command, parse_board_line)
from protocol import FLAG_DRIVER_FAULT, FLAG_HEARTBEAT_STOP, FLAG_UNDERVOLTAGE


class Bench:
    """A board on simulated motors, a manual clock, and a host that sends V frames at 20 Hz."""

    def __init__(self, start_raw_counts=(0, 0, 0, 0), start_ticks_ms=0, **overrides):
        self.config = board.config_with(config, **overrides)
        self.clock = ManualClock(50.0)
        self.hal = SimHal(self.config, clock=self.clock, start_raw_counts=start_raw_counts,
                          start_ticks_ms=start_ticks_ms)
        self.hal.log_duties = True
        self.board = board.MotorBoard(self.hal, self.config)
        self.seq = 0
        self.frames = []             # (clock time, host-parsed frame)

    def send(self, speeds):
        self.last_send_time = self.clock()
        self.hal.link.host_write(encode_speed_command(self.seq, speeds))
        self.seq += 1

    def run(self, seconds, speeds=None, send_period_s=0.05):
        """Tick every ms for ``seconds``; with ``speeds``, the host commands them at 20 Hz."""
        steps = int(round(seconds * 1000))
        every = int(round(send_period_s * 1000))
        for step in range(steps):
            if speeds is not None and step % every == 0:
                self.send(speeds)
            self.board.tick()
            self.clock.advance(0.001)
            for line in self.hal.link.take_lines():
                self.frames.append((self.clock(), parse_board_line(line)))

    def encoder_frames(self, since=0.0):
        return [f for t, f in self.frames if isinstance(f, EncoderFrame) and t >= since]

    def infos(self, since=0.0):
        return [f.text for t, f in self.frames if isinstance(f, InfoFrame) and t >= since]


def test_boot_banner_names_firmware_and_protocol_version():
    bench = Bench()
    bench.run(0.001)
    banner = bench.infos()[0]
    assert 'mecanum_board firmware %s' % config.FIRMWARE_VERSION in banner
    assert 'protocol %s' % config.PROTOCOL_VERSION in banner
    assert all(bench.hal.motors[i].duty == 0.0 for i in range(4))


def test_encoder_frames_at_50_hz_with_board_time():
    bench = Bench()
    bench.run(1.0)
    frames = bench.encoder_frames()
    assert len(frames) == 50
    times = [f.board_time_ms for f in frames]
    assert all(b - a == config.REPORT_PERIOD_MS for a, b in zip(times, times[1:]))
    # no command yet: stopped by the watchdog, and said so
    assert all(f.flags == FLAG_HEARTBEAT_STOP for f in frames)


def test_wheels_track_the_commanded_speeds_and_the_host_measures_them():
    bench = Bench(start_raw_counts=(2**32 - 300, 2**31 - 10, 5, 2**32 - 1))
    target = [10.0, -5.0, 2.0, 25.0]
    bench.run(1.5, target)
    for got, want in zip(bench.hal.wheel_speeds(), target):
        assert got == pytest.approx(want, abs=0.02 * abs(want) + 0.05)
    tracker = EncoderTracker(config.COUNTS_PER_REV)
    measured = []
    for enc in bench.encoder_frames(since=bench.clock() - 0.5):
        assert enc.flags == 0
        if tracker.update(enc):
            measured.append(list(tracker.speeds))
    for wheel, want in enumerate(target):
        mean = sum(m[wheel] for m in measured) / len(measured)
        assert mean == pytest.approx(want, abs=0.02 * abs(want) + 0.05)


def test_commands_above_the_limit_are_clipped():
    bench = Bench(MAX_SPEED_RAD_S=8.0)
    bench.run(0.3, [50.0, -50.0, 1.0, 0.0])
    assert bench.board.targets == [8.0, -8.0, 1.0, 0.0]


def test_watchdog_brakes_after_250_ms_and_recovers_on_the_next_command():
    bench = Bench()
    bench.run(1.0, [6.0] * 4)
    last_command = bench.last_send_time
    bench.run(0.5)                                 # the host goes silent
    brakes = [t for t, motor, duty in bench.hal.duty_log if duty == 'brake' and t > last_command]
    stop_delay = brakes[0] - last_command
    # the first control step at or after the timeout: within one control period of it
    assert config.HEARTBEAT_TIMEOUT_MS - 1e-6 <= stop_delay * 1000.0 \
        <= config.HEARTBEAT_TIMEOUT_MS + config.CONTROL_PERIOD_MS + 1e-6
    assert all(abs(s) < 0.05 for s in bench.hal.wheel_speeds())
    flags = [f.flags for f in bench.encoder_frames(since=last_command + 0.3)]
    assert flags and all(f & FLAG_HEARTBEAT_STOP for f in flags)
    assert bench.board.watchdog.trips == 1
    resume = bench.clock()
    bench.run(1.0, [6.0] * 4)
    assert all(s == pytest.approx(6.0, abs=0.15) for s in bench.hal.wheel_speeds())
    assert all(f.flags == 0 for f in bench.encoder_frames(since=resume + 0.05))
    # the resumed host also hears the banner again
    assert any('mecanum_board firmware' in text for text in bench.infos(since=resume))


def test_commands_keep_the_watchdog_fed_at_the_host_rate():
    bench = Bench()
    bench.run(2.0, [3.0] * 4, send_period_s=0.2)   # slower than the host's rate but < 250 ms
    assert bench.board.watchdog.trips == 0
    assert bench.board.commands_received == 10


def test_bad_checksum_gives_an_error_report_and_changes_nothing():
    bench = Bench()
    bench.run(0.5, [4.0] * 4)
    body = 'V,99,20.000,20.000,20.000,20.000'
    bench.hal.link.host_write(('$%s*00\n' % body).encode())
    t0 = bench.clock()
    bench.run(0.3, [4.0] * 4)
    errors = [text for text in bench.infos(since=t0) if text.startswith('error:')]
    assert errors == ['error: bad checksum (got 00, expected %s) (bad frames: 1)' % checksum(body)]
    assert bench.board.targets == [4.0] * 4
    assert bench.board.bad_frames == 1


@pytest.mark.parametrize('line, reason', [
    (b'$' + b'7' * 300 + b'\n', 'line longer than 120 bytes'),
    (b'\x00\x01 line noise\n', 'non-printable byte 0x00'),
    (b'hello\n', 'line does not start with $'),
])
def test_garbage_is_reported_with_its_reason(line, reason):
    bench = Bench()
    bench.hal.link.host_write(line)
    bench.run(0.01)
    assert bench.infos()[1] == 'error: %s (bad frames: 1)' % reason


def test_error_reports_are_rate_limited_but_count_every_bad_frame():
    bench = Bench()
    bench.hal.link.host_write(b'noise\n' * 50)
    bench.run(0.25)
    errors = [text for text in bench.infos() if text.startswith('error:')]
    assert errors[0].endswith('(bad frames: 1)')      # the first one at once
    assert errors[1:] == ['error: line does not start with $ (bad frames: 50)']  # then 100 ms later
    assert bench.board.bad_frames == 50


def test_lost_commands_are_counted_from_the_sequence_numbers():
    bench = Bench()
    for seq in (65533, 65534, 1, 2):     # 65535 and 0 lost across the wrap
        bench.seq = seq
        bench.send([1.0] * 4)
    bench.run(0.01)
    assert bench.board.commands_received == 4
    assert bench.board.commands_lost == 2


def test_polarity_settings_flip_motor_and_encoder_of_one_wheel():
    # Motor 0 wired backwards (so is its encoder): the settings restore the positive direction.
    bench = Bench(MOTOR_INVERT=(-1, 1, 1, 1), ENCODER_INVERT=(-1, 1, 1, 1))
    bench.run(1.0, [5.0, 5.0, 0.0, 0.0])
    physical = bench.hal.wheel_speeds()
    assert physical[0] == pytest.approx(-5.0, abs=0.1)   # the shaft turns the other way...
    assert physical[1] == pytest.approx(5.0, abs=0.1)
    frames = bench.encoder_frames()
    assert frames[-1].counts[0] > frames[-10].counts[0]  # ...and is reported as positive motion
    assert bench.board.encoders[0].speed == pytest.approx(5.0, abs=0.3)


def test_only_the_encoder_inverted_runs_away_a_polarity_mistake_to_check_for():
    # A wrong ENCODER_INVERT makes the loop positive feedback: the duty goes to the limit.
    bench = Bench(ENCODER_INVERT=(-1, 1, 1, 1))
    bench.run(1.0, [5.0, 0.0, 0.0, 0.0])
    assert bench.board.duties[0] == config.DUTY_LIMIT


def test_uptime_keeps_counting_across_the_tick_wrap():
    bench = Bench(start_ticks_ms=TICKS_PERIOD - 300)
    bench.run(1.0)
    times = [f.board_time_ms for f in bench.encoder_frames()]
    assert all(b - a == config.REPORT_PERIOD_MS for a, b in zip(times, times[1:]))


def test_16_bit_counters_wrap_without_a_jump():
    # motor 0 counts down through 0, motor 3 up through 65535
    bench = Bench(ENCODER_COUNTER_BITS=16, start_raw_counts=(500, 0, 0, 65000))
    bench.run(2.0, [-20.0, 0.0, 0.0, 20.0])
    assert bench.hal.read_encoder(0) > 50000 and bench.hal.read_encoder(3) < 10000
    counts = [f.counts for f in bench.encoder_frames()]
    expected_step = 20.0 * config.COUNTS_PER_REV / (2 * math.pi) * 0.02
    for a, b in zip(counts[-50:], counts[-49:]):
        assert a[0] - b[0] == pytest.approx(expected_step, abs=4)
        assert b[3] - a[3] == pytest.approx(expected_step, abs=4)
    for motor in (0, 3):
        true_counts = bench.hal.motors[motor].angle_rad * config.COUNTS_PER_REV / (2 * math.pi)
        assert counts[-1][motor] == pytest.approx(true_counts, abs=expected_step + 2)


def test_fault_and_undervoltage_flags():
    bench = Bench()
    bench.hal.driver_fault_active = True
    bench.run(0.1, [1.0] * 4)
    assert bench.encoder_frames()[-1].flags == FLAG_DRIVER_FAULT
    bench.hal.driver_fault_active = False
    bench.hal.undervoltage_active = True
    bench.run(0.1, [1.0] * 4)
    assert bench.encoder_frames()[-1].flags == FLAG_UNDERVOLTAGE


def test_report_period_must_be_a_multiple_of_the_control_period():
    with pytest.raises(ValueError):
        Bench(REPORT_PERIOD_MS=15)


def test_unknown_config_override_is_refused():
    with pytest.raises(AttributeError):
        board.config_with(config, PID_KQ=1.0)
