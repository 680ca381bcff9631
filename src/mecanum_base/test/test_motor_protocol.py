"""Unit tests of the motor-board line protocol and of the serial link against a real pty."""
import math
import os
import time

import pytest

from mecanum_base.driver.motor_link import MotorBoardLink
from mecanum_base.driver.motor_protocol import (EncoderFrame, EncoderTracker, InfoFrame, ProtocolError,
                                         checksum, describe_flags, encode_encoder_frame,
                                         encode_speed_command, frame, parse_board_line,
                                         parse_host_line)


def test_checksum_is_xor_of_body():
    # 'V' ^ ',' ^ '1' = 0x56 ^ 0x2C ^ 0x31 = 0x4B
    assert checksum('V,1') == '4B'
    assert frame('V,1') == b'$V,1*4B\n'


def test_speed_command_format():
    line = encode_speed_command(7, [1.0, -2.5, 0.0, 3.14159])
    assert line.startswith(b'$V,7,1.000,-2.500,0.000,3.142*')
    assert line.endswith(b'\n')
    assert parse_host_line(line) == (7, [1.0, -2.5, 0.0, 3.142])


def test_speed_command_sequence_wraps_and_refuses_nan():
    assert parse_host_line(encode_speed_command(65537, [0, 0, 0, 0]))[0] == 1
    with pytest.raises(ValueError):
        encode_speed_command(0, [0.0, float('nan'), 0.0, 0.0])
    with pytest.raises(ValueError):
        encode_speed_command(0, [0.0, 0.0, 0.0])


def test_encoder_frame_round_trip():
    line = encode_encoder_frame(123456, [10, -20, 30, -2147483648], flags=1)
    parsed = parse_board_line(line)
    assert parsed == EncoderFrame(board_time_ms=123456, counts=(10, -20, 30, -2147483648), flags=1)
    assert parse_board_line(line.replace(b'\n', b'\r\n')) == parsed


def test_info_frame():
    assert parse_board_line(frame('I,mecanum board fw 1.2')) == InfoFrame('mecanum board fw 1.2')


@pytest.mark.parametrize('line,why', [
    (b'$E,1,2,3,4,5,0*00\n', 'checksum'),
    (b'E,1,2,3,4,5,0*11\n', 'start'),
    (b'$E,1,2,3,4,5,0\n', 'checksum'),
    (frame('E,1,2,3,4,5'), 'fields'),
    (frame('E,1,2,x,4,5,0'), 'non-integer'),
    (frame('E,-1,2,3,4,5,0'), 'uint32'),
    (frame('E,1,2,3,4,99999999999,0'), 'int32'),
    (frame('E,1,2,3,4,5,300'), 'flags'),
    (frame('Q,1'), 'unknown'),
    (b'$E,1,\xff,3*00\n', 'ASCII'),
    (b'$' + b'1' * 200 + b'*00\n', 'longer'),
])
def test_corrupt_frames_rejected_with_reason(line, why):
    with pytest.raises(ProtocolError, match=why):
        parse_board_line(line)


def test_describe_flags():
    assert describe_flags(0) == 'ok'
    assert describe_flags(3) == 'heartbeat timeout stop, motor driver fault'
    assert 'unknown' in describe_flags(0x80)


def test_tracker_speeds_from_board_time_and_wraparound():
    tracker = EncoderTracker(ticks_per_rev=1000)
    assert not tracker.update(EncoderFrame(4294967290, (2147483000, 0, 0, 0), 0))
    # 20 ms later across the uint32 time wrap; counts wrap from +2^31-... to negative.
    assert tracker.update(EncoderFrame(14, (-2147483296, -100, 50, 0), 0))
    rad_per_tick = 2 * math.pi / 1000
    assert tracker.speeds[0] == pytest.approx(1000 * rad_per_tick / 0.020)
    assert tracker.speeds[1] == pytest.approx(-100 * rad_per_tick / 0.020)
    assert tracker.angles[2] == pytest.approx(50 * rad_per_tick)


def test_tracker_ignores_gaps():
    tracker = EncoderTracker(ticks_per_rev=1000, max_gap_s=0.5)
    tracker.update(EncoderFrame(0, (0, 0, 0, 0), 0))
    assert not tracker.update(EncoderFrame(2000, (5000, 0, 0, 0), 0))
    assert tracker.update(EncoderFrame(2020, (5010, 0, 0, 0), 0))
    assert tracker.angles[0] == pytest.approx(10 * 2 * math.pi / 1000)


def test_tracker_rejects_bad_ticks():
    with pytest.raises(ValueError, match='ticks_per_rev'):
        EncoderTracker(0)


def _read_available(fd, timeout=1.0):
    deadline = time.monotonic() + timeout
    data = b''
    os.set_blocking(fd, False)
    while time.monotonic() < deadline:
        try:
            data += os.read(fd, 4096)
        except BlockingIOError:
            if data.endswith(b'\n'):
                break
            time.sleep(0.01)
    return data


def test_link_over_pty_reads_lines_writes_frames_and_reconnects(tmp_path):
    master, slave = os.openpty()
    port = tmp_path / 'motor_board'
    os.symlink(os.ttyname(slave), port)
    link = MotorBoardLink(str(port), 115200, reconnect_period_s=0.05, read_timeout_s=0.05)
    try:
        assert link.ensure_open()
        assert link.write(encode_speed_command(1, [1, 2, 3, 4]))
        assert parse_host_line(_read_available(master).strip())[1] == [1, 2, 3, 4]
        # Partial lines are joined, several lines in one chunk are split.
        os.write(master, encode_encoder_frame(1, [0, 0, 0, 0])[:7])
        lines = []
        deadline = time.monotonic() + 1.0
        while not lines and time.monotonic() < deadline:
            lines += link.read_lines()
            if not lines:
                os.write(master, encode_encoder_frame(1, [0, 0, 0, 0])[7:]
                         + encode_encoder_frame(2, [1, 1, 1, 1]))
                for _ in range(5):
                    lines += link.read_lines()
        assert [parse_board_line(l).board_time_ms for l in lines] == [1, 2]

        # Unplug: the board side disappears, and so does the device node.
        os.close(master)
        os.close(slave)
        os.unlink(port)
        deadline = time.monotonic() + 2.0
        while link.connected and time.monotonic() < deadline:
            link.read_lines()
            link.write(encode_speed_command(2, [0, 0, 0, 0]))
        assert not link.connected
        assert link.disconnect_count == 1
        assert not link.ensure_open()
        assert 'cannot open' in link.last_error

        # Replug on a new pty behind the same name.
        master, slave = os.openpty()
        os.symlink(os.ttyname(slave), port)
        deadline = time.monotonic() + 2.0
        while not link.ensure_open() and time.monotonic() < deadline:
            time.sleep(0.02)
        assert link.connected and link.connect_count == 2
        os.write(master, encode_encoder_frame(3, [0, 0, 0, 0]))
        lines = []
        deadline = time.monotonic() + 1.0
        while not lines and time.monotonic() < deadline:
            lines += link.read_lines()
        assert parse_board_line(lines[0]).board_time_ms == 3
    finally:
        link.close()
        for fd in (master, slave):
            try:
                os.close(fd)
            except OSError:
                pass


def test_link_drops_overlong_garbage_and_resynchronises(tmp_path):
    link = MotorBoardLink('/nonexistent')
    lines = link._split(b'x' * 500)
    assert lines == [] and link.overlong_lines == 1
    lines = link._split(b'still garbage\n' + encode_encoder_frame(5, [0, 0, 0, 0]))
    assert [parse_board_line(l).board_time_ms for l in lines] == [5]


def test_link_shutdown_prevents_reconnection(tmp_path):
    master, slave = os.openpty()
    port = tmp_path / 'motor_board'
    os.symlink(os.ttyname(slave), port)
    link = MotorBoardLink(str(port), reconnect_period_s=0.0)
    try:
        assert link.ensure_open()
        link.shutdown()
        assert not link.connected
        assert not link.ensure_open()
        assert not link.write(b'x')
    finally:
        link.close()
        os.close(master)
        os.close(slave)


def test_readme_examples_are_valid_frames():
    import pathlib
    readme = (pathlib.Path(__file__).resolve().parents[1] / 'README.md').read_text()
    v_line = next(l for l in readme.splitlines() if l.startswith('$V,17'))
    e_line = next(l for l in readme.splitlines() if l.startswith('$E,123456'))
    assert parse_host_line(v_line) == (17, [1.0, -2.5, 0.0, 3.142])
    assert parse_board_line(e_line).counts == (10, -20, 30, -40)
