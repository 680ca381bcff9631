"""Line protocol between the host and the motor board (ROS-free); the README documents it for firmware.

Every frame is one ASCII line ``$<body>*<CS>\\n``; ``CS`` is the XOR of all bytes of ``<body>``
(between ``$`` and ``*``) as two upper-case hex digits, as in NMEA 0183. A trailing ``\\r`` is
ignored. Fields are comma separated.

Host -> board:
    ``$V,<seq>,<fl>,<fr>,<rl>,<rr>*CS``  motor speeds in rad/s (motor polarity applied), three
    decimals; seq counts 0..65535 and wraps. Sent at a fixed rate (default 20 Hz) even when the
    speeds are zero: it is also the heartbeat. The board stops all motors when no valid V frame
    has arrived for its timeout (250 ms recommended) and says so in the flags of its E frames.

Board -> host:
    ``$E,<t_ms>,<c_fl>,<c_fr>,<c_rl>,<c_rr>,<flags>*CS``  board uptime in ms (uint32, wraps),
    accumulated encoder counts per motor (int32, wraps), flags (bit 0: heartbeat timeout stop
    active, bit 1: motor driver fault, bit 2: supply under-voltage). Sent at a fixed rate (50 Hz
    recommended).
    ``$I,<text>*CS``  free text (boot banner, firmware version); the host logs it.
"""
import math
from dataclasses import dataclass
from typing import Optional, Sequence, Union

import numpy as np

MAX_LINE_BYTES = 120
FLAG_HEARTBEAT_STOP = 0x01
FLAG_MOTOR_FAULT = 0x02
FLAG_UNDERVOLTAGE = 0x04
FLAG_NAMES = {FLAG_HEARTBEAT_STOP: 'heartbeat timeout stop', FLAG_MOTOR_FAULT: 'motor driver fault',
              FLAG_UNDERVOLTAGE: 'supply under-voltage'}
_UINT32 = 1 << 32
_INT32_MAX = (1 << 31) - 1


class ProtocolError(ValueError):
    """A line that is not a valid frame; the message says why."""


@dataclass
class EncoderFrame:
    board_time_ms: int
    counts: tuple
    flags: int


@dataclass
class InfoFrame:
    text: str


def checksum(body: str) -> str:
    value = 0
    for byte in body.encode('ascii'):
        value ^= byte
    return '%02X' % value


def frame(body: str) -> bytes:
    """Wrap a body into a complete line with checksum and newline."""
    return ('$%s*%s\n' % (body, checksum(body))).encode('ascii')


def encode_speed_command(seq: int, motor_speeds_rad_s: Sequence[float]) -> bytes:
    """The V frame; non-finite speeds are refused (the caller must never send them)."""
    speeds = [float(s) for s in motor_speeds_rad_s]
    if len(speeds) != 4 or not all(math.isfinite(s) for s in speeds):
        raise ValueError('motor speeds must be four finite numbers, got %r' % (speeds,))
    body = 'V,%d,%s' % (seq % 65536, ','.join('%.3f' % s for s in speeds))
    return frame(body)


def encode_encoder_frame(board_time_ms: int, counts: Sequence[int], flags: int = 0) -> bytes:
    """The E frame, as the board sends it (used by tests and board simulators)."""
    body = 'E,%d,%s,%d' % (board_time_ms % _UINT32, ','.join('%d' % c for c in counts), flags)
    return frame(body)


def _split_frame(line: Union[bytes, str]) -> str:
    if isinstance(line, bytes):
        if len(line) > MAX_LINE_BYTES:
            raise ProtocolError('line of %d bytes is longer than %d' % (len(line), MAX_LINE_BYTES))
        try:
            line = line.decode('ascii')
        except UnicodeDecodeError:
            raise ProtocolError('line contains non-ASCII bytes') from None
    line = line.strip('\r\n')
    if len(line) > MAX_LINE_BYTES:
        raise ProtocolError('line of %d characters is longer than %d' % (len(line), MAX_LINE_BYTES))
    if not line.startswith('$'):
        raise ProtocolError('line does not start with $: %r' % line[:40])
    star = line.rfind('*')
    if star < 0 or len(line) - star != 3:
        raise ProtocolError('line has no *CS checksum at its end: %r' % line[:40])
    body, received = line[1:star], line[star + 1:].upper()
    expected = checksum(body)
    if received != expected:
        raise ProtocolError('checksum mismatch (got %s, expected %s): %r'
                            % (received, expected, line[:40]))
    return body


def parse_board_line(line: Union[bytes, str]) -> Union[EncoderFrame, InfoFrame]:
    """Parse one line from the board; raise ProtocolError for anything malformed."""
    body = _split_frame(line)
    fields = body.split(',')
    kind = fields[0]
    if kind == 'I':
        return InfoFrame(text=body[2:])
    if kind != 'E':
        raise ProtocolError('unknown frame type %r' % kind)
    if len(fields) != 7:
        raise ProtocolError('E frame needs 6 fields, got %d' % (len(fields) - 1))
    try:
        values = [int(f) for f in fields[1:]]
    except ValueError:
        raise ProtocolError('E frame has a non-integer field: %r' % body) from None
    board_time, counts, flags = values[0], tuple(values[1:5]), values[5]
    if not 0 <= board_time < _UINT32:
        raise ProtocolError('board time %d outside uint32' % board_time)
    if any(c < -_INT32_MAX - 1 or c > _INT32_MAX for c in counts):
        raise ProtocolError('encoder count outside int32: %r' % (counts,))
    if not 0 <= flags <= 0xFF:
        raise ProtocolError('flags %d outside 0..255' % flags)
    return EncoderFrame(board_time_ms=board_time, counts=counts, flags=flags)


def parse_host_line(line: Union[bytes, str]):
    """Parse a V frame as the board would: returns (seq, [4 speeds]); for board simulators/tests."""
    body = _split_frame(line)
    fields = body.split(',')
    if fields[0] != 'V' or len(fields) != 6:
        raise ProtocolError('not a V frame with 5 fields: %r' % body)
    try:
        return int(fields[1]), [float(f) for f in fields[2:]]
    except ValueError:
        raise ProtocolError('V frame has a non-numeric field: %r' % body) from None


def describe_flags(flags: int) -> str:
    names = [name for bit, name in sorted(FLAG_NAMES.items()) if flags & bit]
    unknown = flags & ~sum(FLAG_NAMES)
    if unknown:
        names.append('unknown bits 0x%02X' % unknown)
    return ', '.join(names) if names else 'ok'


def _signed_delta(new: int, old: int, modulus: int) -> int:
    delta = (new - old) % modulus
    return delta - modulus if delta >= modulus // 2 else delta


class EncoderTracker:
    """Turns E frames into wheel angles (rad) and speeds (rad/s), handling wrap-around.

    Speeds come from count increments over the *board's* time increment, so serial latency and
    host scheduling do not distort them. A gap longer than ``max_gap_s`` (board reset, cable
    pulled) restarts the baseline instead of producing a speed spike.
    """

    def __init__(self, ticks_per_rev: float, max_gap_s: float = 0.5):
        if not (isinstance(ticks_per_rev, (int, float)) and math.isfinite(ticks_per_rev)
                and ticks_per_rev > 0):
            raise ValueError('ticks_per_rev = %r: must be a finite number > 0' % (ticks_per_rev,))
        self.rad_per_tick = 2.0 * math.pi / ticks_per_rev
        self.max_gap_s = max_gap_s
        self.reset()

    def reset(self):
        self._last: Optional[EncoderFrame] = None
        self.angles = np.zeros(4)
        self.speeds = np.zeros(4)

    def update(self, enc: EncoderFrame) -> bool:
        """Feed a frame; True when ``speeds`` and ``angles`` hold a fresh measurement."""
        last, self._last = self._last, enc
        if last is None:
            return False
        dt = ((enc.board_time_ms - last.board_time_ms) % _UINT32) / 1000.0
        if dt <= 0.0 or dt > self.max_gap_s:
            return False
        ticks = np.array([_signed_delta(n, o, _UINT32) for n, o in zip(enc.counts, last.counts)],
                         dtype=float)
        increments = ticks * self.rad_per_tick
        self.angles = self.angles + increments
        self.speeds = increments / dt
        return True
