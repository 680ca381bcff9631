"""The firmware's frame parser and formatter, against the README's examples and the host's own code."""
import random

import pytest

from mecanum_base.driver import motor_protocol as host
from protocol import (MAX_LINE_BYTES, FrameError, LineAssembler, checksum, encoder_frame,
                      frame, info_frame, parse_speed_command, seq_gap)


def test_readme_examples():
    assert parse_speed_command(b'$V,17,1.000,-2.500,0.000,3.142*53') == \
        (17, [1.0, -2.5, 0.0, 3.142])
    assert encoder_frame(123456, [10, -20, 30, -40], 0) == b'$E,123456,10,-20,30,-40,0*76\n'


def test_every_host_frame_parses_to_what_the_host_sent():
    rng = random.Random(14)
    for seq in list(range(0, 70000, 997)) + [65535, 65536]:
        speeds = [round(rng.uniform(-25.0, 25.0), 3) for _ in range(4)]
        line = host.encode_speed_command(seq, speeds)
        assert parse_speed_command(line.rstrip(b'\n')) == (seq % 65536, speeds)


def test_host_accepts_the_firmware_frames():
    enc = host.parse_board_line(encoder_frame(2**32 + 5, [2**31 - 1, -2**31, 0, -1], 0x07))
    assert (enc.board_time_ms, enc.counts, enc.flags) == (5, (2**31 - 1, -2**31, 0, -1), 7)
    info = host.parse_board_line(info_frame('error: bad checksum (got 00, expected 53)'))
    assert info.text == 'error: bad checksum (got 00, expected 53)'


def test_info_frame_stays_within_the_line_limit_and_framing():
    line = info_frame('x*\n' * 100)
    assert len(line) <= MAX_LINE_BYTES
    assert line.count(b'*') == 1 and line.count(b'\n') == 1
    assert host.parse_board_line(line.rstrip(b'\n')).text.startswith('x.')


def test_trailing_cr_and_lower_case_checksum_are_accepted():
    assert parse_speed_command(b'$V,1,0.000,0.000,0.000,0.000*4B\r')[0] == 1
    body = 'V,2,1.000,1.000,1.000,1.000'
    assert parse_speed_command(('$%s*%s' % (body, checksum(body).lower())).encode())[0] == 2


@pytest.mark.parametrize('line, reason', [
    (b'$V,17,1.000,-2.500,0.000,3.142*54', 'bad checksum (got 54, expected 53)'),
    (b'$V,17,9.000,-2.500,0.000,3.142*53', 'bad checksum'),
    (b'V,17,1.000,-2.500,0.000,3.142*53', 'does not start with $'),
    (b'$V,17,1.000,-2.500,0.000,3.142', 'no *CS checksum'),
    (b'$V,17,1.000,-2.500,0.000,3.142*5', 'no *CS checksum'),
    (frame('V,1,2,3').rstrip(b'\n'), 'V frame with 3 fields'),
    (frame('E,1,2,3,4,5,0').rstrip(b'\n'), 'unknown frame type E'),
    (frame('V,1,a,0,0,0').rstrip(b'\n'), 'non-numeric'),
    (frame('V,1,nan,0,0,0').rstrip(b'\n'), 'non-finite'),
    (frame('V,1,inf,0,0,0').rstrip(b'\n'), 'non-finite'),
    (frame('V,65536,0,0,0,0').rstrip(b'\n'), 'seq 65536 outside'),
    (frame('V,-1,0,0,0,0').rstrip(b'\n'), 'seq -1 outside'),
    (b'$V,1,0\xff,0,0,0*00', 'non-printable byte 0xFF'),
    (b'garbage', 'does not start with $'),
    (b'$' + b'1' * MAX_LINE_BYTES, 'longer than 120'),
])
def test_bad_lines_are_rejected_with_a_reason(line, reason):
    with pytest.raises(FrameError) as excinfo:
        parse_speed_command(line)
    assert reason in str(excinfo.value)


def test_line_assembler_splits_across_chunks():
    lines = LineAssembler()
    assert lines.feed(b'$V,1,0') == ([], 0)
    assert lines.feed(b'.000*00\n$V,2') == ([b'$V,1,0.000*00'], 0)
    assert lines.feed(b'\n\n') == ([b'$V,2', b''], 0)


def test_over_long_line_is_dropped_up_to_its_newline():
    lines = LineAssembler()
    good = frame('V,3,1.000,0.000,0.000,0.000')
    got, overlong = lines.feed(b'$' + b'9' * 200)
    assert (got, overlong) == ([], 1)
    got, overlong = lines.feed(b'still the same line\n' + good)
    assert (got, overlong) == ([good.rstrip(b'\n')], 0)
    assert len(lines._pending) == 0


def test_a_line_of_exactly_the_limit_passes():
    lines = LineAssembler()
    assert lines.feed(b'a' * MAX_LINE_BYTES + b'\n') == ([b'a' * MAX_LINE_BYTES], 0)


@pytest.mark.parametrize('previous, seq, lost', [(5, 6, 0), (5, 8, 2), (65535, 0, 0),
                                                 (65534, 1, 2)])
def test_seq_gap_counts_lost_frames_across_the_wrap(previous, seq, lost):
    assert seq_gap(previous, seq) == lost
